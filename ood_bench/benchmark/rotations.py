"""Rotations, one module for the whole project (pure numpy): quaternions are (w, x, y, z), rotation vectors
axis * angle, matrices act on column vectors."""

from __future__ import annotations

import math
from collections.abc import Sequence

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


def wrap_half_turn(angle):
    """Wrap to [-pi/2, pi/2): closing directions are the same modulo pi."""
    return (np.asarray(angle) + np.pi / 2) % np.pi - np.pi / 2


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """Axis-angle vector -> unit quaternion (w, x, y, z)."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = rotvec / angle
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_multiply(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_conjugate(q) -> np.ndarray:
    """The inverse rotation of a unit quaternion (wxyz)."""
    w, x, y, z = q
    return np.array([w, -x, -y, -z])


def quat_angle(q1, q2) -> float:
    """Angle (rad) of the rotation between two unit quaternions (wxyz)."""
    d = abs(float(np.dot(np.asarray(q1, dtype=np.float64), np.asarray(q2, dtype=np.float64))))
    return float(2 * np.arccos(min(1.0, d)))


def euler_xyz_to_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of the static/extrinsic x-y-z Euler angles.

    This is transforms3d's ``'sxyz'`` convention (scipy's lower-case ``'xyz'``): rotate by ``roll``
    about the fixed x axis, then ``pitch`` about fixed y, then ``yaw`` about fixed z, i.e.
    R = Rz(yaw) @ Ry(pitch) @ Rx(roll), so q = qz * qy * qx.
    """
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def quaternion_to_axis_angle(quaternion: Sequence[float]) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion (w, x, y, z).

    Angle 0 gives the zero vector. At exactly pi the axis sign is ambiguous (both describe the
    same rotation); the sign is fixed so that the axis' first non-zero component is positive.
    """
    w, x, y, z = (float(v) for v in quaternion)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    w, v = w / norm, np.array([x, y, z]) / norm
    if w < 0.0:  # q and -q are the same rotation; take the one with angle <= pi
        w, v = -w, -v
    sin_half = float(np.linalg.norm(v))
    if sin_half < 1e-12:
        return 2.0 * v / w  # first-order limit of angle * v / |v|; exact zero at angle 0
    if w < 1e-12:  # angle = pi
        first = v[np.flatnonzero(np.abs(v) > 1e-12)[0]]
        v = v if first > 0 else -v
    angle = 2.0 * math.atan2(sin_half, w)
    return v * (angle / sin_half)


def euler_xyz_to_axis_angle(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation vector of the extrinsic x-y-z Euler angles.

    Equals ``axis * angle`` from ``transforms3d.euler.euler2axangle(roll, pitch, yaw)``, which is
    what the Octo and OpenVLA wrappers of SimplerEnv send to the env as ``rot_axangle``.
    """
    return quaternion_to_axis_angle(euler_xyz_to_quaternion(roll, pitch, yaw))
