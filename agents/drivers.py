"""The robots a learner does not control: building the env copy and acting for the rest.

Both SB3 adapters (:class:`agents.sb3.TeamVecEnv`, :class:`agents.sb3.SingleRobotEnv`)
build one env as ``estimator(robocup_env.parallel_env(**overrides))`` (or the raw env
when ``estimator`` is None) and drive every robot outside the learner's slots with a
:class:`Drivers`. What a driven robot acts on:

* a scripted :class:`~agents.policy.Policy` acts on its :class:`~estimators.belief.Belief`:
  the wrapper's belief when there is an estimator, else the truth (``truth_arrays``: a
  raw env has no beliefs, so scripted robots see the truth there);
* an :class:`~agents.sb3_policy.SB3Policy` (self-play) acts on the env's own observation
  vectors of its robots, batched (so it needs the same observation space as the env);
* ``None`` draws uniform random actions in [-1, 1] from the driver's seeded generator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

import robocup_env
from estimators.belief import ArrayBeliefs, Belief
from estimators.wrappers import BeliefWrapper, truth_arrays

from .policy import Policy

__all__ = ["make_env", "Drivers", "resolve_drivers"]


def make_env(estimator: Callable | None, env_overrides: dict[str, Any]):
    """``estimator(robocup_env.parallel_env(**env_overrides))``, or the raw env for None.

    Raises:
        TypeError: when ``estimator`` is not callable or returns no belief wrapper.
    """
    base = robocup_env.parallel_env(**env_overrides)
    if estimator is None:
        return base
    if not callable(estimator):
        raise TypeError(f"estimator must be a belief-wrapper class (e.g. estimators.EKFBelief) or None, "
                        f"got {estimator!r}")
    env = estimator(base)
    if not isinstance(env, BeliefWrapper):
        raise TypeError(f"estimator {estimator!r} returned {type(env).__name__}, not a belief wrapper "
                        f"(estimators.BeliefWrapper)")
    return env


def resolve_drivers(spec: Any, agents: Sequence[str], config: Any, role: str) -> dict[str, Any] | None:
    """One policy per agent of ``agents`` from a driver ``spec``.

    Args:
        spec: None (random actions), a Policy class (built as ``cls(config)``), a callable
            agent -> Policy, or an object with ``act_batch`` (an ``SB3Policy``, shared by
            all ``agents``).
        agents: the driven robots.
        config: the env's ``RoboCupConfig``.
        role: the argument's name for error messages (``"opponent"``, ``"others"``).

    Returns:
        dict agent -> policy, or None for random actions.

    Raises:
        TypeError: naming ``role`` and the value when a built policy is no ``Policy``.
    """
    if spec is None:
        return None
    if hasattr(spec, "act_batch") and not isinstance(spec, type):
        return {a: spec for a in agents}
    if isinstance(spec, type):
        out = {a: spec(config) for a in agents}
    elif callable(spec):
        out = {a: spec(a) for a in agents}
    else:
        raise TypeError(f"{role} must be None, a Policy class, a callable agent -> Policy or an SB3Policy, got {spec!r}")
    for a, p in out.items():
        if not isinstance(p, Policy):
            raise TypeError(f"{role} built {type(p).__name__} for {a!r}, which is not a Policy "
                            f"(needs reset(seed) and act(belief))")
    return out


class Drivers:
    """Actions for the driven robots of one env copy.

    Args:
        env: the env copy (raw or belief-wrapped parallel env).
        agents: the driven robots (possibly none).
        spec: see :func:`resolve_drivers`.
        role: the argument's name for error messages.
    """

    def __init__(self, env, agents: Sequence[str], spec: Any, role: str) -> None:
        self.env = env
        self.base = env.unwrapped
        self.agents = list(agents)
        self.policies = resolve_drivers(spec, self.agents, self.base.config, role) if self.agents else None
        self.batched = self.policies is not None and hasattr(next(iter(self.policies.values())), "act_batch")
        if self.batched:
            space = env.observation_space(self.agents[0])
            want = next(iter(self.policies.values())).observation_space
            if space.shape != want.shape:
                raise ValueError(f"{role} SB3Policy expects observations of shape {want.shape}, but the env's "
                                 f"{self.agents[0]!r} observes {space.shape}: self-play needs the same estimator, "
                                 f"frame and team size")
        self.act_dim = env.action_space(self.agents[0]).shape[0] if self.agents else 0
        self.rng = np.random.default_rng()

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: scripted policies are reset with seeds drawn from ``rng``,
        random actions come from a generator spawned from it."""
        self.rng = np.random.default_rng(int(rng.integers(0, 2**63 - 1)))
        if self.policies is not None and not self.batched:
            for a in self.agents:
                self.policies[a].reset(int(rng.integers(0, 2**63 - 1)))
        elif self.batched:
            next(iter(self.policies.values())).reset(int(rng.integers(0, 2**63 - 1)))

    def beliefs(self) -> Mapping[str, Belief]:
        """Every robot's current belief (the wrapper's, or the truth for a raw env)."""
        if isinstance(self.env, BeliefWrapper):
            return {a: self.env.belief(a) for a in self.agents}
        agents = self.base.possible_agents
        return ArrayBeliefs(truth_arrays(self.base.truth(), agents), agents)  # each built when asked for

    def act(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions (float32, in [-1, 1]) of every driven robot from the latest step's
        observations ``obs`` (used by an SB3Policy) or beliefs (scripted policies)."""
        if not self.agents:
            return {}
        if self.policies is None:
            acts = self.rng.uniform(-1.0, 1.0, (len(self.agents), self.act_dim)).astype(np.float32)
            return dict(zip(self.agents, acts))
        if self.batched:
            policy = self.policies[self.agents[0]]
            acts = policy.act_batch(np.stack([obs[a] for a in self.agents]))
            return dict(zip(self.agents, acts))
        beliefs = self.beliefs()
        return {a: np.asarray(self.policies[a].act(beliefs[a]), dtype=np.float32) for a in self.agents}
