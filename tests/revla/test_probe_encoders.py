"""The probe's encoder side with real timm ViTs: a policy's encoder read from its checkpoint (only its tensors) and
fed through the policy's own image pipeline gives exactly the patch tokens the policy's model computes; a timm
model folder; an encoder without patch tokens, a bad layer: one line, exit 2, nothing written.

Needs torch, transformers and timm, no simulator (a synthetic dataset in the rendered format): .venv-openvla runs it
(tests/revla/test_revla_envs.py), and with the scenes rendered in .venv the end-to-end run there."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("timm", reason="the probe's encoder tests build timm ViTs (.venv-openvla has timm)", exc_type=ImportError)

from revlakit import build_tiny, run_cli, write_synthetic_dataset  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return build_tiny(tmp_path_factory.mktemp("tiny_dinosiglip"))


@pytest.fixture()
def data(tmp_path):
    return write_synthetic_dataset(tmp_path / "data")


def _probe(capsys, data, out, *args):
    status, stdout, err = run_cli(capsys, "probe", "depth", "--data", str(data), "--out", str(out), "--quiet",
                                  "--device", "cpu", *args)
    assert status == 0, err
    return json.loads((out / "probe.json").read_text())


def test_a_policy_s_encoders_give_the_tokens_its_own_model_computes(tiny, data, tmp_path, capsys):
    import transformers
    from PIL import Image

    from ood_bench.policies.conversions import resize_area
    from ood_bench.revla.probe.dataset import open_dataset

    for backbone in ("dino", "siglip"):
        _probe(capsys, data, tmp_path / "out", "--policy", "openvla", "--checkpoint", str(tiny["checkpoint"]),
               "--backbone", backbone)
    dataset = open_dataset(data)
    auto = getattr(transformers, "AutoModelForVision2Seq", None) or transformers.AutoModelForImageTextToText
    model = auto.from_pretrained(str(tiny["checkpoint"]), trust_remote_code=True).eval()
    processor = transformers.AutoProcessor.from_pretrained(str(tiny["checkpoint"]), trust_remote_code=True)
    for entry in dataset.samples[:3]:
        rgb = resize_area(dataset.load(entry)["rgb"], (224, 224))  # the OpenVLA adapter's resize
        inputs = processor("pick pear", Image.fromarray(rgb))
        with torch.inference_mode():
            tokens = model.vision_backbone(inputs["pixel_values"]).numpy()  # (1, 256, 32 + 24): dino | siglip
        features = {}
        for folder in (data / "features").iterdir():
            encoder = json.loads((folder / "encoder.json").read_text())
            features[encoder["identity"]["role"]] = np.load(folder / f"{entry['id']}.npy").astype(np.float32)
        assert features["dino"].shape == (1, 16, 16, 32) and features["siglip"].shape == (1, 16, 16, 24)
        np.testing.assert_allclose(features["dino"].reshape(256, 32), tokens[0, :, :32], rtol=2e-3, atol=2e-3)
        np.testing.assert_allclose(features["siglip"].reshape(256, 24), tokens[0, :, 32:], rtol=2e-3, atol=2e-3)


def test_the_results_of_a_policy_and_a_timm_folder_sit_side_by_side(tiny, data, tmp_path, capsys):
    out = tmp_path / "out"
    _probe(capsys, data, out, "--policy", "openvla", "--checkpoint", str(tiny["checkpoint"]), "--label", "openvla-tiny")
    results = _probe(capsys, data, out, "--encoder", str(tiny["dino"]), "--label", "dinov2-tiny", "--layer", "last")
    runs = {r["label"]: r for r in results["runs"].values()}
    assert set(runs) == {"openvla-tiny", "dinov2-tiny"}
    assert runs["openvla-tiny"]["blocks_read"] == [1] and runs["dinov2-tiny"]["blocks_read"] == [2]  # 3 blocks
    for run in runs.values():
        assert set(run["test"]) == {"single", "distractor", "all"}
        assert 0.0 <= run["test"]["all"]["all"]["delta1"] <= 1.0 and run["test"]["all"]["all"]["n"] == 2 * 2 * 256
    assert "openvla-tiny" in (out / "index.html").read_text() and (out / "figure.png").is_file()


def test_an_encoder_without_patch_tokens_or_a_bad_layer_is_refused(tiny, data, tmp_path, capsys):
    import timm
    from safetensors.torch import save_file

    cnn = tmp_path / "cnn"
    cnn.mkdir()
    save_file(timm.create_model("resnet18", pretrained=False, num_classes=0).state_dict(), str(cnn / "model.safetensors"))
    (cnn / "config.json").write_text(json.dumps({"architecture": "resnet18", "num_classes": 0}))
    out = tmp_path / "out"
    for args, match in ((["--encoder", str(cnn)], "has no patch tokens"),
                        (["--encoder", "resnet50.a1_in1k"], "has no patch tokens"),  # refused before any download
                        (["--policy", "openvla", "--checkpoint", str(tiny["checkpoint"]), "--layer", "7"], "blocks 0..2"),
                        (["--policy", "openvla", "--checkpoint", str(tmp_path)], "not an OpenVLA-architecture")):
        status, _, err = run_cli(capsys, "probe", "depth", "--data", str(data), "--out", str(out), *args)
        assert status == 2 and len(err.strip().splitlines()) == 1 and match in err, err
        assert not out.exists() and not (data / "features").exists()
