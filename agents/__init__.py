"""agents: policies that act on belief states."""

from .policy import Policy
from .roles import BallChaser, Goalie, Striker, TeamPolicy
from .scripted import RandomWalker, RandomWalkerParams

__all__ = ["Policy", "RandomWalker", "RandomWalkerParams", "BallChaser", "Striker", "Goalie", "TeamPolicy"]
