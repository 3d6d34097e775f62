"""agents: policies that act on belief states."""

from .policy import Policy
from .roles import BallChaser, Goalie, Striker, TeamPolicy
from .scripted import RandomWalker, RandomWalkerParams

__all__ = ["Policy", "RandomWalker", "RandomWalkerParams", "BallChaser", "Striker", "Goalie", "TeamPolicy",
           "TeamVecEnv", "SingleRobotEnv", "SB3Policy", "save_model", "load_model"]

_SB3_NAMES = {"TeamVecEnv", "SingleRobotEnv", "SB3Policy", "save_model", "load_model"}


def __getattr__(name: str):
    """The SB3 adapters, imported on first use (they need the ``rl`` extra: torch and
    stable-baselines3)."""
    if name in _SB3_NAMES:
        try:
            from . import sb3
        except ImportError as exc:  # pragma: no cover - depends on the installed extras
            raise ImportError(f"agents.{name} needs the rl extra: pip install -e '.[rl]' ({exc})") from exc
        return getattr(sb3, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
