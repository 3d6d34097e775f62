"""Env copies stepped together: one :class:`~agents.sb3.TeamVecEnv` process or worker.

:class:`EnvCopies` holds ``n`` copies of a match (see :mod:`agents.drivers`), steps the
learner team's robots with given actions and the rest with their drivers, resets ended
copies automatically and reports episode ends as SB3 expects (see :mod:`agents.sb3`).
:func:`worker` serves one ``EnvCopies`` over a pipe. Nothing here imports torch, so
worker processes start without it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np

from .drivers import Drivers, make_env

__all__ = ["EnvCopies", "StepBuffers", "worker", "team_agents", "INFO_KEYS"]

#: per-step info keys passed through from the env (when it provides them)
INFO_KEYS = ("goal", "kicked", "kick_on_target", "last_touch")


def team_agents(env, team: str) -> list[str]:
    """The robots of ``team`` ("blue" or "red") in ``possible_agents`` order."""
    if team not in ("blue", "red"):
        raise ValueError(f"learner must be 'blue' or 'red', got {team!r}")
    agents = [a for a in env.possible_agents if a.startswith(team + "_")]
    if not agents:
        raise ValueError(f"learner team {team!r} has no robots in this config (team sizes "
                         f"{getattr(env.unwrapped.config, 'team_sizes', None)})")
    return agents


class EnvCopies:
    """``n`` env copies stepped in this process: the whole of ``TeamVecEnv(workers=1)``
    and one worker's chunk otherwise. All arrays are stacked over (copy, learner robot)."""

    def __init__(self, n: int, learner: str, opponent: Any, estimator: Callable | None,
                 env_overrides: dict[str, Any]) -> None:
        self.envs = [make_env(estimator, env_overrides) for _ in range(n)]
        self.learners = team_agents(self.envs[0], learner)
        others = [a for a in self.envs[0].possible_agents if a not in self.learners]
        self.drivers = [Drivers(e, others, opponent, "opponent") for e in self.envs]
        self.k = len(self.learners)
        space = self.envs[0].observation_space(self.learners[0])
        self._obs_shape, self._obs_dtype = space.shape, space.dtype
        self.obs: list[dict] = [{} for _ in range(n)]
        self.rngs = [np.random.default_rng() for _ in range(n)]
        self.returns = np.zeros(n)
        self.lengths = np.zeros(n, dtype=int)
        self.goals = np.zeros((n, 2), dtype=int)
        self.t0 = time.perf_counter()

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        e, a = self.envs[0], self.learners[0]
        return e.observation_space(a), e.action_space(a)

    def _reset_one(self, c: int, seed: int | None, options: dict | None) -> None:
        if seed is not None:
            self.rngs[c] = np.random.default_rng([seed, 1])  # the drivers' stream, apart from the env's
        obs, _ = self.envs[c].reset(seed=seed, options=options or None)
        self.obs[c] = obs
        self.drivers[c].reset(self.rngs[c])
        self.returns[c], self.lengths[c], self.goals[c] = 0.0, 0, 0

    def _stack(self, c: int) -> np.ndarray:
        return np.stack([self.obs[c][a] for a in self.learners])

    def reset(self, seeds: Sequence[int | None], options: Sequence[dict]) -> np.ndarray:
        for c in range(len(self.envs)):
            self._reset_one(c, seeds[c], options[c])
        return np.concatenate([self._stack(c) for c in range(len(self.envs))])

    def step(self, actions: np.ndarray, out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every copy: ``actions`` (n * k, action size) for the learner robots.

        Returns (observations, rewards, dones, infos) stacked over (copy, learner robot).
        ``out``: (observations, rewards, dones) arrays of those shapes to write into (a
        worker's shared buffers, :func:`worker`); new arrays otherwise."""
        k, learners, n = self.k, self.learners, len(self.envs)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        if out is None:
            out = (np.empty((n * k, *self._obs_shape), dtype=self._obs_dtype), np.empty(n * k, dtype=np.float32),
                   np.empty(n * k, dtype=bool))
        out_obs, out_rew, out_done = out
        out_done[:] = False
        out_info: list[dict] = []
        a0 = learners[0]
        for c, env in enumerate(self.envs):
            lo = c * k
            act = self.drivers[c].act(self.obs[c])
            act.update(zip(learners, actions[lo:lo + k]))
            obs, rewards, terms, truncs, infos = env.step(act)
            self.obs[c] = obs
            for j, a in enumerate(learners):
                out_rew[lo + j] = rewards[a]
            self.returns[c] += float(out_rew[lo])
            self.lengths[c] += 1
            goal = infos[a0].get("goal")
            if goal is not None:
                self.goals[c, 0 if goal == a0.split("_")[0] else 1] += 1
            infos_c = [{key: infos[a][key] for key in INFO_KEYS if key in infos[a]} for a in learners]
            if not env.agents:  # the episode ended: report it, reset the copy
                ended = any(terms[a] for a in learners)
                last = self._stack(c)
                episode = {"r": float(self.returns[c]), "l": int(self.lengths[c]),
                           "t": round(time.perf_counter() - self.t0, 6),
                           "goals_for": int(self.goals[c, 0]), "goals_against": int(self.goals[c, 1])}
                for j, info in enumerate(infos_c):
                    info["terminal_observation"] = last[j]
                    info["TimeLimit.truncated"] = not ended
                    info["episode"] = dict(episode)
                self._reset_one(c, None, None)
                out_done[lo:lo + k] = True
            for j, a in enumerate(learners):
                out_obs[lo + j] = self.obs[c][a]
            out_info.extend(infos_c)
        return out_obs, out_rew, out_done, out_info

    def get_attr(self, name: str) -> list[Any]:
        return [getattr(e, name) for e in self.envs]

    def set_attr(self, name: str, value: Any) -> None:
        for e in self.envs:
            setattr(e, name, value)

    def env_method(self, name: str, args: tuple, kwargs: dict) -> list[Any]:
        return [getattr(e, name)(*args, **kwargs) for e in self.envs]

    def close(self) -> None:
        for e in self.envs:
            e.close()


class StepBuffers:
    """The observations, rewards and dones of every slot of a vector env in shared memory.

    Made by the parent before it starts the workers and handed to each at its start;
    each worker writes its chunk's rows in place (:func:`worker`), so a step's result
    crosses the pipe as its infos only, and the parent copies the arrays out once all
    workers have answered.

    Args:
        ctx: the multiprocessing context of the workers.
        slots: rows (copies x learner robots).
        obs_shape, obs_dtype: one observation's shape and dtype.
    """

    def __init__(self, ctx, slots: int, obs_shape: tuple[int, ...], obs_dtype) -> None:
        self.slots, self.obs_shape, self.obs_dtype = int(slots), tuple(obs_shape), np.dtype(obs_dtype)
        self._obs_count = self.slots * int(np.prod(self.obs_shape, dtype=np.int64))
        self._raw = (ctx.RawArray("b", max(self._obs_count * self.obs_dtype.itemsize, 1)), ctx.RawArray("b", 4 * self.slots),
                     ctx.RawArray("b", self.slots))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(observations (slots, *obs_shape), rewards (slots,) float32, dones (slots,) bool)
        as views of the shared memory."""
        n = self.slots
        obs = np.frombuffer(self._raw[0], dtype=self.obs_dtype, count=self._obs_count)
        return (obs.reshape(n, *self.obs_shape), np.frombuffer(self._raw[1], dtype=np.float32, count=n),
                np.frombuffer(self._raw[2], dtype=bool, count=n))


def worker(remote, parent_remote, payload: bytes, buffers: StepBuffers, first_slot: int) -> None:
    """A worker process: holds one :class:`EnvCopies` chunk and answers commands. A step
    writes the chunk's rows ``first_slot ..`` of the shared ``buffers`` and sends back
    only its infos."""
    parent_remote.close()
    if "torch" in sys.modules:  # forked from a process with torch: one thread, no inherited pool
        sys.modules["torch"].set_num_threads(1)
    copies = EnvCopies(*cloudpickle.loads(payload))
    end = first_slot + copies.k * len(copies.envs)
    rows = tuple(a[first_slot:end] for a in buffers.arrays())
    try:
        while True:
            cmd, arg = remote.recv()
            if cmd == "step":
                remote.send(copies.step(arg, rows)[3])
            elif cmd == "reset":
                remote.send(copies.reset(*arg))
            elif cmd == "get_attr":
                remote.send(copies.get_attr(arg))
            elif cmd == "set_attr":
                remote.send(copies.set_attr(*arg))
            elif cmd == "env_method":
                remote.send(copies.env_method(*arg))
            elif cmd == "close":
                copies.close()
                remote.send(None)
                break
    except (EOFError, KeyboardInterrupt):
        copies.close()
    finally:
        remote.close()
