"""The linear probe: closed-form ridge regression of log-depth on patch features.

Features are scaled by their training standard deviation; the intercept is not penalised. The ridge is chosen
from a fixed grid (relative to the number of training cells) by grouped cross-validation: the training episodes
are dealt round-robin into folds, so no episode is both fitted and scored. Every fit is one linear solve of the
(D + 1) x (D + 1) normal equations, accumulated in float64 from the Gram matrix; nothing is random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RIDGES = tuple(10.0 ** e for e in range(-6, 4))  # 1e-6 ... 1e3, times the number of training cells
FOLDS = 3


@dataclass
class Ridge:
    mean: np.ndarray
    scale: np.ndarray
    weights: np.ndarray  # (D + 1,): the scaled features' weights, then the intercept
    ridge: float
    cv_rmse: dict

    def predict(self, features: np.ndarray) -> np.ndarray:
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.scale
        return x @ self.weights[:-1] + self.weights[-1]


def _gram(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    augmented = np.concatenate([x, np.ones((len(x), 1))], axis=1)
    return augmented.T @ augmented, augmented.T @ y


def _solve(gram: np.ndarray, moment: np.ndarray, ridge: float) -> np.ndarray:
    penalty = np.full(len(gram), ridge)
    penalty[-1] = 0.0
    return np.linalg.solve(gram + np.diag(penalty), moment)


def fit_ridge(features: np.ndarray, targets: np.ndarray, groups: np.ndarray, ridges=RIDGES, folds: int = FOLDS) -> Ridge:
    """Fit on (cells, D) features and (cells,) log-depths; ``groups`` (cells,) names each cell's episode."""
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    scale = np.where(scale > 1e-8, scale, 1.0)
    x = (x - mean) / scale
    names = sorted(set(np.asarray(groups).tolist()))
    fold_of = {name: i % folds for i, name in enumerate(names)}
    fold = np.array([fold_of[g] for g in np.asarray(groups).tolist()])
    gram, moment = _gram(x, y)
    scores = {r: 0.0 for r in ridges}
    used = [f for f in range(min(folds, len(names))) if (fold == f).any() and (fold != f).any()]
    for f in used:
        held = fold == f
        g_held, m_held = _gram(x[held], y[held])
        for r in ridges:
            w = _solve(gram - g_held, moment - m_held, r * (~held).sum())
            residual = x[held] @ w[:-1] + w[-1] - y[held]
            scores[r] += float(np.mean(residual**2)) / len(used)
    best = min(ridges, key=lambda r: (scores[r], -r)) if used else ridges[len(ridges) // 2]
    weights = _solve(gram, moment, best * len(x))
    return Ridge(mean, scale, weights, best, {f"{r:g}": float(np.sqrt(s)) for r, s in scores.items()})
