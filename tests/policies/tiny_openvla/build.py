"""Save the tiny OpenVLA-architecture checkpoint (custom code, ``auto_map``) into a folder.

``python -m tiny_openvla.build OUT`` (with this folder's parent on the path) in any environment with
torch and transformers; the OpenVLA tests, test_policy_envs.py and benchmarks/bench_serving.py build it so.
The weights are drawn from a fixed seed, so every build is the same model.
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
            "q01": [-0.02, -0.03, -0.04, -0.1, -0.2, -0.3, 0.0],
            "q99": [0.02, 0.03, 0.04, 0.1, 0.2, 0.3, 1.0],
            "mask": [True, True, True, True, True, True, False],
        }
    }
}

# a Llama as deep as OpenVLA's Llama-2-7B (32 layers) but 8 wide, so that a forward pass costs its layers'
# sequential passes, not arithmetic, and about the same for a batch as for one request (as the 7B model on a GPU),
# with OpenVLA's vocabulary (32000 tokens padded to a multiple of 64; the last 256 of the 32000 are the action
# bins), and 4x4 patches of 56x56 pixels
LLAMA_CONFIG = dict(vocab_size=32064, hidden_size=8, intermediate_size=16, num_hidden_layers=32, num_attention_heads=2,
                   num_key_value_heads=2, max_position_embeddings=512, bos_token_id=1, eos_token_id=2,
                   pad_token_id=32000, tie_word_embeddings=False)
PATCH_SIZE = 56
N_BINS = 256
SEED = 0


def auto_model_class_name() -> str:
    """The class OpenVLAPolicy loads with: AutoModelForVision2Seq in transformers 4.x, renamed in 5.x."""
    legacy = hasattr(transformers, "AutoModelForVision2Seq")
    return "AutoModelForVision2Seq" if legacy else "AutoModelForImageTextToText"


def build(folder: Path) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    TinyVLAConfig.register_for_auto_class()
    TinyVLAForActionPrediction.register_for_auto_class(auto_model_class_name())
    config = TinyVLAConfig(norm_stats=NORM_STATS, image_size=224, patch_size=PATCH_SIZE, llama_config=LLAMA_CONFIG,
                           n_action_bins=N_BINS, pad_to_multiple_of=64)
    generator = torch.Generator().manual_seed(SEED)
    model = TinyVLAForActionPrediction(config)
    with torch.no_grad():
        for parameter in model.parameters():  # the same weights whatever transformers' own initialisation does
            if parameter.dim() >= 2:
                parameter.copy_(torch.randn(parameter.shape, generator=generator) * 0.1)
        model.projector.weight.mul_(10.0)  # the image dominates what the model says
        head = model.language_model.get_output_embeddings().weight
        actions = slice(model.vocab_size - N_BINS, model.vocab_size)
        kept = head[actions].clone()
        head.zero_()  # it speaks action tokens only
        head[actions] = kept
    model.save_pretrained(folder)  # writes config.json (with auto_map), the weights and the code files
    shutil.copy(HERE / "processing_tinyvla.py", folder)
    processor_auto_map = {"AutoProcessor": "processing_tinyvla.TinyVLAProcessor"}
    (folder / "preprocessor_config.json").write_text(
        json.dumps({"image_size": 224, "processor_class": "TinyVLAProcessor", "auto_map": processor_auto_map})
    )
    return folder


if __name__ == "__main__":
    print(build(Path(sys.argv[1])))
