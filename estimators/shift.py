"""The common-shift test of a teammate's reports: is everything it says off by one translation?

A robot misled about where it stands (its self-localisation off by a rigid transform T,
:mod:`robocup_env.faults`) reports its pose, its ball and every robot it sees in the field
frame through that wrong pose: all shifted by T (a translation for the 1 m bias). Checked
one by one against the receiver's own estimates, each item is a 1-3 sigma discrepancy;
tested jointly for one common shift, over all the items of one teammate's reports in a
window, the evidence of every item adds up on 2 degrees of freedom.

- :func:`common_shift_test`: least-squares shift of k position differences and its
  chi-square test (with the plain sum of the items' NIS for faults that are not a shift).
- :class:`ShiftWindows`: the items of each (observer, teammate) pair over a sliding window,
  tested jointly (the transform of a misled robot does not change while it lasts).
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np
from scipy.stats import chi2

from .fusion import chi2_sf
from .kernels import shift_test
from .report_kernels import shift_window_add

__all__ = ["ShiftTest", "common_shift_test", "ShiftWindows", "OUTLIER_GATE"]

#: residual NIS (2 dof) beyond which an item is an outlier of the common shift: chi-square 99.9 %
OUTLIER_GATE = float(chi2.ppf(0.999, 2))


class ShiftTest(NamedTuple):
    """The result of :func:`common_shift_test`.

    Attributes:
        shift: (2,) least-squares estimate of the common shift t (m, field frame).
        cov: (2, 2) its covariance (m^2), the common part included.
        nis: t' cov^-1 t, chi-square with 2 dof when there is no shift.
        total: sum of the items' NIS d_k' (S_k + C)^-1 d_k, chi-square with ``2 k`` dof
            when the items are independent (an approximation when C is not small).
        items: k, the number of items used (after the robust drop).
        p: the test's p-value (see :func:`common_shift_test`).
    """

    shift: np.ndarray
    cov: np.ndarray
    nis: float
    total: float
    items: int
    p: float


def common_shift_test(d: np.ndarray, S: np.ndarray, common: np.ndarray | None = None) -> ShiftTest:
    """Are k position differences explained by one common shift? (a misled self-localisation)

    A robot whose self-localisation is off by a translation t reports everything it sees
    (its ball, the robots it tracks) and its own pose shifted by t. Compared item by item
    with the receiver's own estimates of the same objects (d_k = reported - own, error
    covariance S_k), t is estimated by least squares, t = (sum S_k^-1)^-1 sum S_k^-1 d_k,
    and tested by chi-square on its 2 dof: the whole evidence of every item goes into the
    two degrees of freedom of the shift, much more power than the sum of the items' NIS
    on 2 k dof. A fault that is not a translation (a mirrored robot: d_k = -2 p_k) shows in
    the sum instead, so both are tested, Bonferroni-combined: p = min(1, 2 min(p_shift,
    p_sum)) for k >= 2. Errors shared by all items (the sender's own pose error) are
    ``common``: they add to the shift's covariance (and to each item's in the sum).

    Robust to wrong associations: with k >= 3 items, the item farthest from the shift fitted
    to the others (residual NIS on S_k plus that shift's covariance) is left out when the
    residual exceeds :data:`OUTLIER_GATE`, and so on, at most (k - 1) // 3 of them (at
    least one). A real shift moves every item alike, so it leaves no such outlier.
    Compiled (:func:`~estimators.kernels.shift_test`, numpy's order of operations).

    Args:
        d: (k, 2) differences reported - own (m), k >= 1.
        S: (k, 2, 2) their covariances without the common part (m^2).
        common: (2, 2) covariance of the error shared by every item (default 0).

    Returns:
        a :class:`ShiftTest`.
    """
    d, S = np.asarray(d, dtype=float), np.asarray(S, dtype=float)
    if d.ndim != 2 or d.shape[1] != 2 or len(d) < 1 or S.shape != (len(d), 2, 2):
        raise ValueError(f"common_shift_test: d must be (k, 2) with k >= 1 and S (k, 2, 2); got {d.shape} and {S.shape}")
    C = np.zeros((2, 2)) if common is None else np.asarray(common, dtype=float)
    if C.shape != (2, 2):
        raise ValueError(f"common_shift_test: common must be (2, 2); got {C.shape}")
    c = np.require  # C-contiguous, writable float64: one signature of the compiled test
    t, cov, nis_t, total, kept = shift_test(c(d, float, "CW"), c(S, float, "CW"), c(C, float, "CW"), OUTLIER_GATE)
    return ShiftTest(t, cov, float(nis_t), float(total), int(kept), _shift_p(nis_t, total, int(kept)))


def _shift_p(nis_t: float, total: float, k: int) -> float:
    """p-value of a shift statistic (2 dof) and a sum of k items' NIS (2 k dof), Bonferroni-combined."""
    p_shift = chi2_sf(nis_t, 2)
    if k == 1:
        return p_shift
    return min(1.0, 2.0 * min(p_shift, chi2_sf(total, 2 * k)))


class ShiftWindows:
    """The common-shift items of every (observer, teammate) pair over a sliding window.

    Each new report of a teammate adds its items (its differences to the observer's own
    estimates); :meth:`add` returns the joint :func:`common_shift_test` of all the pair's
    items of the last ``window`` seconds, so that a constant shift shows more clearly with
    every report. Successive results share items: they are summaries of the window, not
    independent evidence (:class:`~estimators.trust.TrustAssessor` keeps only the newest).

    The items are arrays, ``capacity`` per pair to start with (:meth:`arrays`); a pair's
    items beyond that double the capacity (the same results: no item is dropped before it
    leaves the window). :meth:`add` is one compiled call
    (:func:`~estimators.report_kernels.shift_window_add`).

    Args:
        window: s of items kept (> 0).
        n_agents: robots (observers and teammates are indices 0..n_agents - 1).
        capacity: items per pair the arrays hold before they grow (>= 1).
    """

    def __init__(self, window: float, n_agents: int = 14, capacity: int = 64) -> None:
        if not (isinstance(window, (int, float)) and 0 < window < math.inf):
            raise ValueError(f"invalid ShiftWindows: window={window!r} (must be > 0 and finite)")
        for name, value in (("n_agents", n_agents), ("capacity", capacity)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ValueError(f"invalid ShiftWindows: {name}={value!r} (must be an integer >= 1)")
        self.window, self.n_agents, self.capacity = float(window), int(n_agents), int(capacity)
        self.reset()

    def reset(self) -> None:
        """Forget all items."""
        n, cap = self.n_agents, self.capacity
        self._arrays = (np.zeros((n, n, cap)), np.zeros((n, n, cap, 2)), np.zeros((n, n, cap, 2, 2)),
                        np.zeros((n, n), dtype=np.int64))

    def arrays(self, room: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(times (n, n, cap), d (n, n, cap, 2), S (n, n, cap, 2, 2), count (n, n) int64): each
        pair's items in insertion order, with room for ``room`` more in every pair (for the
        compiled callers of :func:`~estimators.report_kernels.shift_window_add`; ``room`` 0:
        the arrays as they are, for callers that check the room themselves)."""
        t, d, S, count = self._arrays
        cap = t.shape[2]
        need = int(count.max()) + room if room > 0 else 0
        if need > cap:
            while cap < need:
                cap *= 2
            grow = cap - t.shape[2]
            pad = [(0, 0), (0, 0), (0, grow)]
            self._arrays = (np.pad(t, pad), np.pad(d, pad + [(0, 0)]), np.pad(S, pad + [(0, 0), (0, 0)]), count)
        return self._arrays

    def add(self, observer: int, teammate: int, time: float, d: np.ndarray, S: np.ndarray,
            common: np.ndarray | None = None) -> ShiftTest:
        """Add one report's items, d (k, 2) m and S (k, 2, 2) m^2 (k >= 1), seen at ``time``
        (s, not decreasing per pair), and test the window; ``common`` (2, 2) is the error
        shared by the items (the newest report's, e.g. the teammate's pose covariance;
        default 0). ``observer`` and ``teammate`` are agent indices below ``n_agents``."""
        d, S = np.asarray(d, dtype=float).reshape(-1, 2), np.asarray(S, dtype=float).reshape(-1, 2, 2)
        if len(d) < 1 or len(S) != len(d):
            raise ValueError(f"ShiftWindows.add: d must be (k, 2) with k >= 1 and S (k, 2, 2); got {d.shape} and {S.shape}")
        C = np.zeros((2, 2)) if common is None else np.asarray(common, dtype=float)
        if C.shape != (2, 2):
            raise ValueError(f"ShiftWindows.add: common must be (2, 2); got {C.shape}")
        for name, i in (("observer", observer), ("teammate", teammate)):
            if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= i < self.n_agents:
                raise ValueError(f"ShiftWindows.add: {name}={i!r} (must be an agent index in 0..{self.n_agents - 1})")
        c = np.require
        t, cov, nis_t, total, kept = shift_window_add(int(observer), int(teammate), float(time), self.window,
                                                      c(d, float, "CW"), c(S, float, "CW"), c(C, float, "CW"),
                                                      OUTLIER_GATE, *self.arrays(len(d)))
        return ShiftTest(t, cov, float(nis_t), float(total), int(kept), _shift_p(nis_t, total, int(kept)))
