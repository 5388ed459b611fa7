"""`ood-bench revla merge` on the tiny OpenVLA-architecture checkpoint (Prismatic's dinosiglip structure, tiny timm
ViTs) and its pretrained encoders: the formula tensor by tensor, everything else untouched, the result loading and
acting through the OpenVLA adapter exactly as the source does, its provenance, and the mismatches refused.

Needs torch, transformers and timm: runs in .venv-openvla (tests/revla/test_revla_envs.py runs it there)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("timm", reason="the merge tests build timm ViTs (.venv-openvla has timm)", exc_type=ImportError)

from revlakit import bits_equal, build_tiny, checkpoint_names, ood_bench, run_cli, tensors  # noqa: E402

from ood_bench.revla.checkpoint import PREFIXES  # noqa: E402
from ood_bench.revla.errors import RevlaError  # noqa: E402
from ood_bench.revla.merge import PROVENANCE, merge_checkpoint  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return build_tiny(tmp_path_factory.mktemp("tiny_dinosiglip"))


@pytest.fixture(scope="module")
def merged(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("merged")
    sources = {"dino": str(tiny["dino"]), "siglip": str(tiny["siglip"])}
    return {(alpha, backbones): merge_checkpoint(str(tiny["checkpoint"]), root / f"{backbones}-{int(alpha * 10)}", alpha, backbones,
                                                 pretrained_sources=sources).folder
            for alpha, backbones in [(0.0, "ds"), (1.0, "ds"), (0.3, "ds"), (1.0, "d")]}


def _pretrained(tiny):
    return {role: checkpoint_names(tensors(tiny[role]), PREFIXES[role]) for role in ("dino", "siglip")}


def test_alpha_0_reproduces_the_source_bit_for_bit(tiny, merged):
    source, out = tensors(tiny["checkpoint"]), tensors(merged[0.0, "ds"])
    assert out.keys() == source.keys()
    assert all(bits_equal(out[k], source[k]) for k in source)


def test_alpha_1_gives_the_pretrained_encoders_and_leaves_the_rest(tiny, merged):
    source, out, pretrained = tensors(tiny["checkpoint"]), tensors(merged[1.0, "ds"]), _pretrained(tiny)
    encoder_keys = set(pretrained["dino"]) | set(pretrained["siglip"])
    assert encoder_keys == {k for k in source if k.startswith("vision_backbone.")}  # every encoder tensor, no other
    for key in source:
        expected = pretrained["dino"].get(key, pretrained["siglip"].get(key, source[key]))
        assert bits_equal(out[key], expected), key
    assert any(not torch.equal(source[k], out[k]) for k in encoder_keys)  # the fine-tuned encoders did differ


def test_alpha_0_3_is_the_formula_and_the_llm_and_projector_are_untouched(tiny, merged):
    source, out, pretrained = tensors(tiny["checkpoint"]), tensors(merged[0.3, "ds"]), _pretrained(tiny)
    both = {**pretrained["dino"], **pretrained["siglip"]}
    for key, value in source.items():
        if key in both:
            torch.testing.assert_close(out[key], 0.7 * value + 0.3 * both[key], rtol=0, atol=1e-6)
            assert value.numel() <= 1 or not torch.equal(out[key], value), key
        else:
            assert bits_equal(out[key], value), key
    untouched = [k for k in source if k.startswith(("language_model.", "projector."))]
    assert len(untouched) > 100


def test_d_reverts_dinov2_only(tiny, merged):
    source, out, pretrained = tensors(tiny["checkpoint"]), tensors(merged[1.0, "d"]), _pretrained(tiny)
    for key, value in source.items():
        assert bits_equal(out[key], pretrained["dino"].get(key, value)), key


def test_a_bfloat16_checkpoint_stays_bfloat16(tmp_path):
    tiny = build_tiny(tmp_path / "bf16", dtype=torch.bfloat16)
    sources = {"dino": str(tiny["dino"]), "siglip": str(tiny["siglip"])}
    out = merge_checkpoint(str(tiny["checkpoint"]), tmp_path / "m", 0.3, "ds", pretrained_sources=sources).folder
    source, merged, pretrained = tensors(tiny["checkpoint"]), tensors(out), _pretrained(tiny)
    both = {**pretrained["dino"], **pretrained["siglip"]}
    for key, value in source.items():
        assert merged[key].dtype == value.dtype == torch.bfloat16
        expected = (0.7 * value.float() + 0.3 * both[key].float()).to(torch.bfloat16) if key in both else value
        assert bits_equal(merged[key], expected), key


def test_the_merged_checkpoint_loads_and_acts_as_the_source_does(tiny, merged):
    import transformers

    from ood_bench.policies import make_policy

    auto = getattr(transformers, "AutoModelForVision2Seq", None) or transformers.AutoModelForImageTextToText
    for folder in merged.values():
        for name in ("config.json", "preprocessor_config.json", "modeling_tinydinosiglip.py"):
            assert (folder / name).read_bytes() == (tiny["checkpoint"] / name).read_bytes()
    model = auto.from_pretrained(str(merged[0.3, "ds"]), trust_remote_code=True)
    assert type(model).__name__ == "TinyDinoSigLIPForActionPrediction"
    loaded = model.state_dict()["vision_backbone.featurizer.blocks.0.ls1.scale_factor"]
    assert bits_equal(loaded, tensors(merged[0.3, "ds"])["vision_backbone.featurizer.blocks.0.ls1.scale_factor"])

    frames = [np.random.default_rng(seed).integers(0, 256, (512, 640, 3), dtype=np.uint8) for seed in range(4)]

    def actions(folder):
        policy = make_policy("openvla", checkpoint=str(folder), dtype="float32", device="cpu")
        policy.reset("pick coke can")
        return np.stack([policy.act(dict(rgb=f, instruction="pick coke can", step=i, state={}))
                         for i, f in enumerate(frames)])

    source = actions(tiny["checkpoint"])
    assert np.ptp(source[:, :6], axis=0).max() > 0  # the image drives the actions
    np.testing.assert_array_equal(actions(merged[0.0, "ds"]), source)
    reverted = actions(merged[1.0, "ds"])
    assert reverted.shape == (4, 7) and np.all(np.isfinite(reverted))
    assert not np.array_equal(reverted, source)  # the reverted encoders change what the model says


def test_provenance_and_policy_config(tiny, merged, monkeypatch):
    import hashlib

    import yaml

    from ood_bench.policies import load_policy_config

    folder = merged[0.3, "ds"]
    record = json.loads((folder / PROVENANCE).read_text())
    assert record["alpha"] == 0.3 and record["backbones"] == "ds"
    source_files = {f["name"]: f["sha256"] for f in record["source"]["files"]}
    assert source_files["model.safetensors"] == hashlib.sha256((tiny["checkpoint"] / "model.safetensors").read_bytes()).hexdigest()
    for role in ("dino", "siglip"):
        encoder = record["encoders"][role]
        assert encoder["tensors_merged"] == len(tensors(tiny[role])) and encoder["max_abs_change"] > 0
        (file,) = encoder["pretrained"]["files"]
        assert file["sha256"] == hashlib.sha256((tiny[role] / "model.safetensors").read_bytes()).hexdigest()
    output = {f["name"]: f["sha256"] for f in record["output"]["files"]}
    assert output["model.safetensors"] == hashlib.sha256((folder / "model.safetensors").read_bytes()).hexdigest()
    assert record["untouched_tensors"] == len(tensors(tiny["checkpoint"])) - sum(
        record["encoders"][r]["tensors_merged"] for r in ("dino", "siglip"))
    config = yaml.safe_load((folder / "policy.yaml").read_text())
    assert config["checkpoint"] == str(folder.resolve()) and config["adapter"] == "openvla"
    (folder.parent / "policies").mkdir(exist_ok=True)
    (folder.parent / "policies" / f"{config['name']}.yaml").write_text((folder / "policy.yaml").read_text())
    monkeypatch.setenv("OOD_BENCH_POLICY_DIR", str(folder.parent / "policies"))
    assert load_policy_config(config["name"])["checkpoint"] == str(folder.resolve())


def test_a_weight_file_goes_through_timm_s_pretrained_path_as_prismatic_s_download_does(tiny, tmp_path):
    """A DINOv2 file at its training resolution (518 px: a 37x37 position embedding) is resampled to the
    checkpoint's 224 px (16x16), as timm.create_model(..., pretrained=True, img_size=224) resamples the download."""
    import timm
    from safetensors.torch import save_file
    from timm.layers import resample_abs_pos_embed
    from tiny_openvla.build_dinosiglip import seeded_vit_state, tiny_vit

    state = seeded_vit_state(tiny_vit(0, img_size=518), seed=5)
    assert state["pos_embed"].shape == (1, 37 * 37, 32)
    save_file(state, str(tmp_path / "dinov2_518.safetensors"))
    out = merge_checkpoint(str(tiny["checkpoint"]), tmp_path / "m", 1.0, "d",
                           pretrained_sources={"dino": str(tmp_path / "dinov2_518.safetensors")}).folder
    merged = tensors(out)
    expected = resample_abs_pos_embed(state["pos_embed"], (16, 16), (37, 37), num_prefix_tokens=0)
    torch.testing.assert_close(merged["vision_backbone.featurizer.pos_embed"], expected)
    assert bits_equal(merged["vision_backbone.featurizer.blocks.2.mlp.fc1.weight"], state["blocks.2.mlp.fc1.weight"])
    assert timm.__version__


# --- bad input: one line, exit status 2, nothing written --------------------------------------------------------


def _refused(tmp_path, capsys, *args, match):
    out = tmp_path / "out"
    status, _, err = run_cli(capsys, "revla", "merge", *args, "--out", str(out))
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ood-bench: error:"), err
    assert match in lines[0], lines[0]
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())
    return lines[0]


@pytest.mark.parametrize("change, match", [
    (dict(depth=4), "blocks.3."),  # the pretrained encoder has a block more: extra tensors
    (dict(depth=2), "vision_backbone.featurizer.blocks.2."),  # a block less: missing tensors
    (dict(embed_dim=16), "(32,)"),  # another width: shapes differ
])
def test_a_mismatched_pretrained_encoder_is_named_and_refused(tiny, tmp_path, capsys, change, match):
    from tiny_openvla.build_dinosiglip import save_timm_folder, seeded_vit_state, tiny_vit

    folder = save_timm_folder(tmp_path / "dino", 0, seeded_vit_state(tiny_vit(0, **change), 3), **change)
    _refused(tmp_path, capsys, str(tiny["checkpoint"]), "--alpha", "0.5", "--dino", str(folder), "--siglip",
             str(tiny["siglip"]), match=match)


def test_an_encoder_without_patch_tokens_is_refused(tiny, tmp_path, capsys):
    import timm
    from safetensors.torch import save_file

    folder = tmp_path / "cnn"
    folder.mkdir()
    cnn = timm.create_model("resnet18", pretrained=False, num_classes=0)
    save_file(cnn.state_dict(), str(folder / "model.safetensors"))
    (folder / "config.json").write_text(json.dumps({"architecture": "resnet18", "num_classes": 0}))
    _refused(tmp_path, capsys, str(tiny["checkpoint"]), "--alpha", "0.5", "--dino", str(folder), match="no patch tokens")


def test_bad_alpha_backbones_and_checkpoints_are_refused(tiny, tmp_path, capsys):
    from tiny_openvla.build import build as build_patch_model

    checkpoint = str(tiny["checkpoint"])
    _refused(tmp_path, capsys, checkpoint, "--alpha", "1.5", match="alpha must be in [0, 1]")
    _refused(tmp_path, capsys, checkpoint, "--alpha", "-0.1", match="alpha must be in [0, 1]")
    _refused(tmp_path, capsys, checkpoint, "--alpha", "nan", match="expected a number, got nan")
    _refused(tmp_path, capsys, checkpoint, "--alpha", "0.5", "--backbones", "s", match="unknown backbones 's'")
    _refused(tmp_path, capsys, str(build_patch_model(tmp_path / "patches")), "--alpha", "0.5",
             match="not an OpenVLA-architecture checkpoint")
    _refused(tmp_path, capsys, str(tmp_path / "nowhere"), "--alpha", "0.5", match="no such folder")
    _refused(tmp_path, capsys, checkpoint, "--alpha", "0.5", "--name", "My Policy", match="a policy name is")
    with pytest.raises(RevlaError, match="is the source checkpoint"):
        merge_checkpoint(checkpoint, tiny["checkpoint"], 0.5, overwrite=True,
                         pretrained_sources={"dino": str(tiny["dino"]), "siglip": str(tiny["siglip"])})


def test_the_command_line_merges_and_reports(tiny, tmp_path):
    proc = ood_bench("revla", "merge", str(tiny["checkpoint"]), "--out", str(tmp_path / "revla-d-03"), "--alpha", "0.3",
                     "--backbones", "d", "--encoders", str(tiny["dino"].parent))
    assert proc.returncode == 0, proc.stderr
    assert "alpha 0.3, dino 49 tensors" in proc.stdout and "policy config" in proc.stdout
    record = json.loads((tmp_path / "revla-d-03" / PROVENANCE).read_text())
    assert record["backbones"] == "d" and set(record["encoders"]) == {"dino"}
    again = ood_bench("revla", "merge", str(tiny["checkpoint"]), "--out", str(tmp_path / "revla-d-03"), "--alpha", "1",
                      "--backbones", "d", "--encoders", str(tiny["dino"].parent))
    assert again.returncode == 2 and "not empty (--overwrite replaces it)" in again.stderr


def test_the_training_schedule_at_step_3_of_10_equals_the_alpha_0_3_merge(tiny, merged):
    """ReversalController in place on the loaded model (the training side) and `revla merge` (the checkpoint side)
    compute the same encoders, bit for bit."""
    import transformers

    from ood_bench.revla.checkpoint import open_checkpoint
    from ood_bench.revla.encoders import load_pretrained
    from ood_bench.revla.schedule import ReversalController, ReversalSchedule

    auto = getattr(transformers, "AutoModelForVision2Seq", None) or transformers.AutoModelForImageTextToText
    model = auto.from_pretrained(str(tiny["checkpoint"]), trust_remote_code=True)
    specs = open_checkpoint(str(tiny["checkpoint"])).encoders
    pretrained = {role: load_pretrained(specs[role], str(tiny[role])) for role in ("dino", "siglip")}
    controller = ReversalController(model, pretrained, ReversalSchedule("gradual", total_steps=10, interval=1))
    assert [controller.step(s) for s in range(4)] == [0.0, 0.1, 0.2, 0.3]
    trainable = {n for n, p in model.named_parameters() if p.requires_grad}
    assert trainable and not any(n.startswith("vision_backbone.") for n in trainable)
    state, expected = model.state_dict(), tensors(merged[0.3, "ds"])
    for key, value in expected.items():
        assert bits_equal(state[key].contiguous(), value), key


def test_a_sharded_checkpoint_is_merged_shard_by_shard(tiny, merged, tmp_path, capsys):
    """OpenVLA's checkpoints come in shards with an index: the same merge, the same shards, the same index; a shard
    missing is named."""
    sharded = build_tiny(tmp_path / "sharded", max_shard_size="1MB")
    folder = sharded["checkpoint"]
    shards = sorted(p.name for p in folder.glob("model-*.safetensors"))
    assert len(shards) >= 3 and (folder / "model.safetensors.index.json").is_file()
    sources = {"dino": str(sharded["dino"]), "siglip": str(sharded["siglip"])}
    out = merge_checkpoint(str(folder), tmp_path / "merged", 0.3, "ds", pretrained_sources=sources).folder
    assert sorted(p.name for p in out.glob("model-*.safetensors")) == shards
    assert (out / "model.safetensors.index.json").read_bytes() == (folder / "model.safetensors.index.json").read_bytes()
    one_file = tensors(merged[0.3, "ds"])
    assert all(bits_equal(v, one_file[k]) for k, v in tensors(out).items()) and len(tensors(out)) == len(one_file)
    index = json.loads((folder / "model.safetensors.index.json").read_text())["weight_map"]
    llm_only = next(f for f in shards if all(not k.startswith("vision_backbone.") for k, v in index.items() if v == f))
    (folder / llm_only).unlink()
    _refused(tmp_path, capsys, str(folder), "--alpha", "0.3", "--encoders", str(sharded["dino"].parent),
             match=f"lacks the weight file {llm_only}")
