"""A rendered probe dataset on disk (``ood-bench probe render``), read without the simulator.

    <data>/dataset.json             settings, camera intrinsics, one entry per sample (id, file, episode, suite,
                                    target, split, step, the oracle's phase)
    <data>/samples/<id>.npz         rgb uint8 (512, 640, 3): the policy's green-screened frame; depth float32
                                    (512, 640): metres along the optical axis, 0 where nothing is hit; rendered
                                    bool: robot and object pixels; table bool; extrinsic (world -> camera, OpenCV)
    <data>/features/<encoder>/      patch features per sample, written by ``ood-bench probe depth`` (a cache)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RevlaError

FORMAT = 1
MANIFEST = "dataset.json"


def sample_id(episode_id: str, step: int) -> str:
    return f"{episode_id.replace('/', '__')}__s{step:02d}"


@dataclass
class Dataset:
    folder: Path
    manifest: dict

    @property
    def samples(self) -> list[dict]:
        return self.manifest["samples"]

    @property
    def suites(self) -> list[str]:
        return list(dict.fromkeys(s["suite"] for s in self.samples))

    def split(self, name: str) -> list[dict]:
        return [s for s in self.samples if s["split"] == name]

    def load(self, sample: dict) -> dict[str, np.ndarray]:
        with np.load(self.folder / sample["file"]) as data:
            return {k: data[k] for k in data.files}


def open_dataset(folder) -> Dataset:
    folder = Path(folder).expanduser()
    path = folder / MANIFEST
    if not path.is_file():
        raise RevlaError(f"--data {folder} holds no probe dataset ({MANIFEST}); render one with "
                         f"`ood-bench probe render --data {folder}` (in the simulator's environment)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise RevlaError(f"{path} is unreadable ({err})") from None
    if manifest.get("format") != FORMAT:
        raise RevlaError(f"{path} is of format {manifest.get('format')!r}, this ood-bench reads {FORMAT}")
    samples = manifest.get("samples") or []
    planned = manifest["settings"]["episodes_per_suite"] * len(manifest["settings"]["suites"])
    episodes = {s["episode_id"] for s in samples}
    if len(episodes) < planned:
        raise RevlaError(f"--data {folder} is incomplete ({len(episodes)} of {planned} episodes rendered): rerun "
                         f"`ood-bench probe render` with the same settings to finish it")
    missing = [s["file"] for s in samples if not (folder / s["file"]).is_file()]
    if missing:
        raise RevlaError(f"--data {folder} lacks {missing[0]} ({len(missing)} sample files missing): rerun "
                         f"`ood-bench probe render` with the same settings")
    return Dataset(folder, manifest)


def figure_samples(dataset: Dataset) -> list[dict]:
    """One held-out sample per suite: its first held-out episode at the last rendered step (the arm in view)."""
    shown = []
    for suite in dataset.suites:
        held = [s for s in dataset.split("test") if s["suite"] == suite]
        if held:
            first = held[0]["episode_id"]
            shown.append(max((s for s in held if s["episode_id"] == first), key=lambda s: s["step"]))
    return shown
