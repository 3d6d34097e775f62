"""Percepts of all robots as arrays, read from the flat observations.

The estimators read the same numbers as ``infos[agent]["camera"]`` (the observation is
its encoding, see :mod:`robocup_env.spaces`), but as stacked arrays so one step of
estimation for every robot is a handful of array operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robocup_env.spaces import ObservationLayout

__all__ = ["Percepts", "read_percepts"]


@dataclass(frozen=True)
class Percepts:
    """Every robot's percepts of one step (N robots in ``possible_agents`` order).

    Camera mode: ``*_seen`` (N, S) bool and ``*_z`` (N, S, 2) range/bearing with
    ``*_R`` (N, S, 2, 2) covariances; ``lm_id`` (N, S) landmark id or -1, ``lm_type``
    (N, S) type code or -1; ``rb_team`` (N, S) +1 teammate / -1 opponent / 0 unknown,
    ``rb_ident`` (N, S) agent index or -1.

    ``global_eye`` mode: ``ge_ball`` (N, 3) seen, x, y with ``ge_ball_R`` (N, 2, 2);
    ``ge_robots`` (N, n, 4) seen, x, y, theta with ``ge_robots_R`` (N, n, 3, 3).
    """

    time: float
    odometry: np.ndarray
    head_yaw: np.ndarray
    mode: str
    ball_seen: np.ndarray | None = None
    ball_z: np.ndarray | None = None
    ball_R: np.ndarray | None = None
    rb_seen: np.ndarray | None = None
    rb_z: np.ndarray | None = None
    rb_R: np.ndarray | None = None
    rb_team: np.ndarray | None = None
    rb_ident: np.ndarray | None = None
    lm_seen: np.ndarray | None = None
    lm_z: np.ndarray | None = None
    lm_R: np.ndarray | None = None
    lm_id: np.ndarray | None = None
    lm_type: np.ndarray | None = None
    ge_ball: np.ndarray | None = None
    ge_ball_R: np.ndarray | None = None
    ge_robots: np.ndarray | None = None
    ge_robots_R: np.ndarray | None = None


def _rb(slots: np.ndarray):
    seen = slots[..., 0] > 0.5
    z = slots[..., 1:3].copy()
    R = np.zeros(slots.shape[:-1] + (2, 2))
    R[..., 0, 0] = np.maximum(slots[..., 3], 1e-8)
    R[..., 1, 1] = np.maximum(slots[..., 4], 1e-10)
    return seen, z, R


def read_percepts(obs: np.ndarray, layout: ObservationLayout) -> Percepts:
    """Percepts from stacked observations ``obs`` (N, layout.size), float64."""
    obs = np.asarray(obs, dtype=np.float64)
    time = float(obs[0, 0])
    odo = obs[:, 1:4].copy()
    head = obs[:, 4].copy()
    if layout.mode == "camera":
        b = layout.slots(obs, "ball")
        r = layout.slots(obs, "robot")
        lm = layout.slots(obs, "landmark")
        bs, bz, bR = _rb(b)
        rs, rz, rR = _rb(r)
        ls, lz, lR = _rb(lm)
        return Percepts(time, odo, head, "camera", bs, bz, bR, rs, rz, rR,
                        np.where(rs, np.round(r[..., 5]), 0.0), np.where(rs, np.round(r[..., 6]) - 1, -1).astype(int),
                        ls, lz, lR, np.where(ls, np.round(lm[..., 6]) - 1, -1).astype(int),
                        np.where(ls, np.round(lm[..., 7]) - 1, -1).astype(int))
    b = layout.slots(obs, "ball")[:, 0]
    r = layout.slots(obs, "robot")
    gb = np.stack([b[:, 0], b[:, 1], b[:, 2]], axis=-1)
    gbR = np.zeros((len(obs), 2, 2))
    gbR[:, 0, 0], gbR[:, 1, 1] = np.maximum(b[:, 4], 1e-10), np.maximum(b[:, 5], 1e-10)
    gr = r[..., 0:4].copy()
    grR = np.zeros(r.shape[:-1] + (3, 3))
    for k in range(3):
        grR[..., k, k] = np.maximum(r[..., 4 + k], 1e-10)
    return Percepts(time, odo, head, "global_eye", ge_ball=gb, ge_ball_R=gbR, ge_robots=gr, ge_robots_R=grR)
