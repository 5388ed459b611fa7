"""Depth metrics of the probe, on cells (linear probe: one per patch; DPT: the dense grid) of held-out samples.

    RMSE     sqrt(mean((d - d*)^2)), metres
    AbsRel   mean(|d - d*| / d*)
    delta1   share of cells with max(d / d*, d* / d) < 1.25

with d = exp(predicted log-depth) and d* the cell's depth (exp of its mean log-depth). Regions: ``all`` (every
cell with depth) and ``rendered`` (cells showing the robot or objects, where the image and the depth are the
same geometry; elsewhere the image is SIMPLER's photo and the depth the simulated table and floor).
"""

from __future__ import annotations

import numpy as np

REGIONS = ("all", "rendered")
ALL_SUITES = "all"


def depth_metrics(predicted_log: np.ndarray, target_log: np.ndarray) -> dict:
    predicted, target = np.exp(np.asarray(predicted_log, np.float64)), np.exp(np.asarray(target_log, np.float64))
    if predicted.size == 0:
        return dict(n=0, rmse=None, absrel=None, delta1=None)
    ratio = np.maximum(predicted / target, target / predicted)
    return dict(n=int(predicted.size), rmse=float(np.sqrt(np.mean((predicted - target) ** 2))),
                absrel=float(np.mean(np.abs(predicted - target) / target)), delta1=float(np.mean(ratio < 1.25)))


def evaluate(predicted: dict, targets: dict, samples: list[dict], suites: list[str]) -> dict:
    """{suite (and "all"): {region: metrics}} over ``samples``; ``predicted`` / ``targets`` by sample id
    (``targets`` are ``Targets`` of the same grid as the predictions)."""
    out = {}
    for suite in [*suites, ALL_SUITES]:
        chosen = [s for s in samples if suite == ALL_SUITES or s["suite"] == suite]
        if not chosen:
            continue
        out[suite] = {}
        for region in REGIONS:
            masks = [targets[s["id"]].valid if region == "all" else targets[s["id"]].rendered for s in chosen]
            pred = np.concatenate([predicted[s["id"]][m] for s, m in zip(chosen, masks)])
            true = np.concatenate([targets[s["id"]].log_depth[m] for s, m in zip(chosen, masks)])
            out[suite][region] = depth_metrics(pred, true)
    return out
