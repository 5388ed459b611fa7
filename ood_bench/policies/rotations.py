"""Rotations and box extents for the scripted oracle (pure numpy): quaternions (wxyz), rotation vectors, turns."""

from __future__ import annotations

import numpy as np


def quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_rotvec(m: np.ndarray) -> np.ndarray:
    cos = np.clip((np.trace(m) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    if angle < 1e-9:
        return np.zeros(3)
    if np.pi - angle < 1e-6:  # 180 degrees: axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(m) + 1) / 2, 0))
        axis *= np.sign([1, m[0, 1] + 1e-12, m[0, 2] + 1e-12])
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rot_y(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def horizontal_extents(rotation: np.ndarray, half_extents) -> np.ndarray:
    """Half extents of an oriented box along the base frame's x and y axes."""
    return np.abs(rotation[:2, :]) @ np.asarray(half_extents, dtype=np.float64)


def half_width_along(rotation: np.ndarray, half_extents, angle: float) -> float:
    """Half extent of an oriented box along the horizontal direction at ``angle`` (base frame)."""
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    return float(np.abs(u @ rotation) @ np.asarray(half_extents, dtype=np.float64))


def wrap_half_turn(angle):
    """Wrap to [-pi/2, pi/2): closing directions are the same modulo pi."""
    return (np.asarray(angle) + np.pi / 2) % np.pi - np.pi / 2
