"""Scripted policies.

:class:`RandomWalker` is the source study's random simulation: each robot walks with a
random forward speed and turn rate that change at random, is pushed away from nearby
robots by an r^-2 repulsion (the study's collision avoidance) and from the field
boundary, and is drawn toward the ball when the ball is near, kicking it when it lies at
its feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimators.belief import Belief
from robocup_env.config import RoboCupConfig

__all__ = ["RandomWalker", "RandomWalkerParams"]


@dataclass(frozen=True)
class RandomWalkerParams:
    """Tuning of :class:`RandomWalker` (SI units; speeds as fractions of the limits).

    Attributes:
        speed_change_prob: per-step probability of drawing a new forward speed.
        turn_change_prob: per-step probability of drawing a new turn rate.
        min_speed, max_speed: range of the random forward speed (fraction of max).
        max_turn: bound of the random turn rate (fraction of max).
        repulsion_gain: gain k of the repulsion k / r^2 (m^3/s).
        repulsion_radius: robots farther than this (m, centre to centre) are ignored.
        boundary_gain: gain of the r^-2 push away from the field's outer lines.
        attraction_radius: the ball attracts within this distance (m).
        kick_distance: kick when the ball centre is closer than this (m).
    """

    speed_change_prob: float = 0.05
    turn_change_prob: float = 0.1
    min_speed: float = 0.3
    max_speed: float = 1.0
    max_turn: float = 0.6
    repulsion_gain: float = 0.02
    repulsion_radius: float = 1.0
    boundary_gain: float = 0.02
    attraction_radius: float = 1.5
    kick_distance: float = 0.35

    def __post_init__(self) -> None:
        for name in ("speed_change_prob", "turn_change_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"invalid RandomWalkerParams: {name}={v!r} (must lie in [0, 1])")
        for name in ("repulsion_gain", "repulsion_radius", "boundary_gain", "attraction_radius",
                     "kick_distance", "max_turn"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"invalid RandomWalkerParams: {name}={v!r} (must be finite and >= 0)")
        if not 0.0 <= self.min_speed <= self.max_speed <= 1.0:
            raise ValueError(f"invalid RandomWalkerParams: min_speed={self.min_speed!r}, "
                             f"max_speed={self.max_speed!r} (need 0 <= min <= max <= 1)")


class RandomWalker:
    """The source study's random walker (see the module docstring).

    Args:
        config: the match configuration (walking limits, field size).
        params: tuning; defaults as in :class:`RandomWalkerParams`.
    """

    def __init__(self, config: RoboCupConfig | None = None, params: RandomWalkerParams | None = None) -> None:
        self.config = config or RoboCupConfig()
        self.params = params or RandomWalkerParams()
        self._rng = np.random.default_rng()
        self._speed = 0.5
        self._turn = 0.0

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        p = self.params
        self._speed = float(self._rng.uniform(p.min_speed, p.max_speed))
        self._turn = float(self._rng.uniform(-p.max_turn, p.max_turn))

    def act(self, belief: Belief) -> np.ndarray:
        p, rc, fc = self.params, self.config.robot, self.config.field
        u = self._rng.random(4)
        if u[0] < p.speed_change_prob:
            self._speed = p.min_speed + (p.max_speed - p.min_speed) * u[2]
        if u[1] < p.turn_change_prob:
            self._turn = p.max_turn * (2 * u[3] - 1)
        x, y, th = belief.self_pose.mean
        heading = np.array([math.cos(th), math.sin(th)])
        desired = self._speed * rc.max_forward * heading  # m/s, field frame
        me = np.array([x, y])
        others = [e.mean[:2] for e in belief.teammates.values()] + [e.mean[:2] for e in belief.opponents]
        for q in others:
            d = me - q
            r = float(np.hypot(*d))
            if 1e-6 < r < p.repulsion_radius:
                desired += p.repulsion_gain * d / r ** 3  # k / r^2 along d / r
        for dist, normal in ((fc.half_length - x, (-1, 0)), (fc.half_length + x, (1, 0)),
                             (fc.half_width - y, (0, -1)), (fc.half_width + y, (0, 1))):
            r = max(dist + 0.3, 0.05)
            desired += p.boundary_gain / r ** 2 * np.asarray(normal, dtype=float)
        turn = self._turn
        kick = -1.0
        if belief.ball is not None:
            to_ball = belief.ball.mean[:2] - me
            rb = float(np.hypot(*to_ball))
            if rb < p.attraction_radius:
                bearing = math.atan2(to_ball[1], to_ball[0]) - th
                bearing = math.atan2(math.sin(bearing), math.cos(bearing))
                desired = desired + rc.max_forward * to_ball / max(rb, 1e-6)
                turn = float(np.clip(2.0 * bearing / rc.max_turn, -1, 1))
                if rb < p.kick_distance and abs(bearing) < 0.5:
                    kick = 1.0
        c, s = math.cos(th), math.sin(th)
        fwd = c * desired[0] + s * desired[1]
        left = -s * desired[0] + c * desired[1]
        fwd = fwd / rc.max_forward if fwd >= 0 else fwd / rc.max_backward
        return np.clip(np.array([fwd, left / rc.max_sideways, turn, kick], dtype=np.float32), -1, 1)
