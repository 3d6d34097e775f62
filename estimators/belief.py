"""Belief states: what a robot believes about the field, and its flat encoding.

All estimates are in the field frame (see :mod:`robocup_env.geometry`): the robot's own
pose (x, y, theta), the ball (x, y, vx, vy), teammates and opponents as positions
(x, y). Heading of other robots is not observable from range/bearing detections, so it
is not part of their estimates.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from gymnasium import spaces

from robocup_env.arrays import rank_in_groups

__all__ = ["Estimate", "Belief", "BeliefLayout", "BeliefArrays", "ArrayBeliefs"]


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
        trust: teammate -> trust in [0, 1] (the fused wrapper's reliability assessment:
            a teammate with trust below 0.5 is flagged unreliable); empty for estimators
            that do not assess teammates.
    """

    agent: str
    time: float
    self_pose: Estimate
    ball: Optional[Estimate]
    teammates: dict[str, Estimate] = field(default_factory=dict)
    opponents: list[Estimate] = field(default_factory=list)
    trust: dict[str, float] = field(default_factory=dict)

    @property
    def team(self) -> str:
        return self.agent.split("_")[0]


_IU3, _IU4 = np.triu_indices(3), np.triu_indices(4)
_IU3_FLAT, _IU4_FLAT = _IU3[0] * 3 + _IU3[1], _IU4[0] * 4 + _IU4[1]  # upper triangles of flattened matrices


class BeliefLayout:
    """Flat encoding of a :class:`Belief` (float32), fixed per team sizes.

    ==============  ==================================================================
    block           fields
    ==============  ==================================================================
    self (10)       x, y, theta, cov upper triangle (xx, xy, xt, yy, yt, tt), age
    ball (16)       present, x, y, vx, vy, cov upper triangle (10), age
    teammate (7)    present, x, y, cov (xx, xy, yy), age; ``mate_slots`` slots, one
                    per teammate in agent order
    opponent (7)    present, x, y, cov (xx, xy, yy), age; ``opponent_slots`` slots,
                    nearest first
    ==============  ==================================================================

    Absent entries are all zero. Ages are clipped to ``max_age`` seconds. With unequal
    sides every robot's vector has the same size: ``mate_slots`` is the larger team's
    size minus 1 (the smaller team's last teammate slots stay absent) and the default
    ``opponent_slots`` the larger team's size plus 2.

    Args:
        agents: ``possible_agents`` of the env.
        team_size: robots per team, an int or a pair (n_blue, n_red) (``config.team_sizes``).
        opponent_slots: opponent track slots (default ``max(team sizes) + 2``).
        max_age: age clip in seconds.
    """

    SELF, BALL, OTHER = 10, 16, 7

    def __init__(self, agents: list[str], team_size: int | tuple[int, int], opponent_slots: int | None = None,
                 max_age: float = 1e3) -> None:
        self.agents = list(agents)
        sizes = (team_size, team_size) if isinstance(team_size, int) else tuple(team_size)
        self.team_size = max(sizes)
        #: teammate slots of every vector (the larger team's size - 1)
        self.mate_slots = self.team_size - 1
        self.opponent_slots = opponent_slots if opponent_slots is not None else self.team_size + 2
        self.max_age = max_age
        self.size = self.SELF + self.BALL + self.OTHER * (self.mate_slots + self.opponent_slots)
        self._space = spaces.Box(-np.inf, np.inf, (self.size,), np.float32)
        n = len(self.agents)
        #: (N, N) slot of agent j among observer i's teammates (agent order), -1 otherwise
        self._mate_slots = np.full((n, n), -1)
        for i, a in enumerate(self.agents):
            for slot, mate in enumerate(self.teammates_of(a)):
                self._mate_slots[i, self.agents.index(mate)] = slot

    def space(self) -> spaces.Box:
        return self._space

    def teammates_of(self, agent: str) -> list[str]:
        team = agent.split("_")[0]
        return [a for a in self.agents if a.startswith(team + "_") and a != agent]

    def encode(self, belief: Belief) -> np.ndarray:
        """The (size,) float32 vector of ``belief``."""
        s, b = belief.self_pose, belief.ball
        others = [(slot, belief.teammates[mate]) for slot, mate in enumerate(self.teammates_of(belief.agent))
                  if mate in belief.teammates]
        me = s.mean[:2]
        opps = sorted(belief.opponents, key=lambda e: float(np.hypot(*(e.mean[:2] - me))))
        others += [(self.mate_slots + r, e) for r, e in enumerate(opps[: self.opponent_slots])]
        return self.encode_arrays(
            s.mean[None], s.cov[None], np.array([s.age]),
            np.array([b is not None]),
            np.zeros((1, 4)) if b is None else b.mean[None],
            np.zeros((1, 4, 4)) if b is None else b.cov[None],
            np.array([0.0 if b is None else b.age]),
            np.zeros(len(others), dtype=int), np.array([k for k, _ in others], dtype=int),
            np.array([e.mean[:2] for _, e in others]).reshape(-1, 2),
            np.array([e.cov[:2, :2] for _, e in others]).reshape(-1, 2, 2),
            np.array([e.age for _, e in others], dtype=float))[0]

    def encode_arrays(self, self_mean, self_cov, self_age, ball_present, ball_mean, ball_cov, ball_age,
                      owner, slot, mean, cov, age) -> np.ndarray:
        """Belief vectors (N, size) float32 of N robots at once, straight from arrays.

        Args:
            self_mean, self_cov, self_age: (N, 3), (N, 3, 3), (N,) own pose estimates.
            ball_present, ball_mean, ball_cov, ball_age: (N,), (N, 4), (N, 4, 4), (N,).
            owner, slot: (M,) the robot each other-robot estimate belongs to and its slot:
                0 .. mate_slots - 1 for teammates (in agent order), then opponents
                (nearest first).
            mean, cov, age: (M, 2), (M, 2, 2), (M,) those estimates.
        """
        n = len(self_mean)
        out = np.zeros((n, self.size), dtype=np.float32)
        out[:, 0:3] = self_mean
        out[:, 3:9] = self_cov.reshape(n, 9)[:, _IU3_FLAT]
        out[:, 9] = np.minimum(self_age, self.max_age)
        k = self.SELF
        ex = np.asarray(ball_present, dtype=bool)
        out[:, k] = ex
        out[:, k + 1:k + 5] = ball_mean
        out[:, k + 5:k + 15] = ball_cov.reshape(n, 16)[:, _IU4_FLAT]
        out[:, k + 15] = np.minimum(ball_age, self.max_age)
        out[~ex, k:k + self.BALL] = 0.0
        if len(owner):
            cols = (self.SELF + self.BALL + self.OTHER * np.asarray(slot, dtype=int))[:, None] + np.arange(self.OTHER)
            out[np.asarray(owner)[:, None], cols] = np.column_stack(
                [np.ones(len(owner)), mean[:, 0], mean[:, 1], cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1],
                 np.minimum(age, self.max_age)])
        return out

    def encode_picture(self, pic: "BeliefArrays") -> np.ndarray:
        """Belief vectors (N, size) of every robot from a :class:`BeliefArrays` snapshot:
        teammates go to their agent-order slot, opponents to the opponent slots nearest
        first (ties in row order)."""
        n = len(pic.self_mean)
        mate = pic.team > 0
        slot = np.full(len(pic.owner), -1)
        if mate.any():
            slot[mate] = self._mate_slots[pic.owner[mate], pic.ident[mate]]
        opp = ~mate
        if opp.any():
            rows = opp.nonzero()[0]
            d = pic.mean[rows] - pic.self_mean[pic.owner[rows], :2]
            order = rows[np.lexsort((d[:, 0] ** 2 + d[:, 1] ** 2, pic.owner[rows]))]
            rank = rank_in_groups(pic.owner[order])
            keep = rank < self.opponent_slots
            slot[order[keep]] = self.mate_slots + rank[keep]
        use = slot >= 0
        return self.encode_arrays(pic.self_mean, pic.self_cov, pic.self_age, pic.ball_exists, pic.ball_mean,
                                  pic.ball_cov, pic.ball_age, pic.owner[use], slot[use], pic.mean[use],
                                  pic.cov[use], pic.age[use])[:n]



@dataclass(frozen=True)
class BeliefArrays:
    """Every robot's belief at one step as arrays: a snapshot that owns its arrays (the
    filters that produced it may change afterwards; this does not).

    Attributes:
        time: seconds since reset.
        self_mean, self_cov, self_age: (N, 3), (N, 3, 3), (N,) own pose estimates.
        ball_exists, ball_mean, ball_cov, ball_age: (N,), (N, 4), (N, 4, 4), (N,).
        owner: (M,) the observer (row) each other-robot estimate belongs to, ascending.
        team: (M,) > 0 a teammate of the observer (then ``ident`` names it), <= 0 an
            opponent (or a robot of unknown team, counted with the opponents).
        ident: (M,) agent index of the estimated robot, -1 when unknown.
        mean, cov, age: (M, 2), (M, 2, 2), (M,) field-frame position estimates.
        trust: (N, N) trust of observer i in agent j (NaN where j is not a teammate of
            i), or None when the estimator assesses no teammates.
    """

    time: float
    self_mean: np.ndarray
    self_cov: np.ndarray
    self_age: np.ndarray
    ball_exists: np.ndarray
    ball_mean: np.ndarray
    ball_cov: np.ndarray
    ball_age: np.ndarray
    owner: np.ndarray
    team: np.ndarray
    ident: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    age: np.ndarray
    trust: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        for f in ("self_mean", "self_cov", "self_age", "ball_exists", "ball_mean", "ball_cov", "ball_age",
                  "owner", "team", "ident", "mean", "cov", "age", "trust"):
            a = getattr(self, f)
            if a is not None:
                a = np.array(a)  # a copy: the snapshot owns its data
                a.setflags(write=False)
                object.__setattr__(self, f, a)

    def belief(self, agents: list[str], i: int) -> Belief:
        """The :class:`Belief` of row ``i`` (``agents``: ``possible_agents``)."""
        self_pose = Estimate(self.self_mean[i], self.self_cov[i], float(self.self_age[i]))
        ball = Estimate(self.ball_mean[i], self.ball_cov[i], float(self.ball_age[i])) if self.ball_exists[i] else None
        lo, hi = np.searchsorted(self.owner, [i, i + 1])
        mates, opps = {}, []
        for k in range(lo, hi):
            e = Estimate(self.mean[k], self.cov[k], float(self.age[k]))
            if self.team[k] > 0:
                mates[agents[self.ident[k]]] = e
            else:
                opps.append(e)
        trust = {}
        if self.trust is not None:
            trust = {agents[j]: float(t) for j, t in enumerate(self.trust[i]) if np.isfinite(t)}
        return Belief(agents[i], self.time, self_pose, ball, mates, opps, trust)


class ArrayBeliefs(Mapping):
    """agent -> :class:`Belief` of one step, built on first access from a
    :class:`BeliefArrays` snapshot (so a mapping held from an earlier step keeps that
    step's beliefs)."""

    def __init__(self, arrays: BeliefArrays, agents: list[str]) -> None:
        self.arrays = arrays
        self._agents = list(agents)
        self._index = {a: i for i, a in enumerate(self._agents)}
        self._cache: dict[str, Belief] = {}

    def __getitem__(self, agent: str) -> Belief:
        b = self._cache.get(agent)
        if b is None:
            b = self._cache[agent] = self.arrays.belief(self._agents, self._index[agent])
        return b

    def __iter__(self) -> Iterator[str]:
        return iter(self._agents)

    def __len__(self) -> int:
        return len(self._agents)
