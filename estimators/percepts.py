"""Percepts of all robots as arrays, read from the flat observations.

The estimators read the same numbers as ``infos[agent]["camera"]`` (the observation is
its encoding, see :mod:`robocup_env.spaces`), but as stacked arrays so one step of
estimation for every robot is a handful of array operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robocup_env.spaces import HEADER, SLOT_WIDTH, GlobalSlot, ObservationLayout

from .kernels import camera_percepts

__all__ = ["Percepts", "read_percepts", "diagonal_covariance"]


@dataclass(frozen=True)
class Percepts:
    """Every robot's percepts of one step (N robots in ``possible_agents`` order).

    Camera mode: ``*_seen`` (N, S) bool and ``*_z`` (N, S, 2) range/bearing with
    ``*_var`` (N, S, 2) their range and bearing variances (independent;
    :func:`diagonal_covariance` makes covariances of them); ``lm_id`` (N, S) landmark id or -1, ``lm_type``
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
    ball_var: np.ndarray | None = None
    rb_seen: np.ndarray | None = None
    rb_z: np.ndarray | None = None
    rb_var: np.ndarray | None = None
    rb_team: np.ndarray | None = None
    rb_ident: np.ndarray | None = None
    lm_seen: np.ndarray | None = None
    lm_z: np.ndarray | None = None
    lm_var: np.ndarray | None = None
    lm_id: np.ndarray | None = None
    lm_type: np.ndarray | None = None
    ge_ball: np.ndarray | None = None
    ge_ball_R: np.ndarray | None = None
    ge_robots: np.ndarray | None = None
    ge_robots_R: np.ndarray | None = None


def diagonal_covariance(var: np.ndarray | None) -> np.ndarray | None:
    """(..., k, k) diagonal covariances from (..., k) variances."""
    if var is None:
        return None
    return var[..., :, None] * np.eye(var.shape[-1])


_VAR_FLOOR = (1e-8, 1e-10)  # range, bearing variance floors


def read_percepts(obs: np.ndarray, layout: ObservationLayout, dt: float | None = None) -> Percepts:
    """Percepts from stacked observations ``obs`` (N, layout.size), float64.

    Relies on the layout's promise that unused slots are all zero: their codes decode to
    "unknown" (team 0, id -1, type -1) without masking. With the control period ``dt``
    the time (float32 in the observation, so 1.2 s reads as 1.2000000477) is snapped to
    its multiple of ``dt``, as a robot counting its own control periods knows it. Camera
    arrays are C-contiguous (the estimators' kernels compile for that layout).
    """
    obs = np.asarray(obs, dtype=np.float64)
    time = float(obs[0, 0])
    if dt:
        time = round(time / dt) * dt
    odo = obs[:, 1:4]
    head = obs[:, 4]
    if layout.mode == "camera":
        names = ("ball", "robot", "landmark")
        starts = np.array([layout.section_start[k] for k in names])
        counts = np.array([layout.section_slots[k] for k in names])
        # robot codes: team, ident + 1; landmark codes: -, id + 1, type + 1
        b, r, lm = camera_percepts(np.ascontiguousarray(obs), len(HEADER), SLOT_WIDTH, starts, counts, *_VAR_FLOOR)
        c = np.ascontiguousarray  # the kernels take contiguous arrays
        return Percepts(time, c(odo), c(head), "camera", b[0], b[1], b[2], r[0], r[1], r[2], c(r[3][..., 0]), c(r[3][..., 1] - 1),
                        lm[0], lm[1], lm[2], c(lm[3][..., 1] - 1), c(lm[3][..., 2] - 1))
    G = GlobalSlot  # seen, x, y(, theta) then their variances
    b = layout.slots(obs, "ball")[:, 0]
    r = layout.slots(obs, "robot")
    return Percepts(time, np.ascontiguousarray(odo), np.ascontiguousarray(head), "global_eye", ge_ball=b[:, G.SEEN:G.Y + 1],
                    ge_ball_R=diagonal_covariance(np.maximum(b[:, G.VAR_X:G.VAR_Y + 1], 1e-10)),
                    ge_robots=r[..., G.SEEN:G.THETA + 1],
                    ge_robots_R=diagonal_covariance(np.maximum(r[..., G.VAR_X:G.VAR_THETA + 1], 1e-10)))
