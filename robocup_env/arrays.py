"""Small array helpers shared by the sensors and the estimators."""

from __future__ import annotations

import numpy as np

__all__ = ["rank_in_groups"]


def rank_in_groups(groups: np.ndarray) -> np.ndarray:
    """Position of each element within its run of equal values in a sorted (m,) array.

    >>> rank_in_groups(np.array([0, 0, 3, 3, 3, 5])).tolist()
    [0, 1, 0, 1, 2, 0]
    """
    first = np.ones(len(groups), dtype=bool)
    first[1:] = groups[1:] != groups[:-1]
    idx = np.arange(len(groups))
    return idx - np.maximum.accumulate(np.where(first, idx, 0))
