"""The policy protocol: ``reset(seed)`` and ``act(belief) -> action``."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from estimators.belief import Belief

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """Maps one robot's :class:`~estimators.belief.Belief` to its action.

    ``act`` returns a float32 array (4,) in [-1, 1]: forward, leftward, turn, kick.
    ``reset(seed)`` clears internal state and seeds the policy's own generator.
    """

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, belief: Belief) -> np.ndarray: ...
