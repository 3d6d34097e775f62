"""agents: policies that act on belief states."""

from .policy import Policy
from .scripted import RandomWalker, RandomWalkerParams

__all__ = ["Policy", "RandomWalker", "RandomWalkerParams"]
