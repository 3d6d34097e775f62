"""``TeamBeliefs``: a different estimator for each team of one match.

Belief wrappers estimate for every robot and do not stack. To play, say, fused beliefs
against per-robot EKF beliefs, :class:`TeamBeliefs` steps the raw env itself and runs
each team's estimator on the same raw step (through the estimators' public
:meth:`~estimators.wrappers.BeliefWrapper.estimate_reset` and
:meth:`~estimators.wrappers.BeliefWrapper.estimate_step`); each robot then gets its own
team's estimator's belief vector and :class:`~estimators.belief.Belief`::

    env = TeamBeliefs(robocup_env.parallel_env(), {"blue": FusedEKFBelief, "red": EKFBelief})
    obs, infos = env.reset(seed=0)
    env.belief("blue_1").trust   # from the fused estimator; env.belief("red_1") from the EKF

A team given ``None`` plays on raw observations (its robots' observations are the env's
own; ``belief`` refuses them): for SB3 policies trained on raw percepts.

Cost: the estimators' filters are batched over all robots, so each estimator estimates
for every robot and costs its full time per step; one estimator given to both teams runs
once. An estimator that talks over the team radio (``uses_radio``, the fused one) also
sends for the robots of the other team, which uses that team's budget but reaches no one
who listens (the other team's estimator does not read the radio); at most one such
estimator may play. :meth:`TeamBeliefs.comm_stats` counts the radio per team for the
teams whose estimator uses it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from .belief import Belief
from .wrappers import BeliefWrapper

__all__ = ["TeamBeliefs"]

#: what a team's estimator may be given as: a BeliefWrapper class, a callable
#: env -> BeliefWrapper (e.g. ``functools.partial(FusedEKFBelief, assessment="chi2")``), or
#: None for raw observations
EstimatorSpec = Callable[..., BeliefWrapper] | None


class _TeamMapping(Mapping):
    """agent -> :class:`Belief` of one step, each agent's from its team's estimator (the
    estimators' own snapshots, so a mapping held from an earlier step keeps that step's)."""

    def __init__(self, sources: dict[str, Mapping]) -> None:
        self._sources = sources

    def __getitem__(self, agent: str) -> Belief:
        return self._sources[agent][agent]

    def __iter__(self) -> Iterator[str]:
        return iter(self._sources)

    def __len__(self) -> int:
        return len(self._sources)


class TeamBeliefs(BeliefWrapper):
    """One estimator per team on the same raw env (see the module docstring).

    Args:
        env: a ``robocup_env`` parallel env, not wrapped by a belief wrapper.
        estimators: team (``"blue"``, ``"red"``) -> a belief-wrapper class, a callable
            ``env -> BeliefWrapper``, or None (raw observations). Every team with robots
            must be named. The same object given to both teams is built once.
        overlay_agents: team -> the robot whose belief that team's estimator draws in
            ``render()`` (default: the team's first field player, or its keeper if alone).

    Raises:
        ValueError: an unknown or missing team, or two estimators that use the radio.
        TypeError: an estimator that is not callable or does not build a BeliefWrapper.
    """

    def __init__(self, env, estimators: Mapping[str, EstimatorSpec],
                 overlay_agents: Mapping[str, str] | None = None) -> None:
        self._ctor_kwargs = {"estimators": dict(estimators), "overlay_agents": dict(overlay_agents or {})}
        super().__init__(env)
        teams = [t for t in ("blue", "red") if any(a.startswith(t + "_") for a in self.possible_agents)]
        if not isinstance(estimators, Mapping):
            raise TypeError(f"TeamBeliefs needs estimators as a mapping team -> estimator, got {type(estimators).__name__}")
        unknown = sorted(set(estimators) - set(teams))
        if unknown:
            raise ValueError(f"invalid TeamBeliefs: estimators has unknown team {unknown[0]!r} (teams: {teams})")
        missing = [t for t in teams if t not in estimators]
        if missing:
            raise ValueError(f"invalid TeamBeliefs: estimators names no estimator for team {missing[0]!r} "
                             f"(give None for raw observations)")
        overlays = dict(overlay_agents or {})
        built: dict[int, BeliefWrapper] = {}
        #: team -> its estimator (None: raw observations)
        self.estimators: dict[str, BeliefWrapper | None] = {}
        for team in teams:
            spec = estimators[team]
            if spec is None:
                self.estimators[team] = None
                continue
            if not callable(spec):
                raise TypeError(f"invalid TeamBeliefs: estimators[{team!r}]={spec!r} is not a belief-wrapper class "
                                f"or a callable env -> BeliefWrapper")
            inst = built.get(id(spec))
            if inst is None:
                inst = spec(env)
                if not isinstance(inst, BeliefWrapper):
                    raise TypeError(f"invalid TeamBeliefs: estimators[{team!r}] built {type(inst).__name__}, "
                                    f"not a BeliefWrapper")
                members = [a for a in self.possible_agents if a.startswith(team + "_")]
                inst.overlay_agent = overlays.get(team, members[1] if len(members) > 1 else members[0])
                built[id(spec)] = inst
            self.estimators[team] = inst
        radio = [type(e).__name__ for e in built.values() if e.uses_radio]
        if len(radio) > 1:
            raise ValueError(f"invalid TeamBeliefs: {radio} both use the team radio; at most one estimator that "
                             f"talks over it can play in a match (give both teams the same object)")
        self._instances = list(built.values())
        #: agent -> its team's estimator, or None (raw)
        self._of = {a: self.estimators[a.split("_")[0]] for a in self.possible_agents}

    def estimator(self, agent_or_team: str) -> BeliefWrapper | None:
        """The estimator of a team (``"blue"``) or of an agent's team (``"blue_1"``), None when raw."""
        team = agent_or_team.split("_")[0]
        if team not in self.estimators:
            raise ValueError(f"unknown team or agent {agent_or_team!r}; teams: {sorted(self.estimators)}")
        return self.estimators[team]

    def observation_space(self, agent: str):
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.possible_agents}")
        est = self._of[agent]
        return self.env.observation_space(agent) if est is None else est.observation_space(agent)

    @property
    def estimate_seconds(self) -> float:
        """Seconds all the estimators spent estimating since the last reset."""
        return sum(e.estimate_seconds for e in self._instances)

    def estimate_reset(self, obs: dict, infos: dict, seed: int | None = None,
                       options: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
        outs = {id(e): e.estimate_reset(obs, infos, seed, options) for e in self._instances}
        self.estimate_calls = 0
        return self._merge(obs, outs)

    def estimate_step(self, obs: dict, infos: dict, actions: dict) -> dict[str, np.ndarray]:
        outs = {id(e): e.estimate_step(obs, infos, actions) for e in self._instances}
        self.estimate_calls += 1
        return self._merge(obs, outs)

    def _merge(self, obs: dict, outs: dict[int, dict]) -> dict[str, np.ndarray]:
        """Each agent's vector from its team's estimator (raw teams: the env's observation);
        the beliefs of the estimated agents."""
        self.beliefs = _TeamMapping({a: e.beliefs for a, e in self._of.items() if e is not None})
        return {a: obs[a] if self._of[a] is None else outs[id(self._of[a])][a] for a in obs}

    def belief(self, agent: str) -> Belief:
        if agent in self._of and self._of[agent] is None:
            raise ValueError(f"{agent!r} plays on raw observations (TeamBeliefs estimators[{agent.split('_')[0]!r}] "
                             f"is None): it has no belief")
        return super().belief(agent)

    def comm_stats(self) -> dict[str, dict[str, int]]:
        """team -> the radio's counts since the last reset for the teams whose estimator
        uses the radio: ``sent``, ``refused``, ``delivered``, ``lost``, ``late`` summed over
        the team's robots, the match's ``budget`` per team and the team's ``used``
        (``env.unwrapped.channel.team_counts``)."""
        channel = self.env.unwrapped.channel
        return {team: {k: int(v) for k, v in channel.team_counts(team).items() if k != "remaining"}
                for team, est in self.estimators.items() if est is not None and est.uses_radio}

    def _draw(self, canvas) -> None:
        """Nothing: each team's estimator draws its own overlay robot."""
