"""Belief states: what a robot believes about the field, and its flat encoding.

All estimates are in the field frame (see :mod:`robocup_env.geometry`): the robot's own
pose (x, y, theta), the ball (x, y, vx, vy), teammates and opponents as positions
(x, y). Heading of other robots is not observable from range/bearing detections, so it
is not part of their estimates.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from gymnasium import spaces

from .vector_kernels import FRAME_CODES, encode_snapshot, encode_vectors

__all__ = ["Estimate", "Belief", "BeliefLayout", "BeliefArrays", "ArrayBeliefs", "MAX_AGE"]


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


#: seconds at which every age in a belief vector saturates (ages are scaled to [0, 1])
MAX_AGE = 10.0
#: bound of scaled velocities (m/s over ``robot.kick_speed``); faster balls are clipped
MAX_SCALED_SPEED = 2.0

_SELF_FIELD = ("x", "y", "cos", "sin", "sd_x", "sd_y", "sd_theta", "r_xy", "r_xt", "r_yt", "age")
_SELF_ROBOT = ("cos", "sin", "sd_x", "sd_y", "sd_theta", "r_xy", "r_xt", "r_yt", "age")
_GOAL = ("goal_x", "goal_y", "post_left_x", "post_left_y", "post_right_x", "post_right_y")
_BALL = ("known", "x", "y", "vx", "vy", "velocity_known", "sd_x", "sd_y", "sd_vx", "sd_vy",
         "r_xy", "r_xvx", "r_xvy", "r_yvx", "r_yvy", "r_vxvy", "age")
_OTHER = ("present", "x", "y", "sd_x", "sd_y", "r_xy", "age")


class BeliefLayout:
    """Flat encoding of a :class:`Belief` (float32), scaled to about [-1, 1] and bounded,
    in the configuration's ``observation_frame``.

    Scales: positions and position standard deviations divide by the carpet's half
    length ``P`` (5.2 m on the current field), velocities and their deviations by
    ``robot.kick_speed`` ``V`` (3 m/s), heading deviations by pi; ages saturate at
    ``max_age`` (10 s) and divide by it. Covariances are given as standard deviations and
    correlations (``r_ab`` = cov_ab / (sd_a sd_b), 0 where a deviation is 0). Every entry
    is clipped to :meth:`space`'s bounds (an estimate off the carpet sits on its edge).

    Frames (the config's ``observation_frame``):

    * ``"field"``: the field frame for every robot.
    * ``"team"``: a red robot's estimates rotated by pi (positions and velocities
      negated, heading + pi; covariances are unchanged by that rotation but for the
      position-heading correlations, negated), so each team attacks +x and one shared
      policy plays either side.
    * ``"robot"``: ego-centric. Everything relative to the robot's estimated pose, in
      its frame (+x along the heading): ball, teammates, opponents, and the opponent
      goal's centre and posts (``post_left`` at +y seen from the own half). The self block
      keeps the heading (team frame) as cos/sin and the pose covariance rotated into the
      robot frame. Relative positions lie within ``D`` = carpet diagonal / ``P``.

    =========================  ===================================================
    Args:
        config: the env's :class:`~robocup_env.RoboCupConfig` (frame, field, kick speed).
        agents: ``possible_agents`` of the env.
        opponent_slots: opponent track slots (default ``m + 2``).
        max_age: seconds at which ages saturate.
    """

    def __init__(self, config, agents: list[str], opponent_slots: int | None = None,
                 max_age: float = MAX_AGE) -> None:
        self.config = config
        self.frame = config.observation_frame
        self.agents = list(agents)
        teams = np.array([a.split("_")[0] for a in self.agents])
        self.team_size = int(max((teams == "blue").sum(), (teams == "red").sum()))
        #: teammate slots of every vector (the larger team's size - 1)
        self.mate_slots = self.team_size - 1
        self.opponent_slots = opponent_slots if opponent_slots is not None else self.team_size + 2
        self.max_age = float(max_age)
        fc = config.field
        self.position_scale = fc.carpet_half_length
        self.speed_scale = config.robot.kick_speed
        #: (N,) -1 where a robot's field-frame quantities are rotated by pi, else +1
        self.sign = np.where((teams == "red") & (self.frame != "field"), -1.0, 1.0)
        #: (3, 2) the opponent goal's centre, left and right posts in the team frame, m
        self.goal_points = np.array([[fc.length / 2, 0.0], [fc.length / 2, fc.goal_width / 2],
                                     [fc.length / 2, -fc.goal_width / 2]])
        self.self_fields = _SELF_ROBOT if self.frame == "robot" else _SELF_FIELD
        blocks = [("self", self.self_fields)] + ([("goal", _GOAL)] if self.frame == "robot" else [])
        blocks += [("ball", _BALL)]
        blocks += [(f"mate{k}", _OTHER) for k in range(self.mate_slots)]
        blocks += [(f"opp{k}", _OTHER) for k in range(self.opponent_slots)]
        #: the name of every entry, "block.field" (e.g. "ball.sd_vx", "opp0.x")
        self.names = [f"{b}.{f}" for b, fs in blocks for f in fs]
        self._index = {name: i for i, name in enumerate(self.names)}
        self.size = len(self.names)
        self.SELF, self.BALL, self.OTHER = len(self.self_fields), len(_BALL), len(_OTHER)
        self._ball0 = self._index["ball.known"]
        self._other0 = self._ball0 + self.BALL
        self.low, self.high = self._bounds()
        self._space = spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32), (self.size,), np.float32)
        # the encoding kernel's constants
        self._frame_code = FRAME_CODES[self.frame]
        self._scales = np.array([self.position_scale, self.speed_scale, self.max_age])
        self._offsets = np.array([self.size, self.SELF, self._ball0, self._other0], dtype=np.int64)
        self._slot_counts = np.array([self.mate_slots, self.opponent_slots], dtype=np.int64)
        n = len(self.agents)
        #: (N, N) slot of agent j among observer i's teammates (agent order), -1 otherwise
        self._mate_slots = np.full((n, n), -1, dtype=np.int64)
        for i, a in enumerate(self.agents):
            for slot, mate in enumerate(self.teammates_of(a)):
                self._mate_slots[i, self.agents.index(mate)] = slot

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        fc, p = self.config.field, self.position_scale
        if self.frame == "robot":
            d = 2 * np.hypot(fc.carpet_half_length, fc.carpet_half_width) / p
            xy = {"x": (-d, d), "y": (-d, d)}
        else:
            xy = {"x": (-fc.carpet_half_length / p, fc.carpet_half_length / p),
                  "y": (-fc.carpet_half_width / p, fc.carpet_half_width / p)}
        low, high = np.zeros(self.size), np.ones(self.size)
        for i, name in enumerate(self.names):
            f = name.split(".")[1]
            key = f[-1] if f.endswith(("_x", "_y")) and not f.startswith("sd") else f
            if key in xy:
                low[i], high[i] = xy[key]
            elif f in ("vx", "vy"):
                low[i], high[i] = -MAX_SCALED_SPEED, MAX_SCALED_SPEED
            elif f in ("cos", "sin") or f.startswith("r_"):
                low[i] = -1.0
        return low, high

    def space(self) -> spaces.Box:
        return self._space

    def index(self, name: str) -> int:
        """Position of the entry ``name`` ("block.field", see :attr:`names`) in the vector."""
        try:
            return self._index[name]
        except KeyError:
            raise ValueError(f"no belief vector entry {name!r}; entries are {self.names}") from None

    def describe(self) -> list[tuple[int, int, str, str]]:
        """(start index, length, block, fields) rows documenting the layout."""
        rows, start = [], 0
        while start < self.size:
            block = self.names[start].split(".")[0]
            end = start
            while end < self.size and self.names[end].split(".")[0] == block:
                end += 1
            rows.append((start, end - start, block, ", ".join(n.split(".")[1] for n in self.names[start:end])))
            start = end
        return rows

    def teammates_of(self, agent: str) -> list[str]:
        team = agent.split("_")[0]
        return [a for a in self.agents if a.startswith(team + "_") and a != agent]

    def encode(self, belief: Belief) -> np.ndarray:
        """The (size,) float32 vector of ``belief`` (in the layout's frame for ``belief.agent``)."""
        return self.encode_many([belief])[0]

    def encode_many(self, beliefs: list[Belief]) -> np.ndarray:
        """The (len(beliefs), size) float32 vectors of several beliefs, in one pass."""
        if not beliefs:
            return np.zeros((0, self.size), dtype=np.float32)
        rows = []  # (row, slot, estimate) of every teammate and opponent kept
        for i, belief in enumerate(beliefs):
            rows += [(i, slot, belief.teammates[mate]) for slot, mate in enumerate(self.teammates_of(belief.agent))
                     if mate in belief.teammates]
            me = belief.self_pose.mean[:2]
            opps = sorted(belief.opponents, key=lambda e: float(np.hypot(*(e.mean[:2] - me))))
            rows += [(i, self.mate_slots + r, e) for r, e in enumerate(opps[: self.opponent_slots])]
        balls = [b.ball for b in beliefs]
        return self.encode_arrays(
            np.array([self.agents.index(b.agent) for b in beliefs]),
            np.array([b.self_pose.mean for b in beliefs]), np.array([b.self_pose.cov for b in beliefs]),
            np.array([b.self_pose.age for b in beliefs]),
            np.array([e is not None for e in balls]),
            np.array([np.zeros(4) if e is None else e.mean for e in balls]),
            np.array([np.zeros((4, 4)) if e is None else e.cov for e in balls]),
            np.array([0.0 if e is None else e.age for e in balls]),
            np.array([i for i, _, _ in rows], dtype=int), np.array([k for _, k, _ in rows], dtype=int),
            np.array([e.mean[:2] for _, _, e in rows]).reshape(-1, 2),
            np.array([e.cov[:2, :2] for _, _, e in rows]).reshape(-1, 2, 2),
            np.array([e.age for _, _, e in rows], dtype=float))

    def encode_arrays(self, observer, self_mean, self_cov, self_age, ball_present, ball_mean, ball_cov, ball_age,
                      owner, slot, mean, cov, age) -> np.ndarray:
        """Belief vectors (N, size) float32 of N robots at once, straight from field-frame arrays
        (one call of the compiled :func:`~estimators.vector_kernels.encode_vectors`).

        Args:
            observer: (N,) agent index (in ``agents``) of each row's robot.
            self_mean, self_cov, self_age: (N, 3), (N, 3, 3), (N,) own pose estimates.
            ball_present, ball_mean, ball_cov, ball_age: (N,), (N, 4), (N, 4, 4), (N,);
                a non-finite velocity variance means the velocity is unknown.
            owner, slot: (M,) the row each other-robot estimate belongs to and its slot:
                0 .. m - 2 for teammates (in agent order), then opponents (nearest first);
                an estimate with a negative slot is left out.
            mean, cov, age: (M, 2), (M, 2, 2), (M,) those estimates.
        """
        f, i = _floats, _ints
        return encode_vectors(self._frame_code, i(observer), self.sign, self._scales, self.goal_points, self.low,
                              self.high, f(self_mean), f(self_cov), f(self_age), _readonly(np.ascontiguousarray(ball_present, bool)),
                              f(ball_mean), f(ball_cov), f(ball_age), i(owner), i(slot), f(mean).reshape(-1, 2),
                              f(cov).reshape(-1, 2, 2), f(age), self._offsets)

    def encode_picture(self, pic: "BeliefArrays") -> np.ndarray:
        """Belief vectors (N, size) of every robot from a :class:`BeliefArrays` snapshot:
        teammates go to their agent-order slot, opponents to the opponent slots nearest
        first (ties in row order). One compiled call
        (:func:`~estimators.vector_kernels.encode_snapshot`; the snapshot's arrays are
        C-contiguous and of fixed dtypes)."""
        return encode_snapshot(self._frame_code, self.sign, self._scales, self.goal_points, self.low, self.high,
                               self._offsets, self._mate_slots, self._slot_counts, pic.self_mean, pic.self_cov,
                               pic.self_age, pic.ball_exists, pic.ball_mean, pic.ball_cov, pic.ball_age, pic.owner,
                               pic.team, pic.ident, pic.mean.reshape(-1, 2), pic.cov.reshape(-1, 2, 2), pic.age)


def _readonly(a: np.ndarray) -> np.ndarray:
    """``a`` as a read-only array (a view if it is writeable): the kernels see one array
    type whether their inputs come from a read-only :class:`BeliefArrays` or not, so they
    compile once."""
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def _floats(a) -> np.ndarray:
    return _readonly(np.ascontiguousarray(a, dtype=np.float64))


def _ints(a) -> np.ndarray:
    return _readonly(np.ascontiguousarray(a, dtype=np.int64))


_F, _I = np.float64, np.int64
#: the array fields of a BeliefArrays and their dtypes
_SNAPSHOT_DTYPES = (("self_mean", _F), ("self_cov", _F), ("self_age", _F), ("ball_exists", np.bool_), ("ball_mean", _F),
                    ("ball_cov", _F), ("ball_age", _F), ("owner", _I), ("team", _I), ("ident", _I), ("mean", _F),
                    ("cov", _F), ("age", _F), ("trust", _F))
_SNAPSHOT_FIELDS = tuple(f for f, _ in _SNAPSHOT_DTYPES[:-1])  # the array fields but the trust, in order


@dataclass(frozen=True)
class BeliefArrays:
    """Every robot's belief at one step as arrays: a snapshot that owns its arrays (the
    filters that produced it may change afterwards; this does not). The arrays are
    read-only C-contiguous copies, float64 but ``ball_exists`` (bool) and ``owner``,
    ``team``, ``ident`` (int64).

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
        d = self.__dict__  # frozen: fields are set through the instance dict, as object.__setattr__ would
        for f, dtype in _SNAPSHOT_DTYPES:
            a = d[f]
            if a is not None:
                a = np.array(a, dtype=dtype, order="C")  # a C-contiguous copy: the snapshot owns its data
                a.setflags(write=False)
                d[f] = a

    @classmethod
    def from_filters(cls, time: float, kept: tuple, fresh: tuple, trust: np.ndarray | None = None) -> "BeliefArrays":
        """The estimators' own constructor, without the conversions and checks of
        ``__init__``: ``kept`` are the leading fields (``self_mean`` on) as arrays that
        the filters keep changing (copied), ``fresh`` the fields after them as new arrays
        that nothing else holds (frozen as they are), ``trust`` copied. Every array must
        already be C-contiguous and of its field's dtype (the estimators' arrays are).

        Raises:
            ValueError: if ``kept`` and ``fresh`` do not give every array field once.
        """
        if len(kept) + len(fresh) != len(_SNAPSHOT_FIELDS):
            raise ValueError(f"BeliefArrays.from_filters: {len(kept)} kept + {len(fresh)} fresh arrays; "
                             f"the snapshot has {len(_SNAPSHOT_FIELDS)} array fields ({', '.join(_SNAPSHOT_FIELDS)})")
        obj = object.__new__(cls)
        d = obj.__dict__  # frozen: fields are set through the instance dict, as __post_init__ does
        d["time"] = time
        names = _SNAPSHOT_FIELDS
        for f, a in zip(names, kept):
            a = a.copy()
            a.setflags(write=False)
            d[f] = a
        for f, a in zip(names[len(kept):], fresh):
            a.setflags(write=False)
            d[f] = a
        if trust is not None:
            trust = trust.copy()
            trust.setflags(write=False)
        d["trust"] = trust
        return obj

    def belief(self, agents: Sequence[str], i: int) -> Belief:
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


@functools.lru_cache(maxsize=16)
def _agent_index(agents: tuple[str, ...]) -> dict[str, int]:
    """agent -> row of ``agents`` (shared by the mappings of every step; read only)."""
    return {a: i for i, a in enumerate(agents)}


class ArrayBeliefs(Mapping):
    """agent -> :class:`Belief` of one step, built on first access from a
    :class:`BeliefArrays` snapshot (so a mapping held from an earlier step keeps that
    step's beliefs)."""

    def __init__(self, arrays: BeliefArrays, agents: list[str]) -> None:
        self.arrays = arrays
        self._agents = tuple(agents)
        self._cache: dict[str, Belief] = {}

    def __getitem__(self, agent: str) -> Belief:
        b = self._cache.get(agent)
        if b is None:
            b = self._cache[agent] = self.arrays.belief(self._agents, _agent_index(self._agents)[agent])
        return b

    def __iter__(self) -> Iterator[str]:
        return iter(self._agents)

    def __len__(self) -> int:
        return len(self._agents)
