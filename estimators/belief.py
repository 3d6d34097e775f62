"""Belief states: what a robot believes about the field, and its flat encoding.

All estimates are in the field frame (see :mod:`robocup_env.geometry`): the robot's own
pose (x, y, theta), the ball (x, y, vx, vy), teammates and opponents as positions
(x, y). Heading of other robots is not observable from range/bearing detections, so it
is not part of their estimates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from gymnasium import spaces

__all__ = ["Estimate", "Belief", "BeliefLayout"]


@dataclass(frozen=True)
class Estimate:
    """A Gaussian estimate.

    Attributes:
        mean: (k,) field-frame mean (units per component: m, rad, m/s).
        cov: (k, k) covariance.
        age: seconds since the estimate was last updated by a measurement.
    """

    mean: np.ndarray
    cov: np.ndarray
    age: float = 0.0

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=np.float64)
        cov = np.asarray(self.cov, dtype=np.float64)
        if mean.ndim != 1 or cov.shape != (mean.size, mean.size):
            raise ValueError(f"Estimate needs mean (k,) and cov (k, k); got {mean.shape} and {cov.shape}")
        mean.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)


@dataclass(frozen=True)
class Belief:
    """One robot's belief about the field at one time.

    Attributes:
        agent: the believing robot.
        time: seconds since reset.
        self_pose: estimate of its own (x, y, theta).
        ball: estimate of (x, y, vx, vy), or None when there is none.
        teammates: agent name -> estimate of (x, y).
        opponents: one estimate of (x, y) per opponent track.
    """

    agent: str
    time: float
    self_pose: Estimate
    ball: Optional[Estimate]
    teammates: dict[str, Estimate] = field(default_factory=dict)
    opponents: list[Estimate] = field(default_factory=list)

    @property
    def team(self) -> str:
        return self.agent.split("_")[0]


_TRIU = {k: np.triu_indices(k) for k in (2, 3, 4)}


def _upper(cov: np.ndarray) -> np.ndarray:
    i, j = _TRIU[cov.shape[0]] if cov.shape[0] in _TRIU else np.triu_indices(cov.shape[0])
    return cov[i, j]


class BeliefLayout:
    """Flat encoding of a :class:`Belief` (float32), fixed per team size.

    ==============  ==================================================================
    block           fields
    ==============  ==================================================================
    self (10)       x, y, theta, cov upper triangle (xx, xy, xt, yy, yt, tt), age
    ball (16)       present, x, y, vx, vy, cov upper triangle (10), age
    teammate (7)    present, x, y, cov (xx, xy, yy), age; one per teammate, agent order
    opponent (7)    present, x, y, cov (xx, xy, yy), age; ``opponent_slots`` slots,
                    nearest first
    ==============  ==================================================================

    Absent entries are all zero. Ages are clipped to ``max_age`` seconds.

    Args:
        agents: ``possible_agents`` of the env.
        team_size: robots per team.
        opponent_slots: opponent track slots (default ``team_size + 2``).
        max_age: age clip in seconds.
    """

    SELF, BALL, OTHER = 10, 16, 7

    def __init__(self, agents: list[str], team_size: int, opponent_slots: int | None = None,
                 max_age: float = 1e3) -> None:
        self.agents = list(agents)
        self.team_size = team_size
        self.opponent_slots = opponent_slots if opponent_slots is not None else team_size + 2
        self.max_age = max_age
        self.size = self.SELF + self.BALL + self.OTHER * (team_size - 1 + self.opponent_slots)
        self._space = spaces.Box(-np.inf, np.inf, (self.size,), np.float32)

    def space(self) -> spaces.Box:
        return self._space

    def teammates_of(self, agent: str) -> list[str]:
        team = agent.split("_")[0]
        return [a for a in self.agents if a.startswith(team + "_") and a != agent]

    def encode(self, belief: Belief) -> np.ndarray:
        """The (size,) float32 vector of ``belief``."""
        out = np.zeros(self.size, dtype=np.float64)
        s = belief.self_pose
        out[0:3] = s.mean
        out[3:9] = _upper(s.cov)
        out[9] = min(s.age, self.max_age)
        k = self.SELF
        if belief.ball is not None:
            b = belief.ball
            out[k] = 1.0
            out[k + 1:k + 5] = b.mean
            out[k + 5:k + 15] = _upper(b.cov)
            out[k + 15] = min(b.age, self.max_age)
        k += self.BALL
        for mate in self.teammates_of(belief.agent):
            e = belief.teammates.get(mate)
            if e is not None:
                self._other(out, k, e)
            k += self.OTHER
        me = s.mean[:2]
        opps = sorted(belief.opponents, key=lambda e: float(np.hypot(*(e.mean[:2] - me))))
        for e in opps[: self.opponent_slots]:
            self._other(out, k, e)
            k += self.OTHER
        return out.astype(np.float32)

    def _other(self, out: np.ndarray, k: int, e: Estimate) -> None:
        out[k] = 1.0
        out[k + 1:k + 3] = e.mean[:2]
        c = e.cov[:2, :2]
        out[k + 3:k + 6] = (c[0, 0], c[0, 1], c[1, 1])
        out[k + 6] = min(e.age, self.max_age)
