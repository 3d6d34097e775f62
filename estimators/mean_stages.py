"""The mean baseline's per-step stages, each one compiled call for every robot (numba,
``@njit(cache=True)``).

:func:`mean_pool` moves every robot's detections of a camera frame into the field frame
and pools them per team (:func:`~estimators.kernels.mean_fusion`: the team ball, the
robot clusters). With anonymous detections (``robot_identity="team"``) :class:`~estimators.mean_fusion.MeanFusionBelief`
gives each robot's anonymous own-team clusters the names of its teammates by the
minimum-distance assignment to where it last knew them (:func:`~estimators.tracks.assign_identities`).
:func:`mean_rows` does that for every robot at once, with the compiled assignment of
:mod:`estimators.kernels` (matrices of at most :data:`~estimators.kernels.SMALL_ASSIGNMENT`
rows and columns; larger ones are left to the Python form, :func:`mean_rows_python`, the
kernel's oracle). Each robot's memory of its teammates is a table in insertion order,
as the dict it replaced: ``last`` (N, N, 2) positions, ``order`` (N, N) agent indices
and ``count`` (N,) how many it holds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import SMALL_ASSIGNMENT, assign_pairs, mean_fusion
from .linalg import hypot
from .models import detections_to_field
from .tracks import assign_identities

__all__ = ["mean_pool", "mean_rows", "mean_rows_python"]


@njit(cache=True)
def _gather(seen, pts, C):
    """Observer, point and covariance of every seen detection, in observer-major order
    (as ``seen.nonzero()``)."""
    m = 0
    for i in range(seen.shape[0]):
        for k in range(seen.shape[1]):
            m += seen[i, k]
    owner = np.empty(m, dtype=np.int64)
    slot = np.empty(m, dtype=np.int64)
    p = np.empty((m, 2))
    c = np.empty((m, 2, 2))
    q = 0
    for i in range(seen.shape[0]):
        for k in range(seen.shape[1]):
            if seen[i, k]:
                owner[q], slot[q] = i, k
                p[q] = pts[i, k]
                c[q] = C[i, k]
                q += 1
    return owner, slot, p, c


@njit(cache=True)
def mean_pool(team_signs, own_xy, poses, pose_P, ball_seen, ball_z, ball_var, rb_seen, rb_z, rb_var, rb_team, rb_ident,
              radius):
    """One camera frame of the mean baseline's pooling (:func:`~estimators.kernels.mean_fusion`):
    every ball and robot detection moved into the field frame with its observer's pose
    estimate (``poses``, ``pose_P``), the robots' team codes made absolute (times the
    observer's team sign), then pooled per team; ``own_xy`` (N, 2) are the positions
    that tell an anonymous view of the robot itself (the predicted ones, before the
    landmark update).

    Returns:
        what :func:`~estimators.kernels.mean_fusion` returns.
    """
    bp, bC = detections_to_field(poses, pose_P, ball_z, ball_var)
    rp, rC = detections_to_field(poses, pose_P, rb_z, rb_var)
    b_owner, _, b_pts, b_C = _gather(ball_seen, bp, bC)
    r_owner, r_slot, r_pts, r_C = _gather(rb_seen, rp, rC)
    r_team = np.empty(r_owner.shape[0], dtype=np.int64)
    r_ident = np.empty(r_owner.shape[0], dtype=np.int64)
    for q in range(r_owner.shape[0]):
        r_team[q] = rb_team[r_owner[q], r_slot[q]] * team_signs[r_owner[q]]
        r_ident[q] = rb_ident[r_owner[q], r_slot[q]]
    return mean_fusion(team_signs, own_xy, b_owner, b_pts, b_C, r_owner, r_pts, r_C, r_team, r_ident, radius)


@njit(cache=True)
def mean_rows(row_owner, row_group, row_kind, row_ident, g_mean, g_cov, last, order, count, max_distance):
    """Every robot's other-robot estimates of one step of the mean baseline, teammates named.

    Args:
        row_owner, row_group, row_kind, row_ident: (M,) int64 rows of
            :func:`estimators.kernels.mean_fusion` (owner ascending): kind 1 an opponent
            cluster, 2 a named teammate (``row_ident``), 3 an anonymous teammate.
        g_mean, g_cov: (G, 2), (G, 2, 2) the clusters.
        last, order, count: each robot's teammate memory (module docstring), updated in
            place with this step's named teammates.
        max_distance: an anonymous cluster farther (m) from every free name stays unnamed.

    Returns:
        (ok, owner, team, ident, mean, cov): ``ok`` False (and nothing changed) when an
        assignment would exceed :data:`~estimators.kernels.SMALL_ASSIGNMENT`; else per
        estimate (M',) its robot, +1 teammate / -1 opponent, agent index or -1, and the
        cluster's (M', 2) mean and (M', 2, 2) covariance: each robot's opponents, then
        its teammates in the order their names were first given this step.
    """
    N = count.shape[0]
    M = row_owner.shape[0]
    starts = np.zeros(N + 1, dtype=np.int64)
    for m in range(M):
        starts[row_owner[m] + 1] += 1
    for i in range(N):
        starts[i + 1] += starts[i]
        anon = 0
        for m in range(starts[i], starts[i + 1]):
            anon += row_kind[m] == 3
        if anon > 0 and (anon > SMALL_ASSIGNMENT or count[i] > SMALL_ASSIGNMENT):
            e = np.zeros(0, dtype=np.int64)
            return False, e, e, e, np.zeros((0, 2)), np.zeros((0, 2, 2))
    owner = np.empty(M, dtype=np.int64)
    ident = np.empty(M, dtype=np.int64)
    rows = np.empty(M, dtype=np.int64)
    names = np.empty(M, dtype=np.int64)  # this robot's mates: name -> cluster, in insertion order
    groups = np.empty(M, dtype=np.int64)
    anon_g = np.empty(M, dtype=np.int64)
    prev = np.empty(N, dtype=np.int64)
    pr = np.empty(M, dtype=np.int64)
    pc = np.empty(M, dtype=np.int64)
    out = 0
    for me in range(N):
        lo, hi = starts[me], starts[me + 1]
        nm = 0
        na = 0
        for m in range(lo, hi):
            k, g = row_kind[m], row_group[m]
            if k == 1:
                owner[out], ident[out], rows[out] = me, -1, g
                out += 1
            elif k == 2:
                j = row_ident[m]
                q = 0
                while q < nm and names[q] != j:
                    q += 1
                if q == nm:
                    names[nm] = j
                    nm += 1
                groups[q] = g
            else:
                anon_g[na] = g
                na += 1
        if na > 0:
            npv = 0
            for q in range(count[me]):
                j = order[me, q]
                taken = False
                for t in range(nm):
                    taken = taken or names[t] == j
                if not taken:
                    prev[npv] = j
                    npv += 1
            if npv > 0:
                cost = np.empty((npv, na))
                clipped = np.empty((npv, na))
                for a in range(npv):
                    for b in range(na):
                        g = anon_g[b]
                        cost[a, b] = hypot(last[me, prev[a], 0] - g_mean[g, 0], last[me, prev[a], 1] - g_mean[g, 1])
                        clipped[a, b] = min(cost[a, b], 1e3)
                npairs = assign_pairs(clipped, pr, pc)
                for q in range(npairs):
                    if cost[pr[q], pc[q]] < max_distance:
                        names[nm], groups[nm] = prev[pr[q]], anon_g[pc[q]]
                        nm += 1
        for q in range(nm):
            j = names[q]
            if j == me:
                continue
            g = groups[q]
            last[me, j, 0], last[me, j, 1] = g_mean[g, 0], g_mean[g, 1]
            known = False
            for t in range(count[me]):
                known = known or order[me, t] == j
            if not known:
                order[me, count[me]] = j
                count[me] += 1
            owner[out], ident[out], rows[out] = me, j, g
            out += 1
    team = np.empty(out, dtype=np.int64)
    mean = np.empty((out, 2))
    cov = np.empty((out, 2, 2))
    for m in range(out):
        team[m] = 1 if ident[m] >= 0 else -1
        mean[m] = g_mean[rows[m]]
        cov[m] = g_cov[rows[m]]
    return True, owner[:out].copy(), team, ident[:out].copy(), mean, cov


def mean_rows_python(row_owner, row_group, row_kind, row_ident, g_mean, g_cov, last, order, count, max_distance):
    """:func:`mean_rows` in Python with :func:`~estimators.tracks.assign_identities`'s
    assignment (scipy's for large matrices): the same arguments and results (``ok`` True)."""
    N = len(count)
    owner, ident, rows = [], [], []
    for me in range(N):
        sel = row_owner == me
        kinds, groups, idents = row_kind[sel].tolist(), row_group[sel].tolist(), row_ident[sel].tolist()
        opp = [g for g, k in zip(groups, kinds) if k == 1]
        mates = {j: g for g, k, j in zip(groups, kinds, idents) if k == 2}
        anon = [g for g, k in zip(groups, kinds) if k == 3]
        if anon:
            prev = {int(j): last[me, j] for j in order[me, :count[me]] if j not in mates}
            for j, b in assign_identities(prev, g_mean[anon], max_distance).items():
                mates[j] = anon[b]
        mates.pop(me, None)
        for j, g in mates.items():
            last[me, j] = g_mean[g]
            if j not in order[me, :count[me]]:
                order[me, count[me]] = j
                count[me] += 1
        owner += [me] * (len(opp) + len(mates))
        ident += [-1] * len(opp) + list(mates)
        rows += opp + list(mates.values())
    ident = np.array(ident, dtype=np.int64)
    rows = np.array(rows, dtype=np.int64)
    return (True, np.array(owner, dtype=np.int64), np.where(ident >= 0, 1, -1), ident, g_mean[rows].reshape(-1, 2),
            g_cov[rows].reshape(-1, 2, 2))
