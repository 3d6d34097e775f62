"""Injected faults: a misled self-localisation, a ghost-seeing camera, radio blackouts.

All off by default (:class:`~robocup_env.config.FaultsConfig`). The faults draw only
from their own generator (spawned from the reset seed), so a fault changes nothing but
what it is meant to: with faults off every other stream is bit-identical, and a ghost
ball does not shift the real detections' noise.

* **Biased self-localisation** (``faults.biased_agent``): from ``faults.start_time`` that
  robot's *landmark* detections are computed as if it stood at T(pose), T a fixed rigid
  transform of the field frame drawn once per reset (:func:`bias_transform`); its ball
  and robot detections and its odometry stay true. Its self-localisation converges to
  T(pose), so everything it reports in the field frame is off by T, the SPL's classic
  failure (``"mirror"``: the symmetric field's other half).
* **Ghost-seeing camera** (``faults.ghost_agent``): a persistent false ball at a spot drawn
  uniformly on the field per reset (:func:`draw_ghost_spot`), detected like a real ball
  (cone, range, occlusion, the same noise model) with probability
  ``faults.ghost_detection_prob`` per frame.
* **Burst loss** (``faults.burst_loss_periods``): every message sent within a period is
  lost for every receiver (:func:`in_periods`, used by :class:`~robocup_env.comm.Channel`).

A rigid transform T is an array (3,) = (tx, ty, phi): a field point p maps to
R(phi) p + (tx, ty) and a heading theta to theta + phi.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .config import FieldConfig, RoboCupConfig
from .geometry import wrap_angle

__all__ = ["bias_transform", "apply_pose_transform", "apply_point_transform", "draw_ghost_spot", "in_periods",
           "SensorFaults", "FaultInjector"]


def bias_transform(mode: str, offset: float, rng: np.random.Generator) -> np.ndarray:
    """The rigid transform T (3,) = (tx, ty, phi) of a misled self-localisation.

    Draws exactly one uniform variate whatever the mode (the stream never depends on it).

    Args:
        mode: ``"offset"``: translate by ``offset`` m in a direction uniform in [-pi, pi);
            ``"mirror"``: rotate the field by pi about the centre spot.
        offset: m, the translation of ``"offset"`` mode (ignored by ``"mirror"``).
        rng: the faults generator.

    Raises:
        ValueError: for an unknown mode.
    """
    direction = -math.pi + 2 * math.pi * float(rng.random())
    if mode == "offset":
        return np.array([offset * math.cos(direction), offset * math.sin(direction), 0.0])
    if mode == "mirror":
        return np.array([0.0, 0.0, math.pi])
    raise ValueError(f"invalid bias mode {mode!r} (must be 'offset' or 'mirror')")


def apply_point_transform(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Field points (..., 2) in m mapped by T (3,): R(phi) p + (tx, ty)."""
    p = np.asarray(points, dtype=np.float64)
    c, s = math.cos(transform[2]), math.sin(transform[2])
    return np.stack([c * p[..., 0] - s * p[..., 1] + transform[0],
                     s * p[..., 0] + c * p[..., 1] + transform[1]], axis=-1)


def apply_pose_transform(poses: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Field-frame poses (..., 3) = (x, y, theta) mapped by T (3,); headings wrapped to (-pi, pi].

    The mirror transform (0, 0, pi) maps (x, y, theta) to (-x, -y, theta + pi).
    """
    p = np.asarray(poses, dtype=np.float64)
    out = np.empty(p.shape)
    out[..., :2] = apply_point_transform(p[..., :2], transform)
    out[..., 2] = wrap_angle(p[..., 2] + transform[2])
    return out


def draw_ghost_spot(field: FieldConfig, rng: np.random.Generator) -> np.ndarray:
    """A field point (2,) in m uniform on the field inside the lines (two uniform variates)."""
    u = rng.random(2)
    return np.array([(2 * u[0] - 1) * field.half_length, (2 * u[1] - 1) * field.half_width])


def in_periods(time: float, periods: tuple[tuple[float, float], ...]) -> bool:
    """Whether ``time`` (s) lies in one of the half-open periods [start, end)."""
    return any(start <= time < end for start, end in periods)


class SensorFaults(NamedTuple):
    """The sensor faults active in one frame (from :meth:`FaultInjector.sensor_faults`).

    Attributes:
        biased: observer index of the misled robot, -1 for none.
        biased_pose: (3,) the pose T(pose) its landmark detections are computed from.
        ghost: observer index of the ghost-seeing robot, -1 for none.
        ghost_spot: (2,) field-frame position of the ghost ball, m.
        ghost_prob: probability the ghost is detected while in view.
        rng: the faults generator (the ghost's detection and noise draws).
    """

    biased: int
    biased_pose: np.ndarray
    ghost: int
    ghost_spot: np.ndarray
    ghost_prob: float
    rng: np.random.Generator


class FaultInjector:
    """The faults of one match: draws T and the ghost spot per reset, reports what is active.

    Args:
        config: the match configuration (its ``faults`` section).
        agents: agent names in ``possible_agents`` order.
    """

    def __init__(self, config: RoboCupConfig, agents: list[str]) -> None:
        fc = config.faults
        self.config = config
        self._biased = agents.index(fc.biased_agent) if fc.biased_agent else -1
        self._ghost = agents.index(fc.ghost_agent) if fc.ghost_agent else -1
        self._agents = list(agents)
        self.transform: np.ndarray | None = None
        self.spot: np.ndarray | None = None
        self._rng: np.random.Generator | None = None

    @property
    def any_sensor_fault(self) -> bool:
        """Whether a biased or ghost fault is configured at all."""
        return self._biased >= 0 or self._ghost >= 0

    def reset(self, rng: np.random.Generator) -> None:
        """Draw T (one variate) and the ghost spot (two variates), whatever is configured."""
        fc = self.config.faults
        self._rng = rng
        self.transform = bias_transform(fc.bias_mode, fc.bias_offset, rng)
        self.spot = draw_ghost_spot(self.config.field, rng)

    def active(self, time: float) -> bool:
        """Whether the biased and ghost faults are on at ``time`` (s since reset)."""
        return time >= self.config.faults.start_time

    def fault_pose(self, agent: str, poses: np.ndarray, time: float) -> np.ndarray | None:
        """T(pose) (3,) of ``agent`` if it is the misled robot and the fault is on, else None.

        Args:
            agent: an agent name.
            poses: (2n, 3) true poses in ``possible_agents`` order.
            time: s since reset.
        """
        i = self._agents.index(agent)
        if i != self._biased or not self.active(time):
            return None
        return apply_pose_transform(poses[i], self.transform)

    def ghost_spot(self, time: float) -> np.ndarray | None:
        """The ghost ball's field position (2,) while the ghost fault is on, else None."""
        if self._ghost < 0 or not self.active(time):
            return None
        return self.spot.copy()

    def sensor_faults(self, poses: np.ndarray, time: float) -> SensorFaults | None:
        """The faults for the frame at ``time`` given the true poses (2n, 3); None when none is on."""
        if not self.any_sensor_fault or not self.active(time):
            return None
        b = self._biased
        biased_pose = apply_pose_transform(poses[b], self.transform) if b >= 0 else np.zeros(3)
        return SensorFaults(b, biased_pose, self._ghost, self.spot, self.config.faults.ghost_detection_prob,
                            self._rng)
