"""``ood-bench probe depth``: one encoder's features, the probe fitted on the training split, scored on the held-out.

Results accumulate in the ``--out`` folder, one entry per (encoder, head), so encoders probed in different
environments (a policy's in .venv-openvla, a control anywhere) end up side by side:

    probe.json             the dataset, and per entry: the encoder, its blocks, the head (ridge chosen, DPT steps
                           and seed), held-out metrics per suite and region, training metrics, timings
    probe.csv              one row per entry, suite and region (held-out)
    predictions/<key>.npz  the figure samples' predicted log-depth
    figure.png, index.html the paper's figure (input, ground truth, prediction per encoder) and a page of both
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RevlaError
from .dataset import Dataset, figure_samples, open_dataset
from .features import features_for
from .metrics import ALL_SUITES, REGIONS, evaluate
from .page import PREDICTIONS, RESULTS, TABLE, write_page
from .targets import DENSE_FACTOR, Targets

HEADS = ("linear", "dpt")


@dataclass
class ProbeRequest:
    data: str
    out: str
    policy: str | None = None
    encoder: str | None = None
    checkpoint: str | None = None
    backbone: str = "dino"
    layer: str = "penultimate"
    head: str = "linear"
    dpt_steps: int = 600
    seed: int = 0
    label: str | None = None
    device: str = "auto"
    batch_size: int = 8
    progress: bool = True


def run_probe(request: ProbeRequest) -> dict:
    from .sources import make_encoder

    if request.head not in HEADS:
        raise RevlaError(f"unknown head {request.head!r}: linear or dpt")
    if bool(request.policy) == bool(request.encoder):
        raise RevlaError("give exactly one of --policy and --encoder")
    if request.checkpoint and not request.policy:
        raise RevlaError("--checkpoint goes with --policy")
    dataset = open_dataset(request.data)
    out = Path(request.out).expanduser()
    existing = _existing_results(out, dataset)
    encoder = make_encoder(request)  # built and checked before anything is written
    started = time.perf_counter()
    features = features_for(dataset, encoder, dataset.samples, request.progress)
    features_s = time.perf_counter() - started
    train, test = dataset.split("train"), dataset.split("test")
    grid = encoder.grid
    started = time.perf_counter()
    if request.head == "linear":
        targets = {s["id"]: Targets.of(dataset.load(s), grid) for s in dataset.samples}
        predicted, fit = _linear(features, targets, train)
    else:
        dense = (grid[0] * DENSE_FACTOR, grid[1] * DENSE_FACTOR)
        targets = {s["id"]: Targets.of(dataset.load(s), dense) for s in dataset.samples}
        predicted, fit = _dpt(features, targets, train, request)
    fit_s = time.perf_counter() - started
    suites = dataset.suites
    key = f"{encoder.key}__{request.head}"
    entry = dict(key=key, label=encoder.label, head=request.head, encoder=encoder.identity, info=encoder.info,
                 blocks_read=encoder.layers, grid=list(grid), prediction_grid=list(next(iter(predicted.values())).shape),
                 fit=fit, test=evaluate(predicted, targets, test, suites),
                 train=evaluate(predicted, targets, train, [])[ALL_SUITES],
                 cells=dict(train=int(sum(targets[s["id"]].valid.sum() for s in train)),
                            test=int(sum(targets[s["id"]].valid.sum() for s in test))),
                 seconds=dict(features=round(features_s, 2), fit=round(fit_s, 2)),
                 created=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    out.mkdir(parents=True, exist_ok=True)
    (out / PREDICTIONS).mkdir(exist_ok=True)
    shown = figure_samples(dataset)
    np.savez_compressed(out / PREDICTIONS / f"{key}.npz", **{s["id"]: predicted[s["id"]] for s in shown})
    existing["runs"][key] = entry
    _write_results(out, existing)
    write_page(out, dataset)
    return dict(label=encoder.label, head=request.head, out=str(out), key=key, entry=entry,
                summary=entry["test"][ALL_SUITES]["all"])


def _linear(features: dict, targets: dict, train: list[dict]) -> tuple[dict, dict]:
    from .ridge import fit_ridge

    x = np.concatenate([features[s["id"]][-1][targets[s["id"]].valid] for s in train]).astype(np.float64)
    y = np.concatenate([targets[s["id"]].log_depth[targets[s["id"]].valid] for s in train])
    groups = np.concatenate([[s["episode_id"]] * int(targets[s["id"]].valid.sum()) for s in train])
    ridge = fit_ridge(x, y, groups)
    predicted = {}
    for sid, f in features.items():
        rows, cols, dim = f.shape[1:]
        predicted[sid] = ridge.predict(f[-1].reshape(-1, dim).astype(np.float64)).reshape(rows, cols).astype(np.float32)
    return predicted, dict(kind="ridge", ridge_per_cell=ridge.ridge, cv_rmse_log_depth=ridge.cv_rmse,
                           features=int(x.shape[1]), cells=int(x.shape[0]))


def _dpt(features: dict, targets: dict, train: list[dict], request: ProbeRequest) -> tuple[dict, dict]:
    from .dpt import train_dpt
    from .features import resolve_device

    device = resolve_device(request.device)
    predict, log = train_dpt(np.stack([features[s["id"]] for s in train]),
                             np.stack([targets[s["id"]].log_depth for s in train]),
                             np.stack([targets[s["id"]].valid for s in train]), request.dpt_steps, request.seed,
                             device=str(device), progress=request.progress)
    ids = list(features)
    out = predict(np.stack([features[i] for i in ids]))
    return dict(zip(ids, out.astype(np.float32))), dict(kind="dpt", steps=request.dpt_steps, seed=request.seed,
                                                        loss_log=log, device=str(device))


def _existing_results(out: Path, dataset: Dataset) -> dict:
    fresh = dict(format=1, tool="ood-bench probe depth", dataset=dict(folder=str(dataset.folder.resolve()),
                                                                      settings=dataset.manifest["settings"]), runs={})
    if out.exists() and not out.is_dir():
        raise RevlaError(f"--out {out} is a file; give a folder for the probe's results")
    if not (out / RESULTS).is_file():
        if out.is_dir() and any(out.iterdir()):
            raise RevlaError(f"--out {out} is not empty and holds no probe results ({RESULTS}); choose another folder")
        return fresh
    try:
        results = json.loads((out / RESULTS).read_text())
    except (OSError, ValueError) as err:
        raise RevlaError(f"{out / RESULTS} is unreadable ({err})") from None
    if results.get("dataset", {}).get("settings") != dataset.manifest["settings"]:
        raise RevlaError(f"--out {out} holds probe results of another dataset ({results.get('dataset')}); "
                         f"choose another folder")
    return results


def _write_results(out: Path, results: dict) -> None:
    tmp = out / f"{RESULTS}.partial"
    tmp.write_text(json.dumps(results, indent=1) + "\n")
    os.replace(tmp, out / RESULTS)
    with open(out / TABLE, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["label", "head", "suite", "region", "cells", "rmse_m", "absrel", "delta1", "blocks_read",
                         "key"])
        for entry in results["runs"].values():
            for suite, regions in entry["test"].items():
                for region in REGIONS:
                    m = regions[region]
                    writer.writerow([entry["label"], entry["head"], suite, region, m["n"], _fmt(m["rmse"]),
                                     _fmt(m["absrel"]), _fmt(m["delta1"]), " ".join(map(str, entry["blocks_read"])),
                                     entry["key"]])


def _fmt(value) -> str:
    return "" if value is None else f"{value:.4f}"
