"""A saved stable-baselines3 model as a :class:`~agents.policy.Policy` acting on beliefs.

How the policy knows what its model observed: :func:`save_model` writes the SB3 zip and
adds one member, ``robocup.json``, holding the *model spec* of the env it was trained on:

=============  ==============================================================================
key            value
=============  ==============================================================================
``config``     the full ``RoboCupConfig`` as a nested dict (``config_to_dict``), which fixes
               team sizes, ``observation_frame`` and the rest of the encoding
``estimator``  ``"module.QualName"`` of the belief-wrapper class, or null (raw observations)
``learner``    the team the model was trained for ("blue"/"red")
``algo``       ``"module.QualName"`` of the SB3 algorithm class (``stable_baselines3.PPO``)
``obs_norm``   when the model was trained through SB3's ``VecNormalize``: its observation
               statistics at saving time, ``{"mean", "var", "count", "epsilon", "clip"}``
               (lists of the vector's length); absent otherwise
=============  ==============================================================================

``SB3Policy(path)`` reads it back, builds the wrapper's :class:`~estimators.belief.BeliefLayout`
for that config, and ``act(belief)`` encodes the belief with it (in the configured frame,
for ``belief.agent``'s team, so a model trained as blue also plays red in the "team" and
"robot" frames), then normalizes the vector as ``VecNormalize`` did in training when the
spec holds ``obs_norm`` (features whose saved variance is below :data:`VAR_FLOOR`
count as variance 1, so a model plays scenarios with robots its training never saw
without their features blown up to the clip). SB3 ignores the extra member, so ``PPO.load`` still reads the file.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import json
import os
import zipfile
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecNormalize

import robocup_env
from estimators.belief import Belief, BeliefLayout
from robocup_env.config import config_to_dict, make_config

__all__ = ["SB3Policy", "save_model", "load_model", "model_spec", "spec_of", "normalization_spec", "floored_variance",
           "VAR_FLOOR", "SPEC_MEMBER"]

SPEC_MEMBER = "robocup.json"


def _qualname(obj: Any) -> str | None:
    return None if obj is None else f"{obj.__module__}.{obj.__qualname__}"


def _resolve(name: str) -> Any:
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def _tuples(value: Any) -> Any:
    """JSON lists back to the tuples the config dataclasses hold."""
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def model_spec(config, estimator: Any, learner: str, algo: Any = None) -> dict[str, Any]:
    """The model spec (see the module docstring) of an env built from ``config`` and
    ``estimator`` (a belief-wrapper class or None)."""
    if estimator is not None and not isinstance(estimator, type):
        raise TypeError(f"a model spec needs a belief-wrapper class or None as estimator, got {estimator!r}")
    return {"config": config_to_dict(config), "estimator": _qualname(estimator), "learner": learner,
            "algo": _qualname(algo)}


#: variances below this count as a feature the training never saw vary
VAR_FLOOR = 1e-6


def floored_variance(var) -> np.ndarray:
    """``var`` (float64) with every entry below :data:`VAR_FLOOR` set to 1. A feature
    constant in training (an absent opponent slot in ``empty_goal``) keeps its mean but is
    not divided by ``sqrt(epsilon)``: where it stays at its mean it normalizes to 0 as in
    training, and where it moves (a keeper in ``striker``) it does not saturate at the clip."""
    var = np.asarray(var, dtype=np.float64)
    return np.where(var < VAR_FLOOR, 1.0, var)


def normalization_spec(venv: VecNormalize) -> dict[str, Any] | None:
    """The ``obs_norm`` entry of a spec: ``venv``'s observation statistics now (None when
    it does not normalize observations)."""
    if not venv.norm_obs:
        return None
    rms = venv.obs_rms
    return {"mean": np.asarray(rms.mean, dtype=float).tolist(), "var": np.asarray(rms.var, dtype=float).tolist(),
            "count": float(rms.count), "epsilon": float(venv.epsilon), "clip": float(venv.clip_obs)}


def spec_of(env_or_spec: Any) -> dict[str, Any]:
    """The model spec of a training env: a ``TeamVecEnv`` / ``SingleRobotEnv`` (its
    ``model_spec()``), a ``VecNormalize`` around one (plus ``obs_norm``), or a spec dict
    (copied)."""
    if isinstance(env_or_spec, dict):
        return dict(env_or_spec)
    if isinstance(env_or_spec, VecNormalize):
        spec = spec_of(env_or_spec.venv)
        norm = normalization_spec(env_or_spec)
        if norm is not None:
            spec["obs_norm"] = norm
        return spec
    return dict(env_or_spec.model_spec())


def save_model(model, path: str | os.PathLike, env_or_spec: Any) -> str:
    """Save an SB3 ``model`` to ``path`` (``.zip`` appended if missing) with the spec of
    the env it was trained on (see :func:`spec_of`: a ``TeamVecEnv`` / ``SingleRobotEnv``,
    a ``VecNormalize`` around one, or a spec dict). Returns the path written."""
    path = os.fspath(path)
    if not path.endswith(".zip"):
        path += ".zip"
    spec = spec_of(env_or_spec)
    spec["algo"] = _qualname(type(model))
    model.save(path)
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr(SPEC_MEMBER, json.dumps(spec))
    return path


def load_model(path: str | os.PathLike, device: str = "cpu"):
    """``(model, spec)`` from a file written by :func:`save_model`.

    Raises:
        ValueError: when the file holds no ``robocup.json`` spec.
    """
    path = os.fspath(path)
    with zipfile.ZipFile(path) as zf:
        if SPEC_MEMBER not in zf.namelist():
            raise ValueError(f"{path!r} has no {SPEC_MEMBER} member: save models with agents.save_model, or "
                             f"pass spec=env.model_spec() to SB3Policy")
        spec = json.loads(zf.read(SPEC_MEMBER))
    algo = _resolve(spec.get("algo") or "stable_baselines3.PPO")
    return algo.load(path, device=device), spec


class SB3Policy:
    """A trained SB3 model as a ``Policy`` (``reset(seed)``, ``act(belief)``).

    Args:
        model: a path written by :func:`save_model`, or an SB3 model object.
        spec: the model spec (required for a model object: ``env.model_spec()``; read
            from the file for a path).
        deterministic: act with the distribution's mode (default) or sample it from the
            policy's own generator (seeded by ``reset(seed)``; Gaussian policies only).

    Raises:
        ValueError: when the model's observation shape differs from the spec's encoding.
    """

    def __init__(self, model, spec: dict[str, Any] | None = None, deterministic: bool = True) -> None:
        if isinstance(model, (str, os.PathLike)):
            model, file_spec = load_model(model)
            spec = spec or file_spec
        if spec is None:
            raise ValueError("SB3Policy needs the model spec of its training env: load a file saved with "
                             "agents.save_model, or pass spec=env.model_spec()")
        self.model = model
        self.spec = dict(spec)
        self.deterministic = deterministic
        self.config = make_config(_tuples(spec["config"]))
        self.estimator = _resolve(spec["estimator"]) if spec.get("estimator") else None
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        norm = spec.get("obs_norm")
        self._norm = None
        if norm is not None:
            mean, var = np.asarray(norm["mean"], dtype=np.float64), np.asarray(norm["var"], dtype=np.float64)
            if mean.shape != tuple(self.observation_space.shape) or var.shape != mean.shape:
                raise ValueError(f"the spec's obs_norm has shape {mean.shape}, the model observes "
                                 f"{self.observation_space.shape}")
            self._norm = (mean, np.sqrt(floored_variance(var) + float(norm["epsilon"])), float(norm["clip"]))
        self.layout = None
        if self.estimator is not None:
            probe = self.estimator(robocup_env.parallel_env(config=self.config))
            m = probe.layout.team_size  # vectors have slots for teams of the larger side's size
            agents = [f"{t}_{i}" for t in ("blue", "red") for i in range(m)]  # so either team encodes
            self.layout = BeliefLayout(self.config, agents, probe.layout.opponent_slots, probe.layout.max_age)
            probe.close()
            if (self.layout.size,) != tuple(self.observation_space.shape):
                raise ValueError(f"model observes shape {self.observation_space.shape}, but the spec's "
                                 f"{self.estimator.__name__} layout encodes ({self.layout.size},)")
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        """Seed the sampling generator (used only when ``deterministic`` is False)."""
        self._rng = np.random.default_rng(seed)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n, action_dim) float32 in [-1, 1] for the env's observation vectors
        (n, obs_dim), normalized first as in training when the spec holds ``obs_norm``."""
        obs = np.asarray(obs, dtype=np.float32)
        if self._norm is not None:  # VecNormalize.normalize_obs, with the saved statistics
            mean, sd, clip = self._norm
            obs = np.clip((obs - mean) / sd, -clip, clip).astype(np.float32)
        if self.deterministic:
            act, _ = self.model.predict(obs, deterministic=True)
        else:
            with torch.no_grad():
                tensor = self.model.policy.obs_to_tensor(obs)[0]
                dist = self.model.policy.get_distribution(tensor).distribution
                mean, std = dist.mean.cpu().numpy(), dist.stddev.cpu().numpy()
            act = mean + std * self._rng.standard_normal(mean.shape)
        low, high = self.action_space.low, self.action_space.high
        return np.clip(np.asarray(act, dtype=np.float32), low, high)

    def act(self, belief: Belief | np.ndarray) -> np.ndarray:
        """The action (action_dim,) float32 for ``belief``, encoded with the spec's layout
        (or for the env's observation vector, e.g. a raw observation; ``obs_norm`` is
        applied to either).

        Raises:
            TypeError: a Belief for a model trained on raw observations (it has no belief
                layout).
        """
        if isinstance(belief, np.ndarray):
            return self.act_batch(belief[None])[0]
        if self.layout is None:
            raise TypeError("this SB3Policy's model was trained on raw observations (estimator None): it cannot act "
                            "on a Belief; train it with a belief estimator, or pass it the raw observation vector")
        if belief.agent not in self.layout.agents:  # a bigger team than trained: encode as its robot 0
            belief = dataclasses.replace(belief, agent=f"{belief.team}_0")
        return self.act_batch(self.layout.encode(belief)[None])[0]

    @classmethod
    def load(cls, path: str | os.PathLike, config=None, deterministic: bool = True) -> "SB3Policy":
        """The policy of a file written by :func:`save_model`, to play in a match of
        ``config``. A belief model plays either colour and any team sizes: it encodes the
        slots it was trained with (teammates by name, nearest opponents first), a robot
        beyond the trained team size as its team's robot 0; a raw-observation model
        needs the team sizes it was trained on.

        Raises:
            ValueError: a raw-observation model and a ``config`` of other team sizes.
        """
        policy = cls(path, deterministic=deterministic)
        if config is not None and policy.layout is None and config.team_sizes != policy.config.team_sizes:
            raise ValueError(f"{os.fspath(path)!r} was trained on raw observations of a {policy.config.team_sizes} "
                             f"match; it cannot play team sizes {config.team_sizes} (its observation shape is fixed)")
        return policy

    def __reduce__(self):
        """Pickle as the saved model bytes and spec (worker processes rebuild it)."""
        buf = io.BytesIO()
        self.model.save(buf)
        return (_from_bytes, (_qualname(type(self.model)), buf.getvalue(), self.spec, self.deterministic))


def _from_bytes(algo: str, data: bytes, spec: dict[str, Any], deterministic: bool) -> SB3Policy:
    return SB3Policy(_resolve(algo).load(io.BytesIO(data), device="cpu"), spec, deterministic)
