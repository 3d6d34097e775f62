"""Estimation metrics: beliefs scored against ground truth (only benchmarks read truth)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimators.belief import Belief
from robocup_env.geometry import wrap_angle
from robocup_env.physics import WorldState

__all__ = ["ErrorAccumulator"]


@dataclass
class ErrorAccumulator:
    """Accumulates squared errors of self pose and ball over robots and steps.

    ``availability_radius``: a ball estimate counts as available when it exists and lies
    within this distance (m) of the truth.
    """

    availability_radius: float = 0.5
    _pos: list = field(default_factory=list)
    _head: list = field(default_factory=list)
    _ball: list = field(default_factory=list)
    _avail: list = field(default_factory=list)

    def add(self, truth: WorldState, beliefs: dict[str, Belief], agents: list[str]) -> None:
        for i, a in enumerate(agents):
            b = beliefs[a]
            e = b.self_pose.mean[:2] - truth.poses[i, :2]
            self._pos.append(float(e @ e))
            self._head.append(float(wrap_angle(b.self_pose.mean[2] - truth.poses[i, 2])) ** 2)
            if b.ball is None:
                self._avail.append(0.0)
            else:
                eb = b.ball.mean[:2] - truth.ball[:2]
                d2 = float(eb @ eb)
                self._ball.append(d2)
                self._avail.append(1.0 if d2 <= self.availability_radius ** 2 else 0.0)

    def summary(self) -> dict[str, float]:
        """RMSE of self position (m), heading (deg), ball (m), and ball availability (0..1)."""
        def rmse(v):
            return float(np.sqrt(np.mean(v))) if v else float("nan")
        return {
            "self_pos_rmse_m": rmse(self._pos),
            "self_heading_rmse_deg": float(np.degrees(rmse(self._head))),
            "ball_rmse_m": rmse(self._ball),
            "ball_availability": float(np.mean(self._avail)) if self._avail else float("nan"),
        }
