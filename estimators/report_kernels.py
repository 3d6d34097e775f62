"""Compiled kernels of the fused wrapper's receive side: the trust's evidence windows.

The evidence of every (observer, teammate) pair is kept in fixed-size arrays
(:class:`estimators.trust.TrustAssessor`, :class:`estimators.trust.ChiSquareTrust`): for
each pair its items in insertion order, ``times`` (n, n, cap), ``codes`` (n, n, cap) int64
(the kind's index, or the degrees of freedom of a chi-square item) and ``values``
(n, n, cap, 3) (the mass (reliable, unreliable, unknown), or the NIS in column 0), their
number ``count`` (n, n), and each pair's cached summary ``cache`` (n, n, 4): the summary
in columns 0-2 (the combined mass, or 1.0 / 0.0 flagged / not in column 0) and in column 3
the time it stays valid until (NaN: none cached). The kernels repeat the Python forms
(``tests/oracles.py``: ``PairWindows``) operation for operation, so the numbers are the
same bit for bit.
"""

from __future__ import annotations

import math

from numba import njit

from .kernels import combine_evidence

__all__ = ["RULE_DS", "RULE_CHI2", "window_summary", "window_matrix"]

RULE_DS, RULE_CHI2 = 0, 1


@njit(cache=True)
def _summary_into(i, j, time, window, times, codes, values, count, cache, rule, weights, summary, prior, bounds,
                  min_samples):
    """The summary of pair (i, j) at ``time`` into ``cache[i, j]`` (unless the cached one
    is still valid), after dropping its items older than ``time - window`` (the arrays
    compacted in place, order kept). False where the Dempster-Shafer discount made an
    invalid mass (the Python form raises there; the items are dropped all the same)."""
    if time <= cache[i, j, 3]:
        return True
    start = time - window
    kept = 0
    first = math.inf
    for m in range(count[i, j]):
        if times[i, j, m] >= start:
            if kept != m:
                times[i, j, kept] = times[i, j, m]
                codes[i, j, kept] = codes[i, j, m]
                values[i, j, kept] = values[i, j, m]
            if times[i, j, kept] < first:
                first = times[i, j, kept]
            kept += 1
    count[i, j] = kept
    if rule == RULE_DS:
        r, u, k, fine = combine_evidence(codes[i, j, :kept], values[i, j, :kept], weights, summary, prior)
        if not fine:
            return False
        cache[i, j, 0], cache[i, j, 1], cache[i, j, 2] = r, u, k
    else:
        flagged = False
        if kept >= min_samples:
            total, dof = 0.0, 0
            for m in range(kept):
                total += values[i, j, m, 0]
                dof += codes[i, j, m]
            flagged = total > bounds[dof]
        cache[i, j, 0] = 1.0 if flagged else 0.0
    cache[i, j, 3] = first + window
    return True


@njit(cache=True)
def window_summary(i, j, time, window, times, codes, values, count, cache, rule, weights, summary, prior, bounds,
                   min_samples):
    """:func:`_summary_into` of one pair (``_PairWindows.summary``): False where the
    combination is invalid (the caller raises)."""
    return _summary_into(i, j, time, window, times, codes, values, count, cache, rule, weights, summary, prior, bounds,
                         min_samples)


@njit(cache=True)
def window_matrix(time, window, times, codes, values, count, cache, matrix, stale, rule, weights, summary, prior, bounds,
                  min_samples):
    """Every pair's value (``_PairWindows.matrix``) into ``matrix`` (n, n, 2): (value, valid
    until), recomputed for the pairs that gained an item (``stale``) or whose value
    expired; the value is BetP(reliable) = r + k / 2 (Dempster-Shafer) or 0.0 / 1.0 for
    flagged / not (chi-square). Clears ``stale``.

    Returns:
        (ok, i, j): ok False at the first pair (i, j) whose combination is invalid (the
        pairs before it are updated and ``stale`` is left set, as the Python form leaves them).
    """
    n = count.shape[0]
    for i in range(n):
        for j in range(n):
            if stale[i, j] or matrix[i, j, 1] < time:
                if not _summary_into(i, j, time, window, times, codes, values, count, cache, rule, weights, summary,
                                     prior, bounds, min_samples):
                    return False, i, j
                if rule == RULE_DS:
                    matrix[i, j, 0] = cache[i, j, 0] + 0.5 * cache[i, j, 2]
                else:
                    matrix[i, j, 0] = 0.0 if cache[i, j, 0] > 0.5 else 1.0
                matrix[i, j, 1] = cache[i, j, 3]
    stale[:, :] = False
    return True, -1, -1
