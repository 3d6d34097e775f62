"""stable-baselines3 adapters: :class:`TeamVecEnv`, :class:`SingleRobotEnv` and :class:`SB3Policy`.

``TeamVecEnv`` is an SB3 ``VecEnv`` over ``n_envs`` copies of a match: each copy's
learner-team robots are slots of the vector env (one shared policy for all of them), the
other team is driven as :mod:`agents.drivers` describes. Slot ``i`` is copy
``i // k``, robot ``i % k`` of the learner team (``k`` robots). ``workers=W`` steps the
copies in ``W`` processes, each holding a chunk of about ``n_envs / W`` copies: this
process steps the first chunk itself while ``W - 1`` worker processes step the others,
with results identical to ``workers=1`` for the same seeds. The workers hand back their
observations, rewards and dones through shared memory and their infos through pipes.

Observations and actions are the env's for the learner's robots (the estimator's belief
vectors, or raw observations when ``estimator`` is None), in the configured
``observation_frame``: the adapters default it to ``"robot"`` (ego-centric), so one
shared policy plays either side. Rewards are the learner team's.

Episode ends are reported as SB3 expects: ``dones[i]`` is True at the last step of an
episode, ``infos[i]["terminal_observation"]`` holds its last observation (the returned
one is the first of the next episode, reset automatically), and
``infos[i]["TimeLimit.truncated"]`` is True when the episode was cut by ``max_cycles``
rather than ended by a goal (``rules.end_on_goal``), so SB3 bootstraps it. At an
episode's end ``infos[i]["episode"] = {"r": return, "l": length, "t": seconds since the
vec env was built, "goals_for": int, "goals_against": int}`` (the keys SB3 logs, from the
learner team's side). Every step's info also carries ``"goal"`` (the scoring team or None).

Seeding: ``seed(s)`` gives copy ``c`` the seed ``s + c`` at the next ``reset()`` (or
``seed([s_0, ..., s_{n-1}])`` one seed per copy); automatic resets continue each copy's
seeded stream, so ``PPO(..., seed=s)`` runs repeat bit for bit.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from robocup_env.config import RoboCupConfig

from .copies import EnvCopies, StepBuffers, worker
from .drivers import Drivers, make_env
from .sb3_policy import SB3Policy, load_model, model_spec, save_model
from .scripted import RandomWalker

__all__ = ["TeamVecEnv", "SingleRobotEnv", "SB3Policy", "save_model", "load_model", "DEFAULT_FRAME"]

#: the learner's observation frame unless ``observation_frame`` is overridden
DEFAULT_FRAME = "robot"


def learner_overrides(env_overrides: dict[str, Any]) -> dict[str, Any]:
    """``env_overrides`` with the learner's default observation frame filled in (unless
    they hold a whole ``config``, whose frame stands)."""
    out = dict(env_overrides)
    if out.get("config") is None and "observation_frame" in {f.name for f in dataclasses.fields(RoboCupConfig)}:
        out.setdefault("observation_frame", DEFAULT_FRAME)
    return out


class TeamVecEnv(VecEnv):
    """One team's robots of ``n_envs`` match copies as the slots of an SB3 ``VecEnv``.

    See the module docstring for slots, observations, episode ends and seeding.

    Args:
        n_envs: match copies (the vec env has ``n_envs * k`` slots for ``k`` learner robots).
        learner: the learning team, "blue" or "red".
        opponent: drives every robot outside the learner team: None (uniform random
            actions), a ``Policy`` class (``cls(config)`` per robot), a callable agent ->
            ``Policy``, or an :class:`SB3Policy` (self-play: it acts on the env's own
            observation vectors of its robots).
        estimator: a belief-wrapper class (``estimators.EKFBelief``, ...) or any callable
            env -> belief wrapper; None: raw observations.
        workers: processes stepping the copies, this one included (1: only this process;
            2: this process and one worker process, the fastest on two cores). Must not
            exceed ``n_envs``.
        start_method: multiprocessing start method of the workers ("forkserver" where
            available, else "spawn").
        **env_overrides: config overrides for ``robocup_env.parallel_env`` (``scenario``,
            ``team_size``, ``max_cycles``, ...); ``observation_frame`` defaults to
            :data:`DEFAULT_FRAME`.

    Raises:
        ValueError: for ``n_envs < 1``, ``workers`` outside 1..n_envs, an unknown team.
    """

    def __init__(self, n_envs: int = 1, learner: str = "blue", opponent: Any = None,
                 estimator: Callable | None = None, workers: int = 1, start_method: str | None = None,
                 **env_overrides: Any) -> None:
        if not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        if not isinstance(workers, int) or not 1 <= workers <= n_envs:
            raise ValueError(f"workers must be an integer in 1..n_envs={n_envs}, got {workers!r}")
        self.n_envs, self.learner, self.workers = n_envs, learner, workers
        self.estimator = estimator
        self.env_overrides = learner_overrides(env_overrides)
        self._closed = False
        self._remotes: list = []
        self._procs: list = []
        # this process steps the first chunk of copies, each of the workers - 1 worker processes one more
        self._chunks = [n_envs // workers + (1 if w < n_envs % workers else 0) for w in range(workers)]
        self._local = EnvCopies(self._chunks[0], learner, opponent, estimator, self.env_overrides)
        obs_space, act_space = self._local.spaces()
        k = self._local.k
        self.config = self._local.envs[0].unwrapped.config
        self._rows = None  # this process's rows of the shared step buffers
        if workers > 1:
            if start_method is None:
                start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(start_method)
            # observations, rewards and dones come back through shared memory, infos through the pipes
            buffers = StepBuffers(ctx, n_envs * k, obs_space.shape, obs_space.dtype)
            self._shared = buffers.arrays()
            first = self._chunks[0] * k
            self._rows = tuple(a[:first] for a in self._shared)
            for n in self._chunks[1:]:
                remote, work_remote = ctx.Pipe()
                payload = cloudpickle.dumps((n, learner, opponent, estimator, self.env_overrides))
                proc = ctx.Process(target=worker, args=(work_remote, remote, payload, buffers, first), daemon=True)
                proc.start()
                work_remote.close()
                self._remotes.append(remote)
                self._procs.append(proc)
                first += n * k
        self.k = k
        self._copy_seeds: list[int | None] = [None] * n_envs
        self._actions: np.ndarray | None = None
        super().__init__(n_envs * k, obs_space, act_space)

    # ------------------------------------------------------------------ seeding
    def seed(self, seed: int | Sequence[int] | None = None) -> list[int | None]:
        """Seeds of the copies for the next ``reset()``: ``seed + c`` for copy ``c``, or
        one given seed per copy (a sequence of ``n_envs`` ints). Returns them."""
        if seed is None:
            seeds: list[int | None] = [None] * self.n_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + c for c in range(self.n_envs)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.n_envs:
                raise ValueError(f"seed needs one seed per copy ({self.n_envs}), got {len(seeds)}")
        self._copy_seeds = seeds
        return list(seeds)

    def _copy_options(self) -> list[dict]:
        return [self._options[c * self.k] for c in range(self.n_envs)]

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seeds, options = self._copy_seeds, self._copy_options()
        lo = self._chunks[0]
        for remote, n in zip(self._remotes, self._chunks[1:]):
            remote.send(("reset", (seeds[lo:lo + n], options[lo:lo + n])))
            lo += n
        n = self._chunks[0]
        obs = np.concatenate([self._local.reset(seeds[:n], options[:n])] + [r.recv() for r in self._remotes])
        self._copy_seeds = [None] * self.n_envs
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        lo = self._chunks[0] * self.k
        for remote, n in zip(self._remotes, self._chunks[1:]):  # the workers start at once
            remote.send(("step", actions[lo:lo + n * self.k]))
            lo += n * self.k
        self._actions = actions[:self._chunks[0] * self.k]

    def step_wait(self):
        if not self._remotes:
            return self._local.step(self._actions)
        try:
            infos = self._local.step(self._actions, self._rows)[3]  # while the workers step theirs
        except BaseException:
            for r in self._remotes:  # their replies to this step must not be read as the next command's
                try:
                    r.recv()
                except (EOFError, OSError):
                    pass
            raise
        infos += [i for r in self._remotes for i in r.recv()]  # every worker has written its rows
        obs, rew, done = (a.copy() for a in self._shared)
        return obs, rew, done, infos

    def _per_slot(self, per_copy: list[Any], indices) -> list[Any]:
        slots = [per_copy[i // self.k] for i in range(self.num_envs)]
        return [slots[i] for i in self._get_indices(indices)]

    def _gather(self, cmd: str, arg: Any) -> list[Any]:
        for r in self._remotes:
            r.send((cmd, arg))
        local = getattr(self._local, cmd)(*arg) if isinstance(arg, tuple) else getattr(self._local, cmd)(arg)
        out = [local] + [r.recv() for r in self._remotes]
        return [x for part in out for x in (part or [])]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """An attribute of the env copy of each slot (``indices``: slots)."""
        if attr_name == "render_mode":  # asked by VecEnv.__init__; the copies do not render
            return [None for _ in self._get_indices(indices)]
        return self._per_slot(self._gather("get_attr", attr_name), indices)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute on every env copy (slots share copies, so ``indices`` must be None)."""
        if indices is not None:
            raise ValueError("TeamVecEnv.set_attr sets an attribute on every copy; indices must be None")
        self._gather("set_attr", (attr_name, value))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call a method of every env copy; one result per slot of ``indices``."""
        return self._per_slot(self._gather("env_method", (method_name, method_args, method_kwargs)), indices)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def close(self) -> None:
        if self._closed:
            return
        self._local.close()
        for r in self._remotes:
            try:
                r.send(("close", None))
                r.recv()
            except (BrokenPipeError, EOFError):
                pass
        for p in self._procs:
            p.join(timeout=5)
        self._closed = True

    def cpu_seconds(self) -> float:
        """CPU seconds (user + system) used so far by this process and the workers
        (read from ``/proc`` on Linux; workers count 0 elsewhere)."""
        total = time.process_time()
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for p in self._procs:
            try:
                with open(f"/proc/{p.pid}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
            except (OSError, IndexError, ValueError):
                pass
        return total

    def model_spec(self) -> dict[str, Any]:
        """What :class:`SB3Policy` needs to rebuild this env's observations (stored in a
        saved model by :func:`save_model`)."""
        return model_spec(self.config, self.estimator, self.learner)


class SingleRobotEnv(gym.Env):
    """One robot of a match as a gymnasium ``Env``; every other robot runs ``others``.

    Observation, action and reward are the env's for ``agent`` (belief vector or raw
    observation, in the configured frame, ``observation_frame`` defaulting to
    :data:`DEFAULT_FRAME`); ``terminated`` / ``truncated`` and the info dict are the
    env's for ``agent``. ``reset(seed=s)`` seeds the env, the other robots' policies and
    random actions (drawn from ``self.np_random``); ``reset()`` continues the stream.

    Args:
        agent: the learning robot.
        others: drives every other robot, as ``TeamVecEnv``'s ``opponent`` (default
            ``RandomWalker``; None: random actions).
        estimator: a belief-wrapper class or None (raw observations).
        **env_overrides: config overrides for ``robocup_env.parallel_env``.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, agent: str = "blue_0", others: Any = RandomWalker, estimator: Callable | None = None,
                 render_mode: str | None = None, **env_overrides: Any) -> None:
        self.env_overrides = learner_overrides(env_overrides)
        self.estimator = estimator
        self.render_mode = render_mode
        self.env = make_env(estimator, {**self.env_overrides, "render_mode": render_mode})
        if agent not in self.env.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.env.possible_agents}")
        self.agent = agent
        self.drivers = Drivers(self.env, [a for a in self.env.possible_agents if a != agent], others, "others")
        self.observation_space = self.env.observation_space(agent)
        self.action_space = self.env.action_space(agent)
        self._obs: dict = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        env_seed = int(self.np_random.integers(0, 2**63 - 1))
        self._obs, infos = self.env.reset(seed=env_seed, options=options)
        self.drivers.reset(self.np_random)
        return self._obs[self.agent], infos[self.agent]

    def step(self, action):
        act = self.drivers.act(self._obs)
        act[self.agent] = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        self._obs, rewards, terms, truncs, infos = self.env.step(act)
        a = self.agent
        return self._obs[a], float(rewards[a]), bool(terms[a]), bool(truncs[a]), infos[a]

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def model_spec(self) -> dict[str, Any]:
        """See :meth:`TeamVecEnv.model_spec`."""
        return model_spec(self.env.unwrapped.config, self.estimator, self.agent.split("_")[0])
