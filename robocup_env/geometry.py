"""Angle and frame conventions, defined once.

Angles are radians counter-clockwise, wrapped to (-pi, pi]. A pose is (x, y, theta) in
the field frame; "robot frame" has +x along the robot's heading and +y to its left.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wrap_angle", "to_robot_frame", "to_field_frame"]


def wrap_angle(a):
    """Wrap an angle or an array of angles to (-pi, pi]."""
    if isinstance(a, np.ndarray):
        return np.pi - np.mod(np.pi - a, 2 * np.pi)
    return math.pi - (math.pi - a) % (2 * math.pi)


def to_robot_frame(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Field-frame points (..., 2) expressed in the frame of ``pose`` (3,)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = np.asarray(xy, dtype=float) - pose[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def to_field_frame(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Robot-frame points (..., 2) of ``pose`` (3,) expressed in the field frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    p = np.asarray(xy, dtype=float)
    return np.stack([pose[0] + c * p[..., 0] - s * p[..., 1], pose[1] + s * p[..., 0] + c * p[..., 1]], axis=-1)
