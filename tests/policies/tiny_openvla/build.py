"""Save the tiny OpenVLA-architecture checkpoint (custom code, ``auto_map``) into a folder.

``python -m tiny_openvla.build OUT`` (with this folder's parent on the path) in any environment with
torch and transformers; test_openvla_tiny.py and test_policy_envs.py build it so. Its "network" is
normalized = clamp(W @ [mean R, mean G, mean B, 1], -1, 1) with the weights below, so expected actions
can be computed by hand.
"""

import json
import shutil
import sys
from pathlib import Path

import torch
import transformers

from .configuration_tinyvla import TinyVLAConfig
from .modeling_tinyvla import TinyVLAForActionPrediction

HERE = Path(__file__).resolve().parent

NORM_STATS = {
    "fractal20220817_data": {
        "action": {
            "q01": [-0.1, -0.2, -0.3, -0.4, -0.5, -0.6, 0.0],
            "q99": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0],
            "mask": [True, True, True, True, True, True, False],
        }
    }
}

# rows: x, y, z, roll, pitch, yaw, open gripper; columns: mean R, mean G, mean B, 1
WEIGHTS = [
    [0.0, 0.0, 0.0, 0.5],  # x: 0.5*(0.5+1)*0.2 - 0.1 = 0.05
    [0.0, 0.0, 0.0, -0.5],  # y: 0.5*(-0.5+1)*0.4 - 0.2 = -0.1
    [0.0, 1.0, 0.0, -0.5],  # z: G=0 -> -0.15, G=1 -> +0.15
    [0.0, 0.0, 0.0, 0.5],  # roll: 0.5*1.5*0.8 - 0.4 = 0.2
    [0.0, 0.0, 0.0, 0.0],  # pitch: the midpoint, 0
    [0.0, 0.0, 0.0, 0.5],  # yaw: 0.5*1.5*1.2 - 0.6 = 0.3
    [1.0, 0.0, 0.0, 0.0],  # open = mean R (unmasked: not unnormalised)
]


def auto_model_class_name() -> str:
    """The class OpenVLAPolicy loads with: AutoModelForVision2Seq in transformers 4.x, renamed in 5.x."""
    legacy = hasattr(transformers, "AutoModelForVision2Seq")
    return "AutoModelForVision2Seq" if legacy else "AutoModelForImageTextToText"


def build(folder: Path, weights=WEIGHTS) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    TinyVLAConfig.register_for_auto_class()
    TinyVLAForActionPrediction.register_for_auto_class(auto_model_class_name())
    model = TinyVLAForActionPrediction(TinyVLAConfig(norm_stats=NORM_STATS, image_size=224))
    with torch.no_grad():
        model.head.weight.copy_(torch.tensor(weights))
    model.save_pretrained(folder)  # writes config.json (with auto_map), the weights and the code files
    shutil.copy(HERE / "processing_tinyvla.py", folder)
    processor_auto_map = {"AutoProcessor": "processing_tinyvla.TinyVLAProcessor"}
    (folder / "preprocessor_config.json").write_text(
        json.dumps({"image_size": 224, "processor_class": "TinyVLAProcessor", "auto_map": processor_auto_map})
    )
    return folder


if __name__ == "__main__":
    print(build(Path(sys.argv[1])))
