"""Percepts of all robots as arrays, read from the flat observations.

The estimators read the same numbers as ``infos[agent]["camera"]`` (the observation is
its encoding, see :mod:`robocup_env.spaces`), but as stacked arrays so one step of
estimation for every robot is a handful of array operations.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from robocup_env.spaces import HEADER, SLOT_WIDTH, GlobalSlot, ObservationLayout

from .kernels import camera_percepts_into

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
_SECTIONS = ("ball", "robot", "landmark")


_SECTION_SLOTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # layout -> (starts, counts)
_LAST_SECTIONS: list = [None, None]  # the last layout looked up and its sections (the common case)
_FIELDS = tuple(Percepts.__dataclass_fields__)
_CAMERA_ARRAYS = _FIELDS[1:3] + _FIELDS[4:17]  # the arrays camera_percepts_into fills, in its order


def _sections(layout: ObservationLayout) -> tuple[np.ndarray, tuple[int, int, int]]:
    """First slot and slot count of the ball, robot and landmark sections of ``layout``
    (computed once per layout)."""
    if layout is _LAST_SECTIONS[0]:
        return _LAST_SECTIONS[1]
    got = _SECTION_SLOTS.get(layout)
    if got is None:
        got = _SECTION_SLOTS[layout] = (np.array([layout.section_start[k] for k in _SECTIONS]),
                                        tuple(int(layout.section_slots[k]) for k in _SECTIONS))
    _LAST_SECTIONS[:] = layout, got
    return got


def _camera_percepts(time: float, obs: np.ndarray, layout: ObservationLayout, into: Percepts | None) -> Percepts:
    """Camera-mode :class:`Percepts` of C-contiguous ``obs`` (N, layout.size): new arrays
    (or those of ``into``) filled by ``camera_percepts_into``, set on the (frozen) instance
    directly, as the dataclass's ``__init__`` would."""
    starts, (nb, nr, nl) = _sections(layout)
    n = len(obs)
    if into is None:
        e, i8 = np.empty, np.int64
        arrays = (e((n, 3)), e(n), e((n, nb), np.bool_), e((n, nb, 2)), e((n, nb, 2)), e((n, nr), np.bool_), e((n, nr, 2)),
                  e((n, nr, 2)), e((n, nr), i8), e((n, nr), i8), e((n, nl), np.bool_), e((n, nl, 2)), e((n, nl, 2)),
                  e((n, nl), i8), e((n, nl), i8))
        pc = object.__new__(Percepts)
        pc.__dict__.update(zip(_FIELDS, (time,) + arrays[:2] + ("camera",) + arrays[2:] + (None,) * 4))
    else:
        if not isinstance(into, Percepts):
            raise TypeError(f"read_percepts: into must be Percepts (from an earlier call) or None, got {type(into).__name__}")
        d = into.__dict__
        if not (d["mode"] == "camera" and d["odometry"].shape[0] == n and d["ball_seen"].shape[1] == nb
                and d["rb_seen"].shape[1] == nr and d["lm_seen"].shape[1] == nl):
            raise ValueError(f"read_percepts: into holds {d['mode']} percepts of another shape than these {n} robots' "
                             f"observations ({nb} ball, {nr} robot, {nl} landmark slots)")
        arrays = tuple(d[f] for f in _CAMERA_ARRAYS)
        d["time"] = time
        pc = into
    camera_percepts_into(obs, len(HEADER), SLOT_WIDTH, starts, *_VAR_FLOOR, *arrays)
    return pc


def read_percepts(obs: np.ndarray, layout: ObservationLayout, dt: float | None = None,
                  into: Percepts | None = None) -> Percepts:
    """Percepts from stacked observations ``obs`` (N, layout.size), float64.

    Relies on the layout's promise that unused slots are all zero: their codes decode to
    "unknown" (team 0, id -1, type -1) without masking. With the control period ``dt``
    the time (float32 in the observation, so 1.2 s reads as 1.2000000477) is snapped to
    its multiple of ``dt``, as a robot counting its own control periods knows it. Camera
    arrays are C-contiguous (the estimators' kernels compile for that layout).

    Args:
        into: camera mode: percepts an earlier call returned for the same layout and robots,
            refilled in place (every array overwritten) and returned instead of new ones;
            an estimator passes its own step's percepts, which nothing else holds. Ignored
            in ``global_eye`` mode.

    Raises:
        ValueError: ``obs`` is not (N >= 1, layout.size), or ``into`` is of another shape.
        TypeError: ``into`` is not :class:`Percepts`.
    """
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[0] < 1 or obs.shape[1] != layout.size:
        raise ValueError(f"read_percepts: obs must be (N >= 1, layout.size={layout.size}) observations; got shape {obs.shape}")
    time = float(obs[0, 0])
    if dt:
        time = round(time / dt) * dt
    if layout.mode == "camera":
        # robot codes: team, ident + 1; landmark codes: -, id + 1, type + 1
        return _camera_percepts(time, np.ascontiguousarray(obs), layout, into)
    odo = obs[:, 1:4]
    head = obs[:, 4]
    G = GlobalSlot  # seen, x, y(, theta) then their variances
    b = layout.slots(obs, "ball")[:, 0]
    r = layout.slots(obs, "robot")
    return Percepts(time, np.ascontiguousarray(odo), np.ascontiguousarray(head), "global_eye", ge_ball=b[:, G.SEEN:G.Y + 1],
                    ge_ball_R=diagonal_covariance(np.maximum(b[:, G.VAR_X:G.VAR_Y + 1], 1e-10)),
                    ge_robots=r[..., G.SEEN:G.THETA + 1],
                    ge_robots_R=diagonal_covariance(np.maximum(r[..., G.VAR_X:G.VAR_THETA + 1], 1e-10)))
