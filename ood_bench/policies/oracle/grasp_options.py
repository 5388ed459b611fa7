"""The scripted oracle's candidate grasps and its choice among them (pure numpy).

Each candidate is a gripper orientation and a grasp point (a closing direction, an approach tilt, a shift across
the fingers) with its cost and the target's half width across it. How far the open gripper stays from the
neighbours (``gap``) is the expensive part, and a choice usually needs it for the cheapest few candidates only:
it is measured when first asked for, by the same function on the same inputs, so the choice is the one that
measuring every candidate would make.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


class GraspOptions:
    """Candidates as arrays (``yaw``, ``rotation``, ``shift``, ``cost``, ``width``, ``narrow``, ``graspable``),
    with each candidate's gap measured on demand by ``measure(rotation, shift)``."""

    def __init__(self, yaw, rotation, shift, cost, width, measure: Callable[[np.ndarray, float], float],
                 max_grasp_width: float, width_tie: float, width_cost_per_m: float):
        self.yaw, self.rotation, self.shift = np.asarray(yaw), np.asarray(rotation), np.asarray(shift)
        self.width = np.asarray(width)
        narrowest = self.width.min()
        self.narrow = self.width <= narrowest + width_tie
        self.graspable = 2 * self.width <= max(max_grasp_width, 2 * narrowest)
        self.cost = np.asarray(cost) + width_cost_per_m * (self.width - narrowest)
        self._measure = measure
        self._gap = np.full(len(self.yaw), np.inf)
        self._measured = np.zeros(len(self.yaw), dtype=bool)

    def __len__(self) -> int:
        return len(self.yaw)

    def gap(self, k: int) -> float:
        """How far the open gripper of candidate ``k`` stays from the neighbours (m; inf: nothing near)."""
        if not self._measured[k]:
            self._gap[k] = self._measure(self.rotation[k], float(self.shift[k]))
            self._measured[k] = True
        return float(self._gap[k])

    def gaps(self) -> np.ndarray:
        for k in range(len(self)):
            self.gap(k)
        return self._gap

    def extended(self, more: GraspOptions) -> GraspOptions:
        """These candidates followed by ``more`` (of the same state: measured alike), the gaps measured so far
        kept; each set keeps its ranks against its own narrowest side."""
        out = object.__new__(GraspOptions)
        for name in ("yaw", "rotation", "shift", "width", "narrow", "graspable", "cost", "_gap", "_measured"):
            setattr(out, name, np.concatenate([getattr(self, name), getattr(more, name)]))
        out._measure = self._measure
        return out

    def choose(self, clearances: Sequence[float]) -> int | None:
        """The cheapest candidate across the narrowest side with each clearance in turn, then across any graspable
        side (the first of equal costs); None if none has the last clearance."""
        order = np.argsort(self.cost, kind="stable")
        for needed in clearances:
            for allowed in (self.narrow, self.graspable):
                for k in order[allowed[order]]:
                    if self.gap(int(k)) >= needed:
                        return int(k)
        return None

    def roomiest(self) -> int:
        """The graspable candidate that leaves the most room (the cheaper of nearly equal ones)."""
        return int(np.argmax(np.where(self.graspable, self.gaps() - 1e-3 * self.cost, -np.inf)))
