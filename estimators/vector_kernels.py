"""Compiled kernels of the belief vectors (numba, ``@njit(cache=True)``).

:func:`encode_vectors` writes the flat vectors of :class:`~estimators.belief.BeliefLayout`
for every robot in one call, from field-frame arrays; :func:`picture_slots` assigns the
other-robot estimates of a :class:`~estimators.belief.BeliefArrays` snapshot to their
vector slots (teammates by name, opponents nearest first); :func:`encode_snapshot` does
both for a snapshot in one call. Bit for bit the numpy code
they replaced (kept beside the tests as the oracle, ``tests/oracles.py``): the same
element-wise operations in the same order, the covariance rotations as OpenBLAS's
products (:func:`~estimators.linalg.mm`), numpy's NaN rules of ``minimum``, ``maximum``
and ``clip``; no fastmath. Inputs are C-contiguous float64 / int64 / bool arrays and
Python floats and ints, so each kernel compiles once. ``NUMBA_DISABLE_JIT=1`` runs the
same code as Python.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import mm, mm_bt

__all__ = ["FRAME_CODES", "encode_vectors", "picture_slots", "encode_snapshot"]

#: ``observation_frame`` -> the frame code the kernels take
FRAME_CODES = {"field": 0, "team": 1, "robot": 2}


@njit(cache=True)
def _min(a, b):
    """``np.minimum`` of two floats (a NaN propagates)."""
    if a != a or a <= b:
        return a
    return b


@njit(cache=True)
def _clip(x, lo, hi):
    """``np.clip`` of one float (numpy's ``min(max(x, lo), hi)``, a NaN stays NaN)."""
    if x != x:
        return x
    y = x if x > lo else lo
    return y if y < hi else hi


@njit(cache=True)
def _rotate(cov, c, s, b, tmp, out):
    """out = B cov B' with B the rotation R(-theta) (c, s = cos, sin theta) on each (x, y)
    pair of components of the (k, k) ``cov`` and 1 on an odd last one (a heading)."""
    k = cov.shape[0]
    b[:, :] = 0.0
    for q in range(0, k - 1, 2):
        b[q, q] = c
        b[q + 1, q + 1] = c
        b[q, q + 1] = s
        b[q + 1, q] = -s
    if k % 2:
        b[k - 1, k - 1] = 1.0
    mm(b, cov, tmp)
    mm_bt(tmp, b, out)


@njit(cache=True)
def _sd_corr(cov, sd, r):
    """Standard deviations (k,) and correlations (k (k - 1) / 2,) of a (k, k) covariance,
    upper triangle row by row; 0 where a deviation is 0 (round-off beyond +-1 is clipped later)."""
    k = cov.shape[0]
    for a in range(k):
        v = cov[a, a]
        sd[a] = math.sqrt(v if (v != v or v >= 0.0) else 0.0)
    q = 0
    for a in range(k):
        for b in range(a + 1, k):
            den = sd[a] * sd[b]
            if den == 0.0:
                den = np.inf
            r[q] = cov[a, b] / den
            q += 1


@njit(cache=True)
def encode_vectors(frame, observer, sign, scales, goal, low, high, self_mean, self_cov, self_age, ball_present,
                   ball_mean, ball_cov, ball_age, owner, slot, mean, cov, age, offsets):
    """Belief vectors (N, size) float32 of N robots (see :class:`~estimators.belief.BeliefLayout`).

    Args:
        frame: 0 field, 1 team, 2 robot (:data:`FRAME_CODES`).
        observer: (N,) int64 agent index of each row's robot.
        sign: (n_agents,) -1.0 where an agent's quantities turn by pi (red, team or robot frame), else 1.0.
        scales: (3,) position scale P (m), speed scale V (m/s), age saturation (s).
        goal: (3, 2) the opponent goal's centre and posts in the team frame, m.
        low, high: (size,) the bounds every entry is clipped to.
        self_mean, self_cov, self_age: (N, 3), (N, 3, 3), (N,) own pose estimates, field frame.
        ball_present, ball_mean, ball_cov, ball_age: (N,) bool, (N, 4), (N, 4, 4), (N,);
            a non-finite velocity variance means the velocity is unknown.
        owner, slot: (M,) int64 row and vector slot of each other-robot estimate (a
            negative slot: not in the vector).
        mean, cov, age: (M, 2), (M, 2, 2), (M,) those estimates, field frame.
        offsets: (4,) int64 size of a vector, length of the self block, first ball entry,
            first other-robot entry (an other-robot block has 7 entries).
    """
    n = self_mean.shape[0]
    size, n_self, ball0, other0 = offsets[0], offsets[1], offsets[2], offsets[3]
    p, v, t = scales[0], scales[1], scales[2]
    robot = frame == 2
    out = np.zeros((n, size))
    c_row, s_row = np.empty(n), np.empty(n)
    ox, oy = np.zeros(n), np.zeros(n)
    b3, t3, r3 = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    b4, t4, r4 = np.empty((4, 4)), np.empty((4, 4)), np.empty((4, 4))
    b2, t2, r2 = np.empty((2, 2)), np.empty((2, 2)), np.empty((2, 2))
    c4 = np.empty((4, 4))
    sd, r = np.empty(4), np.empty(6)
    for i in range(n):
        sg = sign[observer[i]]
        if robot:
            c, s = math.cos(self_mean[i, 2]), math.sin(self_mean[i, 2])
            ox[i], oy[i] = self_mean[i, 0], self_mean[i, 1]
            _rotate(self_cov[i], c, s, b3, t3, r3)
            pc = r3
        else:
            c, s = sg, 0.0
            pc = self_cov[i]
        c_row[i], s_row[i] = c, s
        row = out[i]
        k = 0
        if not robot:
            row[0] = c * self_mean[i, 0] / p
            row[1] = c * self_mean[i, 1] / p
            k = 2
        heading = self_mean[i, 2] + (np.pi if sg < 0 else 0.0)
        row[k] = math.cos(heading)
        row[k + 1] = math.sin(heading)
        _sd_corr(pc, sd, r)
        if not robot:
            r[1] *= sg
            r[2] *= sg
        row[k + 2] = sd[0] / p
        row[k + 3] = sd[1] / p
        row[k + 4] = sd[2] / np.pi
        row[k + 5] = r[0]
        row[k + 6] = r[1]
        row[k + 7] = r[2]
        row[k + 8] = _min(self_age[i], t) / t
        if robot:  # the opponent goal: team frame -> field frame -> robot frame
            for j in range(3):
                gx = sg * goal[j, 0] - ox[i]
                gy = sg * goal[j, 1] - oy[i]
                row[n_self + 2 * j] = (c * gx + s * gy) / p
                row[n_self + 2 * j + 1] = (-s * gx + c * gy) / p
        if ball_present[i]:
            vel_known = math.isfinite(ball_cov[i, 2, 2]) and math.isfinite(ball_cov[i, 3, 3])
            c4[:, :] = ball_cov[i]
            if not vel_known:  # an unknown velocity: its rows and columns carry nothing
                c4[2:, :] = 0.0
                c4[:, 2:] = 0.0
            if robot:
                _rotate(c4, c, s, b4, t4, r4)
                c4[:, :] = r4
            _sd_corr(c4, sd, r)
            known = 1.0 if vel_known else 0.0
            d0, d1 = ball_mean[i, 0] - ox[i], ball_mean[i, 1] - oy[i]
            vx, vy = ball_mean[i, 2] * known, ball_mean[i, 3] * known
            row[ball0] = 1.0
            row[ball0 + 1] = (c * d0 + s * d1) / p
            row[ball0 + 2] = (-s * d0 + c * d1) / p
            row[ball0 + 3] = (c * vx + s * vy) / v
            row[ball0 + 4] = (-s * vx + c * vy) / v
            row[ball0 + 5] = known
            row[ball0 + 6] = sd[0] / p
            row[ball0 + 7] = sd[1] / p
            row[ball0 + 8] = sd[2] / v
            row[ball0 + 9] = sd[3] / v
            for q in range(6):
                row[ball0 + 10 + q] = r[q]
            row[ball0 + 16] = _min(ball_age[i], t) / t
    for m in range(owner.shape[0]):
        if slot[m] < 0:
            continue
        i = owner[m]
        co, so = c_row[i], s_row[i]
        d0, d1 = mean[m, 0] - ox[i], mean[m, 1] - oy[i]
        if robot:
            _rotate(cov[m], co, so, b2, t2, r2)
            _sd_corr(r2, sd, r)
        else:
            _sd_corr(cov[m], sd, r)
        j = other0 + 7 * slot[m]
        row = out[i]
        row[j] = 1.0
        row[j + 1] = (co * d0 + so * d1) / p
        row[j + 2] = (-so * d0 + co * d1) / p
        row[j + 3] = sd[0] / p
        row[j + 4] = sd[1] / p
        row[j + 5] = r[0]
        row[j + 6] = _min(age[m], t) / t
    vec = np.empty((n, size), dtype=np.float32)
    for i in range(n):
        for j in range(size):
            vec[i, j] = _clip(out[i, j], low[j], high[j])
    return vec


@njit(cache=True)
def _before(a, b):
    """Sort order of two distances: ascending, a NaN last (as ``np.lexsort``)."""
    return a < b or (b != b and a == a)


@njit(cache=True)
def picture_slots(owner, team, ident, mean, self_mean, mate_slot, mate_slots, opponent_slots):
    """Vector slot (M,) int64 of each other-robot estimate of a snapshot, -1 if it has none.

    A teammate (``team > 0``) goes to ``mate_slot[owner, ident]`` (its agent-order slot
    among the observer's teammates); an opponent (``team <= 0``) to ``mate_slots + rank``
    with ``rank`` its place among the observer's opponents by squared distance from the
    observer's own position, nearest first, ties in row order; ranks from
    ``opponent_slots`` on get none.

    Args:
        owner, team, ident: (M,) int64 observer row, team relation and agent index.
        mean: (M, 2) field-frame positions; self_mean: (N, 3) the observers' own poses.
        mate_slot: (N, N) int64 slot of agent j among observer i's teammates.
    """
    m = owner.shape[0]
    n_agents = mate_slot.shape[1]
    slot = np.full(m, -1, dtype=np.int64)
    d2 = np.empty(m)
    for k in range(m):
        if team[k] > 0:
            j = ident[k] if ident[k] >= 0 else ident[k] + n_agents
            slot[k] = mate_slot[owner[k], j]
        else:
            dx = mean[k, 0] - self_mean[owner[k], 0]
            dy = mean[k, 1] - self_mean[owner[k], 1]
            d2[k] = dx * dx + dy * dy
    order = np.empty(m, dtype=np.int64)
    for i in range(self_mean.shape[0]):
        count = 0
        for k in range(m):  # this observer's opponents in row order, insertion-sorted (stable)
            if owner[k] != i or team[k] > 0:
                continue
            q = count
            while q > 0 and _before(d2[k], d2[order[q - 1]]):
                order[q] = order[q - 1]
                q -= 1
            order[q] = k
            count += 1
        for q in range(min(count, opponent_slots)):
            slot[order[q]] = mate_slots + q
    return slot


@njit(cache=True)
def encode_snapshot(frame, sign, scales, goal, low, high, offsets, mate_slot, counts, self_mean, self_cov, self_age,
                    ball_present, ball_mean, ball_cov, ball_age, owner, team, ident, mean, cov, age):
    """Belief vectors (N, size) float32 of every robot of a snapshot in one call: the
    slots of :func:`picture_slots` (``counts`` (2,) int64: teammate and opponent slots),
    then :func:`encode_vectors` with robot i in row i (the other arguments as theirs)."""
    slot = picture_slots(owner, team, ident, mean, self_mean, mate_slot, counts[0], counts[1])
    return encode_vectors(frame, np.arange(self_mean.shape[0]), sign, scales, goal, low, high, self_mean, self_cov,
                          self_age, ball_present, ball_mean, ball_cov, ball_age, owner, slot, mean, cov, age, offsets)
