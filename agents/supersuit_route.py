"""The SuperSuit route to stable-baselines3, with its seeding and truncation fixed.

SuperSuit (tested: 3.11.0, pinned in the ``rl`` extra) turns a PettingZoo parallel env
into a vector env in which *every* robot of both teams is a slot
(``pettingzoo_env_to_vec_env_v1``) and concatenates copies (``concat_vec_envs_v1``).
Its own SB3 wrapper (``base_class="stable_baselines3"``) has two defects this module
works around:

* ``PPO(seed=s)`` calls ``env.seed(s)``, which its ``ConcatVecEnv`` lacks
  (``AttributeError``); :class:`SuperSuitVecEnv` stores the seed and passes it to the
  next ``reset`` (copy ``c`` gets ``s + c``; automatic resets then continue each copy's
  stream, so runs repeat).
* it reports a time-limit end as a terminal state (no ``TimeLimit.truncated``), so SB3
  does not bootstrap; :class:`SuperSuitVecEnv` sets ``infos[i]["TimeLimit.truncated"]``
  from the env's truncation flags (``terminal_observation`` is SuperSuit's own).

What remains: both teams are learner slots, so one shared policy plays both sides (use
``observation_frame="team"`` or ``"robot"``), and with zero-sum rewards the mean logged
reward is 0. :class:`agents.sb3.TeamVecEnv` has one learner team, an opponent policy and
the learner team's episode statistics.

Example::

    venv = supersuit_vec_env(robocup_env.parallel_env(team_size=1), n_envs=4)
    PPO("MlpPolicy", venv, seed=0).learn(10_000)
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

__all__ = ["SuperSuitVecEnv", "supersuit_vec_env"]


class SuperSuitVecEnv(VecEnv):
    """SB3 ``VecEnv`` over SuperSuit's gymnasium-style ``ConcatVecEnv`` (see the module
    docstring).

    Args:
        venv: ``supersuit.concat_vec_envs_v1(..., base_class="gymnasium")``.
    """

    def __init__(self, venv) -> None:
        self.venv = venv
        self._seed: int | None = None
        super().__init__(venv.num_envs, venv.observation_space, venv.action_space)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next ``reset()`` (slot seeds are SuperSuit's: ``seed + copy``)."""
        self._seed = seed
        return [seed for _ in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        obs, self.reset_infos = self.venv.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, terms, truncs, infos = self.venv.step_wait()
        terms, truncs = np.asarray(terms, dtype=bool), np.asarray(truncs, dtype=bool)
        dones = terms | truncs
        infos = list(infos)
        for i in np.flatnonzero(dones):
            infos[i] = {**infos[i], "TimeLimit.truncated": bool(truncs[i] and not terms[i])}
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def get_attr(self, attr_name: str, indices=None) -> list:
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        raise AttributeError(f"SuperSuitVecEnv does not forward attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        raise AttributeError(f"SuperSuitVecEnv does not forward attribute {attr_name!r}")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        raise AttributeError(f"SuperSuitVecEnv does not forward method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def close(self) -> None:
        self.venv.close()


def supersuit_vec_env(parallel_env, n_envs: int = 1, num_cpus: int = 0) -> SuperSuitVecEnv:
    """``n_envs`` copies of ``parallel_env`` through SuperSuit, every robot a slot, as a
    seedable SB3 ``VecEnv`` that reports truncation (see the module docstring)."""
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(parallel_env)
    return SuperSuitVecEnv(ss.concat_vec_envs_v1(venv, n_envs, num_cpus=num_cpus, base_class="gymnasium"))
