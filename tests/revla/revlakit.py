"""Helpers of the ReVLA tests: the tiny dinosiglip checkpoint, its tensors, the CLI in a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# the rendered scenes the slow probe tests share (conftest.py's probe_data): every suite, 2 episodes each (1 fitted,
# 1 held out), the arm at the episode's start and 6 steps into the oracle's approach
PROBE_SETTINGS = dict(episodes_per_suite=2, steps=(0, 6), test_fraction=0.5, seed=0)


def build_tiny(folder: Path, **options) -> dict:
    """The tiny OpenVLA-architecture checkpoint with Prismatic's dinosiglip structure and its pretrained encoders
    (``dtype=``, ``max_shard_size=``)."""
    from tiny_openvla.build_dinosiglip import build

    return build(folder, **options)


def tensors(path: Path) -> dict:
    """Every tensor of a weight file, or of a folder's model.safetensors or its shards."""
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_dir():
        return load_file(str(path))
    if (path / "model.safetensors").is_file():
        return load_file(str(path / "model.safetensors"))
    out = {}
    for shard in sorted(path.glob("model-*.safetensors")):
        out.update(load_file(str(shard)))
    return out


def checkpoint_names(state: dict, prefix: str) -> dict:
    """A timm state dict under the checkpoint's prefix, LayerScale gamma as OpenVLA's scale_factor."""
    return {prefix + (k[:-5] + "scale_factor" if k.endswith(".gamma") else k): v for k, v in state.items()}


def bits_equal(a, b) -> bool:
    import torch

    def raw(t):
        return t.detach().contiguous().reshape(-1).view(torch.uint8)

    return a.dtype == b.dtype and a.shape == b.shape and torch.equal(raw(a), raw(b))


def ood_bench(*args: str, cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    """``ood-bench ARGS`` with this interpreter, importing this checkout."""
    import os

    environment = dict(os.environ if env is None else env)
    environment["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "tests" / "policies")]
                                                + ([environment["PYTHONPATH"]] if environment.get("PYTHONPATH") else []))
    return subprocess.run([sys.executable, "-m", "ood_bench.cli", *args], capture_output=True, text=True,
                          cwd=cwd or REPO, env=environment, timeout=600)


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    """``ood-bench ARGS`` in this process (its exit status, stdout, stderr): quicker than a subprocess."""
    from ood_bench.cli import main

    capsys.readouterr()
    try:
        status = main(list(args))
    except SystemExit as exit_:  # argparse's errors
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def write_synthetic_dataset(folder: Path, suites=("single", "distractor"), episodes: int = 2, steps=(0, 3)) -> Path:
    """A probe dataset in ``ood-bench probe render``'s format without the simulator (smooth images, a tilted
    plane's depth, a square of "robot"): for the tests of the encoders' side in an environment without it."""
    import json

    import numpy as np

    from ood_bench.revla.probe.dataset import FORMAT, MANIFEST, sample_id

    folder = Path(folder)
    (folder / "samples").mkdir(parents=True)
    samples = []
    rows, cols = np.mgrid[0:512, 0:640] / np.array([512.0, 640.0])[:, None, None]
    for s, suite in enumerate(suites):
        for e in range(episodes):
            for step in steps:
                rng = np.random.default_rng([s, e, step])
                episode_id = f"{suite}/pear/{e:03d}"
                sid = sample_id(episode_id, step)
                rgb = np.stack([np.sin(rng.uniform(1, 6) * cols + rng.uniform(1, 6) * rows + c) for c in range(3)], -1)
                depth = (0.5 + 1.5 * rows + 0.2 * rng.uniform() * cols).astype(np.float32)
                rendered = np.zeros((512, 640), bool)
                top, left = rng.integers(0, 400), rng.integers(0, 500)
                rendered[top:top + 100, left:left + 120] = True
                depth[rendered] = 0.3
                np.savez_compressed(folder / "samples" / f"{sid}.npz", rgb=((rgb + 1) * 127.5).astype(np.uint8),
                                    depth=depth, rendered=rendered, table=~rendered, extrinsic=np.eye(4)[:3])
                samples.append(dict(id=sid, file=f"samples/{sid}.npz", episode_id=episode_id, suite=suite,
                                    target="pear", split="test" if e == episodes - 1 else "train", step=step,
                                    phase="approach"))
    settings = dict(suites=list(suites), episodes_per_suite=episodes, steps=list(steps), test_fraction=0.5, seed=0)
    manifest = dict(format=FORMAT, settings=settings, samples=samples, tool="tests (synthetic)",
                    camera=dict(intrinsic=[[425, 0, 320], [0, 425, 256], [0, 0, 1]], width=640, height=512))
    (folder / MANIFEST).write_text(json.dumps(manifest))
    return folder
