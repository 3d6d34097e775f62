"""PettingZoo parallel wrappers that replace observations with belief vectors.

A :class:`BeliefWrapper` runs its estimators on the raw camera frames in
``infos[agent]["camera"]`` after every ``reset``/``step`` and returns, per agent, the flat
belief vector of :class:`~estimators.belief.BeliefLayout`. ``wrapper.belief(agent)``
gives the structured :class:`~estimators.belief.Belief`. Estimators clear themselves on
``reset``. ``render()`` draws each robot's estimates with 2-sigma ellipses over the scene.
"""

from __future__ import annotations

import functools
import time as _time
from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from robocup_env import RoboCupEnv
from robocup_env.rules import kickoff_formation

from .belief import ArrayBeliefs, Belief, BeliefArrays, BeliefLayout
from .percepts import Percepts, read_percepts

__all__ = ["BeliefWrapper", "OracleBelief", "StageClock", "truth_beliefs"]


class StageClock:
    """Wall-clock seconds spent in named stages of estimation (for benchmarks).

    ``start()`` marks a time; each ``lap(stage)`` adds the time since the last mark to
    ``seconds[stage]`` and marks again.
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._mark = 0.0

    def start(self) -> None:
        self._mark = _time.perf_counter()

    def lap(self, stage: str) -> None:
        now = _time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._mark
        self._mark = now

    def clear(self) -> None:
        self.seconds = {}


class BeliefWrapper(BaseParallelWrapper):
    """Base class: subclasses implement :meth:`_reset_estimators` and :meth:`_estimate`.

    ``_estimate(obs, infos, actions)`` runs after every ``reset`` (``actions`` None) and
    ``step`` (the step's actions) and returns either a dict agent -> :class:`Belief` or a
    :class:`BeliefArrays` snapshot (encoded for all robots at once). Either way every
    belief handed out is a snapshot of its step: ``wrapper.beliefs`` (agent -> Belief)
    held from an earlier step keeps that step's values.

    Args:
        env: a ``robocup_env`` parallel env, possibly wrapped, but not by a belief wrapper.
        opponent_slots: opponent track slots of the belief vector (default the larger team's size + 2).
        overlay_agent: whose belief ``render()`` draws (default the first blue robot).

    Attributes:
        uses_radio: whether the estimator sends and receives over the team radio
            (``env.unwrapped.channel``); a match holds at most one such estimator.
    """

    uses_radio = False

    def __init__(self, env, opponent_slots: int | None = None, overlay_agent: str | None = None) -> None:
        self._check_wrappable(env)
        super().__init__(env)
        if not hasattr(self, "_ctor_kwargs"):
            self._ctor_kwargs = {"opponent_slots": opponent_slots, "overlay_agent": overlay_agent}
        base = env.unwrapped
        self.possible_agents = list(base.possible_agents)
        self.config = base.config
        #: (2n,) +1 blue, -1 red, in possible_agents order
        self.team_signs = base.config.team_signs
        self.layout = BeliefLayout(base.config, self.possible_agents, opponent_slots)
        self.overlay_agent = overlay_agent or self.possible_agents[0]
        if self.overlay_agent not in self.possible_agents:
            raise ValueError(f"unknown overlay_agent {overlay_agent!r}; expected one of {self.possible_agents}")
        self.beliefs: Mapping[str, Belief] = {}
        #: the latest BeliefArrays snapshot (estimators that produce arrays), else None
        self.picture: BeliefArrays | None = None
        #: steps estimated since the last reset (for benchmarks)
        self.estimate_calls = 0
        #: seconds per stage since the last reset (subclasses lap their own stages;
        #: "encode" is building the belief vectors, "other" the rest of a step)
        self.clock = StageClock()
        self._last_percepts: Percepts | None = None  # refilled by each step's _percepts
        if hasattr(base, "add_overlay"):
            base.add_overlay(self._draw)

    def _check_wrappable(self, env) -> None:
        """Refuse anything but a robocup_env parallel env, and belief wrappers anywhere in
        ``env``'s wrapper chain (a belief wrapper reads raw camera observations, which an
        inner one has replaced by belief vectors).

        Raises:
            TypeError: naming this class and what was passed.
        """
        name, passed = type(self).__name__, type(env).__name__
        base = getattr(env, "unwrapped", None)
        want = f"{name} wraps a robocup_env parallel env (robocup_env.parallel_env())"
        if not isinstance(base, RoboCupEnv):
            got = type(base if base is not None else env).__name__
            raise TypeError(f"{want}, got {got}" + ("" if got == passed else f" (passed {passed})"))
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"{want}, got {passed}, the AEC form (robocup_env.env()): pass the parallel form")
        inner, seen = env, set()
        while inner is not base and id(inner) not in seen:
            if isinstance(inner, BeliefWrapper):
                raise TypeError(f"{name} cannot wrap {passed}: it already holds the belief wrapper "
                                f"{type(inner).__name__}, whose observations are belief vectors, not camera "
                                f"frames; belief wrappers do not stack, wrap robocup_env.parallel_env() directly")
            seen.add(id(inner))
            inner = getattr(inner, "env", base)

    @property
    def estimate_seconds(self) -> float:
        """Wall-clock seconds spent estimating since the last reset (every stage of
        ``clock`` but building the belief vectors)."""
        return sum(v for k, v in self.clock.seconds.items() if k != "encode")

    @property
    def agents(self) -> list[str]:
        return self.env.agents

    def __reduce__(self):
        """Pickle by constructor arguments, like the env (``EzPickle``): a copy is a fresh,
        un-reset wrapper around a fresh env, so copies made by vector-env tools never share
        estimator state."""
        return (_rebuild, (type(self), self.env, self._ctor_kwargs))

    def observation_space(self, agent: str):
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.possible_agents}")
        return self.layout.space()

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self.estimate_reset(obs, infos, seed, options), infos

    def step(self, actions):
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self.estimate_step(obs, infos, actions), rewards, terms, truncs, infos

    def estimate_reset(self, obs: dict, infos: dict, seed: int | None = None,
                       options: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
        """Clear the estimators and estimate on what a reset of the raw env returned.

        ``reset`` is ``env.reset`` followed by this. It is public so that a wrapper that
        resets and steps the raw env itself (:class:`~estimators.teams.TeamBeliefs`, one
        estimator per team) can run several estimators on the same raw step.

        Args:
            obs, infos: the raw env's ``reset`` result (camera observations, not belief vectors).
            seed, options: the arguments that reset was called with.

        Returns:
            agent -> belief vector (float32, ``layout.size``).
        """
        self._reset_estimators(seed, options or {})
        self.estimate_calls = 0
        self.clock.start()
        self._store(self._estimate(obs, infos, None))
        self.clock.clear()
        return self._encode(obs)

    def estimate_step(self, obs: dict, infos: dict, actions: dict) -> dict[str, np.ndarray]:
        """One estimation step on what a step of the raw env returned (``step`` is
        ``env.step`` followed by this; see :meth:`estimate_reset`).

        Args:
            obs, infos: the raw env's ``step`` result.
            actions: the actions that step was given (a robot knows its own kick).

        Returns:
            agent -> belief vector.
        """
        self.clock.start()
        self._store(self._estimate(obs, infos, actions))
        self.clock.lap("other")
        self.estimate_calls += 1
        vectors = self._encode(obs)
        self.clock.lap("encode")
        return vectors

    def belief(self, agent: str) -> Belief:
        """The latest :class:`Belief` of ``agent``."""
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.possible_agents}")
        if agent not in self.beliefs:
            raise RuntimeError("belief() called before reset()")
        return self.beliefs[agent]

    def _initial_poses(self, options: dict, kicking: str = "blue", trust_options: bool = True) -> np.ndarray:
        """(N, 3) poses a robot knows at a (re)start: the kick-off formation, or where
        the reset options placed it (as the referee would tell it)."""
        poses, _ = kickoff_formation(self.config, kicking)
        if trust_options:
            for agent, pose in (options.get("poses") or {}).items():
                poses[self.possible_agents.index(agent)] = np.asarray(pose, dtype=float)
        return poses

    def _percepts(self, obs: dict) -> Percepts:
        """Every robot's percepts of this step as arrays (decoded from the observations).
        The same :class:`Percepts` every step, refilled: the next step overwrites it, so
        nothing may keep it (or its arrays) past the step's estimation."""
        layout = self.env.unwrapped.layout
        rows = np.array([obs[a] for a in self.possible_agents], dtype=np.float64)
        if layout.frame != "field":
            rows = layout.to_field(rows)  # float64, field frame
        # this step's percepts in the arrays of the last step's (only the step's estimation reads them)
        self._last_percepts = pc = read_percepts(rows, layout, self.config.dt, into=self._last_percepts)
        return pc

    def _kickoff_poses(self, info: dict, time: float) -> np.ndarray | None:
        """The formation every robot knows after a goal restored it (``info["kickoff"]``
        in a step, not at reset), or None."""
        if not (info.get("kickoff") and time > 0):
            return None
        return self._initial_poses({}, "red" if info.get("goal") == "blue" else "blue")

    def _store(self, result) -> None:
        if isinstance(result, BeliefArrays):
            self.picture = result
            self.beliefs = ArrayBeliefs(result, self.possible_agents)
        else:
            self.picture = None
            self.beliefs = result

    def _encode(self, obs: dict) -> dict[str, np.ndarray]:
        if self.picture is None:
            agents = list(obs)
            return dict(zip(agents, self.layout.encode_many([self.beliefs[a] for a in agents])))
        vec = self.layout.encode_picture(self.picture)
        if len(obs) == len(self.possible_agents):
            return dict(zip(self.possible_agents, vec))
        return {a: vec[self.possible_agents.index(a)] for a in obs}

    # ------------------------------------------------------------------ to implement
    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        raise NotImplementedError

    def _estimate(self, obs: dict, infos: dict, actions: dict | None) -> dict[str, Belief] | BeliefArrays:
        raise NotImplementedError

    # ------------------------------------------------------------------ overlay
    def _draw(self, canvas) -> None:
        if self.overlay_agent not in self.beliefs:
            return
        b = self.beliefs[self.overlay_agent]
        col = (255, 255, 0)
        canvas.ellipse(b.self_pose.mean, b.self_pose.cov, col)
        if b.ball is not None:
            canvas.ellipse(b.ball.mean, b.ball.cov, (255, 200, 0))
        for e in b.teammates.values():
            canvas.ellipse(e.mean, e.cov, (120, 200, 255))
        for e in b.opponents:
            canvas.ellipse(e.mean, e.cov, (255, 120, 120))


class OracleBelief(BeliefWrapper):
    """The truth with zero covariance and zero age: the upper bound of any estimator."""

    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        pass

    def _estimate(self, obs: dict, infos: dict, actions: dict | None) -> BeliefArrays:
        return truth_arrays(self.env.unwrapped.truth(), self.possible_agents)


def _rebuild(cls, env, kwargs):
    return cls(env, **kwargs)


@functools.lru_cache(maxsize=16)
def _truth_rows(agents: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    """The parts of :func:`truth_arrays` fixed by the agents: owner, team and ident of the
    other-robot rows, and the zero covariances and ages (read only; shared between calls,
    which is safe because :class:`BeliefArrays` copies what it is given)."""
    teams = [a.rsplit("_", 1)[0] for a in agents]
    n = len(agents)
    pairs = [(i, j) for i in range(n) for j in range(n) if j != i]
    m = len(pairs)
    rows = (np.array([i for i, _ in pairs], dtype=np.int64),
            np.array([1 if teams[i] == teams[j] else -1 for i, j in pairs], dtype=np.int64),
            np.array([j for _, j in pairs], dtype=np.int64),
            np.zeros((n, 3, 3)), np.zeros(n), np.ones(n, dtype=bool), np.zeros((n, 4, 4)), np.zeros((m, 2, 2)), np.zeros(m))
    for a in rows:
        a.setflags(write=False)
    return rows


def truth_arrays(truth, agents: list[str]) -> BeliefArrays:
    """The truth as every robot's belief, one :class:`BeliefArrays` snapshot: its own pose
    and the ball, then the other robots in ``agents`` order (teammates named, opponents
    not), all with zero covariance and age.

    Args:
        truth: the env's ``truth()``.
        agents: ``possible_agents`` (each robot's team read from its name).
    """
    owner, team, ident, z33, zn, yes, z44, z22, zm = _truth_rows(tuple(agents))
    return BeliefArrays(truth.time, truth.poses, z33, zn, yes, np.broadcast_to(truth.ball, (len(agents), 4)), z44, zn,
                        owner, team, ident, truth.poses[ident, :2], z22, zm)


def truth_beliefs(truth, agents: list[str]) -> dict[str, Belief]:
    """Beliefs equal to the truth (zero covariance, zero age) for every agent: each
    robot's teammates named, its opponents in ``agents`` order (the beliefs of
    :func:`truth_arrays`, which builds them).

    Args:
        truth: the env's ``truth()``.
        agents: ``possible_agents`` (each robot's team read from its name).
    """
    arrays = truth_arrays(truth, agents)
    return {a: arrays.belief(agents, i) for i, a in enumerate(agents)}
