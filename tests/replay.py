"""Replay hashes: fixed seeds of a 4 v 4 camera match, hashed over the raw observations
and the structured beliefs of a wrapper (``python tests/replay.py`` prints them).

The hash covers the *Belief contents* (own pose, ball, teammates by name, opponents in
order: means, covariances, ages), not the belief vectors, whose scaling is not part of
the estimators. Actions come from truth-driven :class:`agents.RandomWalker` policies
(they walk to the ball and kick it), so the match itself does not depend on the estimator.
"""

from __future__ import annotations

import hashlib

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

import robocup_env
from agents import RandomWalker
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief
from estimators.wrappers import truth_beliefs

WRAPPERS = {"ekf": EKFBelief, "mean": MeanFusionBelief, "fused": FusedEKFBelief, "central": CentralizedBelief}
SEEDS = (3, 17, 2024)
STEPS = 300


class _Recorder(BaseParallelWrapper):
    """Feeds every raw observation of the wrapped env into a hash."""

    def __init__(self, env, h) -> None:
        super().__init__(env)
        self._h = h

    def _record(self, obs: dict) -> None:
        for a in self.env.unwrapped.possible_agents:
            if a in obs:
                self._h.update(np.ascontiguousarray(obs[a]).tobytes())

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self._record(obs)
        return obs, infos

    def step(self, actions):
        out = self.env.step(actions)
        self._record(out[0])
        return out


def _hash_estimate(h, e) -> None:
    if e is None:
        h.update(b"none")
        return
    h.update(np.ascontiguousarray(e.mean, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(e.cov, dtype=np.float64).tobytes())
    h.update(np.float64(e.age).tobytes())


def hash_beliefs(h, wrapper) -> None:
    """Feed every agent's :class:`~estimators.belief.Belief` of the latest step into ``h``."""
    for a in wrapper.possible_agents:
        b = wrapper.belief(a)
        h.update(f"{a}:{b.time!r}".encode())
        _hash_estimate(h, b.self_pose)
        _hash_estimate(h, b.ball)
        for name in sorted(b.teammates):
            h.update(name.encode())
            _hash_estimate(h, b.teammates[name])
        h.update(f"opponents {len(b.opponents)}".encode())
        for e in b.opponents:
            _hash_estimate(h, e)


#: variants: (wrapper, env overrides, kidnapping) -- the kidnapping teleports the first
#: robot half-way through each episode, so that it re-localises
VARIANTS = {
    "ekf": ("ekf", {}, False),
    "mean": ("mean", {}, False),
    "fused": ("fused", {}, False),
    "ekf_type_landmarks_kidnap": ("ekf", {"landmark_identity": "type"}, True),
}


def replay_hashes(wrapper_name: str, seeds=SEEDS, steps: int = STEPS, kidnap: bool = False, **overrides) -> tuple[str, str]:
    """(sha256 of the raw observations, sha256 of the beliefs) over ``steps`` steps after a
    reset with each of ``seeds`` of a 4 v 4 camera match wrapped in ``WRAPPERS[wrapper_name]``
    (with ``kidnap``: the first robot is teleported to (-2, 1.5, 2.5) at step ``steps // 2``)."""
    h_obs, h_bel = hashlib.sha256(), hashlib.sha256()
    env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 6, **overrides)
    wrapper = WRAPPERS[wrapper_name](_Recorder(env, h_obs))
    cfg = env.unwrapped.config
    for seed in seeds:
        walkers = {a: RandomWalker(cfg) for a in wrapper.possible_agents}
        for k, w in enumerate(walkers.values()):
            w.reset(seed * 100 + k)
        wrapper.reset(seed=seed)
        hash_beliefs(h_bel, wrapper)
        for t in range(steps):
            if kidnap and t == steps // 2:
                env.unwrapped.teleport(wrapper.possible_agents[0], (-2.0, 1.5, 2.5))
            truth = truth_beliefs(env.unwrapped.truth(), wrapper.possible_agents)
            wrapper.step({a: walkers[a].act(truth[a]) for a in wrapper.agents})
            hash_beliefs(h_bel, wrapper)
    return h_obs.hexdigest(), h_bel.hexdigest()


def variant_hashes(variant: str) -> tuple[str, str]:
    """:func:`replay_hashes` of one of ``VARIANTS``."""
    wrapper, overrides, kidnap = VARIANTS[variant]
    return replay_hashes(wrapper, kidnap=kidnap, **overrides)


if __name__ == "__main__":
    import sys
    for name in sys.argv[1:] or VARIANTS:
        print(name, variant_hashes(name))
