"""robocup_env: a RoboCup SPL match simulator as a PettingZoo ParallelEnv.

>>> import robocup_env
>>> env = robocup_env.parallel_env(team_size=2, max_cycles=5)
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs)[:2]
['blue_0', 'blue_1']
"""

from __future__ import annotations

from typing import Any

from .comm import Channel, Delivery
from .config import (
    FIELD_PRESETS,
    BallConfig,
    CameraConfig,
    CommConfig,
    FaultsConfig,
    FieldConfig,
    GlobalEyeConfig,
    NoiseConfig,
    RoboCupConfig,
    RobotConfig,
    RulesConfig,
    make_config,
)
from .field import LANDMARK_TYPES, Field, Landmark
from .geometry import wrap_angle
from .match import RoboCupEnv
from .physics import WorldState
from .scenarios import EVAL_SEEDS, SCENARIOS, Scenario
from .spaces import ObservationLayout
from .types import CameraFrame, Detection

__all__ = [
    "parallel_env", "env", "raw_env", "RoboCupEnv", "RoboCupConfig", "FieldConfig", "RobotConfig",
    "BallConfig", "CameraConfig", "GlobalEyeConfig", "NoiseConfig", "RulesConfig", "FIELD_PRESETS",
    "make_config", "WorldState", "CameraFrame", "Detection", "Field", "Landmark", "LANDMARK_TYPES",
    "ObservationLayout", "wrap_angle", "CommConfig", "FaultsConfig", "Channel", "Delivery",
    "SCENARIOS", "Scenario", "EVAL_SEEDS",
]

__version__ = "0.1.0"


def parallel_env(render_mode: str | None = None, config: RoboCupConfig | dict | None = None,
                 **overrides: Any) -> RoboCupEnv:
    """The match as a PettingZoo ``ParallelEnv`` (see :class:`RoboCupEnv`)."""
    return RoboCupEnv(render_mode=render_mode, config=config, **overrides)


def env(render_mode: str | None = None, config: RoboCupConfig | dict | None = None, **overrides: Any):
    """The AEC form (PettingZoo's ``parallel_to_aec`` with its standard wrappers)."""
    from pettingzoo.utils import wrappers
    from pettingzoo.utils.conversions import parallel_to_aec

    aec = parallel_to_aec(parallel_env(render_mode=render_mode, config=config, **overrides))
    aec = wrappers.OrderEnforcingWrapper(aec)
    return aec


raw_env = parallel_env
