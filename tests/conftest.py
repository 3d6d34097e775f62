import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest  # noqa: E402
from helpers import EXACT_CAMERA, NO_MOTION_NOISE  # noqa: E402

import robocup_env  # noqa: E402


@pytest.fixture
def exact_env():
    """1 v 1, exact camera, no motion noise."""
    return robocup_env.parallel_env(team_size=1, **EXACT_CAMERA, **NO_MOTION_NOISE)
