"""The EKF's per-step stages, each one compiled call for every robot (numba, ``@njit(cache=True)``).

:class:`~estimators.ekf.EKFBelief` spends most of a step in the Python around its
kernels: a call per filter operation, the arrays each returns, the checks between them.
These kernels chain the kernels of :mod:`estimators.kernels` and :mod:`estimators.models`
of one stage into one call that works on the filter banks' arrays in place:

- :func:`ball_motion`: the prediction of every ball filter over a step, the contact
  check and the robots' own kicks (:func:`own_kicks`) included (:meth:`BallTracker.predict`);
- :func:`localize`: the landmark association, the kidnap bookkeeping and the grouped
  update of every robot's self-localisation (:meth:`SelfLocalizer.update`);
- :func:`ball_camera`: a camera frame of every ball filter, detections into the field
  frame and the "should have seen it" check included (:meth:`BallTracker.update`);
- :func:`tracks_camera`: a camera frame of every robot-track bank, the Hungarian
  assignment of competing pairs included (:meth:`TrackBank.update`, :func:`assign_tracks`);
- :func:`picture_rows`: the tracks that go into the beliefs' snapshot, and :func:`fused_rows`
  the fused wrapper's picture of the other robots built on them.

Each declines (returns False, having changed nothing) where the Python path must take
over: a robot that is lost and re-localises by RANSAC, an assignment larger than the
compiled one (:data:`~estimators.kernels.SMALL_ASSIGNMENT`). The numbers are those of
the Python stages bit for bit (the same kernels in the same order).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import (
    SMALL_ASSIGNMENT,
    assign_pairs,
    ball_contact,
    ball_expected,
    ball_predict,
    ball_update,
    fused_picture,
    localizer_associate,
    localizer_predict,
    localizer_update,
    tracks_gate,
    tracks_predict,
    tracks_update,
    tracks_visible,
)
from .linalg import hypot, wrap
from .models import detections_to_field

__all__ = ["localize", "ball_camera", "tracks_camera", "assign_tracks", "picture_rows", "fused_rows", "own_kicks",
           "ball_motion", "predict_filters"]


# ---------------------------------------------------------------------- assignment
# ---------------------------------------------------------------------- self-localisation
@njit(cache=True)
def localize(x, P, age, nis, used, reinitialised, hist_seen, hist_bad, sum_seen, sum_bad, k, seen, z, var, lm_id,
             lm_type, map_xy, map_type, floats, lost_min_seen):
    """One camera frame of every robot's self-localisation, in place (``x``, ``P``, ``age``,
    ``nis``, ``used``, ``reinitialised`` and the kidnap history rings).

    Args:
        k: the history rings' column of this frame.
        seen, z, var, lm_id, lm_type: (N, S) landmark percepts.
        map_xy, map_type: the landmark map.
        floats: (4,) camera height (m), radial angle sigma (rad; < 0: the percepts'
            range variances), gate, lost fraction.
        lost_min_seen: detections of the window below which a robot is never lost.

    Returns:
        False when a robot is lost (more than the lost fraction of its recent detections
        gated out) with two detections or more in view: the history is recorded, and the
        caller re-localises and updates (nothing else changed). Else True, all done.
    """
    N, S = seen.shape
    reinitialised[:] = False
    if S == 0:
        return True
    any_seen = False
    for i in range(N):
        for j in range(S):
            any_seen = any_seen or seen[i, j]
    if any_seen:
        owner, _, y, H, r, _, ok, seen_n, bad_n = localizer_associate(x, P, seen, z, var, lm_id, lm_type, map_xy,
                                                                      map_type, floats[0], floats[1], floats[2])
    else:
        seen_n, bad_n = np.zeros(N, dtype=np.int64), np.zeros(N, dtype=np.int64)
    lost = False
    for i in range(N):
        sum_seen[i] += seen_n[i] - hist_seen[i, k]
        sum_bad[i] += bad_n[i] - hist_bad[i, k]
        hist_seen[i, k] = seen_n[i]
        hist_bad[i, k] = bad_n[i]
        ns, nb = sum_seen[i], sum_bad[i]
        lost = lost or ((ns >= lost_min_seen) and (nb > floats[3] * max(ns, 1)) and seen_n[i] >= 2)
    if not any_seen:
        used[:] = 0
        nis[:] = 0.0
        return True
    if lost:
        return False
    xn, Pn, nis_n, used_n = localizer_update(x, P, owner, y, H, r, ok)
    x[:] = xn
    P[:] = Pn
    nis[:] = nis_n
    used[:] = used_n
    for i in range(N):
        if used[i] > 0:
            age[i] = 0.0
    return True


# ---------------------------------------------------------------------- ball
@njit(cache=True)
def ball_camera(x, P, exists, age, updated, misses, cand, cand_C, cand_t, cand_hits, nis, poses, pose_P, seen, z, var,
                heads, mean, alive, half, floats, ints):
    """One camera frame of every ball filter (:meth:`BallTracker.update` with range/bearing
    detections and, when a ball exists, the expected view of :func:`~estimators.kernels.ball_expected`),
    in place; ``nis`` is replaced when any detection was made.

    Args:
        x ... cand_hits: the filters and candidate chains (see :func:`~estimators.kernels.ball_update`).
        poses, pose_P: (N, 3), (N, 3, 3) the robots' pose estimates.
        seen, z, var: (N, K) ball detections (range/bearing and their variances).
        heads, mean, alive: the head yaws and the robot tracks (for the expected view).
        half: (2,) the carpet's half extent (m).
        floats: (13,) gate, unseen spread of this frame, frame time, confirm time (+1e-9),
            confirm speed, confirm gate, confirm variance cap, initial speed variance, max
            speed, the expected view's max bearing, max range and min range, and 2.0.
        ints: (2,) max misses, confirm hits.
    """
    pts, C = detections_to_field(poses, pose_P, z, var)
    use_expected = False
    for i in range(exists.shape[0]):
        use_expected = use_expected or exists[i]
    if use_expected:
        expected = ball_expected(x, P, poses, heads, mean, alive, floats[9], floats[10], floats[11])
    else:
        expected = np.zeros(exists.shape[0], dtype=np.bool_)
    rng_key = np.ascontiguousarray(z[:, :, 0])
    nis_n = ball_update(x, P, exists, age, updated, misses, cand, cand_C, cand_t, cand_hits, seen, pts, C, rng_key, half,
                        floats[0], floats[1], use_expected, expected, ints[0], floats[2], floats[3], floats[4], floats[5],
                        floats[6], ints[1], floats[7], floats[8], floats[12])
    any_seen = False
    for i in range(seen.shape[0]):
        for j in range(seen.shape[1]):
            any_seen = any_seen or seen[i, j]
    if any_seen:
        nis[:] = nis_n


# ---------------------------------------------------------------------- robot tracks
@njit(cache=True)
def _sorted_unique(values, count, out):
    """The distinct values of ``values[:count]`` ascending into ``out``; returns how many."""
    n = 0
    for q in range(count):
        v = values[q]
        p = 0
        while p < n and out[p] < v:
            p += 1
        if p < n and out[p] == v:
            continue
        for t in range(n, p, -1):
            out[t] = out[t - 1]
        out[p] = v
        n += 1
    return n


@njit(cache=True)
def _find(values, n, v):
    for q in range(n):
        if values[q] == v:
            return q
    return -1


@njit(cache=True)
def assign_tracks(oi, ki, sj, d2, shared):
    """The assignment of :meth:`TrackBank._associate` from :func:`~estimators.kernels.tracks_gate`'s
    gated pairs: the pairs without conflicts as they are, and per observer with a conflict
    the minimum-cost assignment of its gated tracks and detections (gated-out pairs cost
    1e9 and are never kept).

    Returns:
        (ok, observer, detection slot, track slot): ``ok`` False (and no pairs) when an
        observer's conflict needs an assignment larger than the compiled one.
    """
    n = oi.shape[0]
    N = 0
    for p in range(n):
        N = max(N, oi[p] + 1)
    competing = np.zeros(N, dtype=np.bool_)
    for p in range(n):
        if shared[p]:
            competing[oi[p]] = True
    o_out = np.empty(n, dtype=np.int64)
    s_out = np.empty(n, dtype=np.int64)
    k_out = np.empty(n, dtype=np.int64)
    m = 0
    for p in range(n):
        if not competing[oi[p]]:
            o_out[m], s_out[m], k_out[m] = oi[p], sj[p], ki[p]
            m += 1
    tk = np.empty(n, dtype=np.int64)
    dj = np.empty(n, dtype=np.int64)
    rows = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    pr = np.empty(n, dtype=np.int64)
    pc = np.empty(n, dtype=np.int64)
    for i in range(N):
        if not competing[i]:
            continue
        c = 0
        for p in range(n):
            if oi[p] == i:
                tk[c], dj[c] = ki[p], sj[p]
                c += 1
        nr = _sorted_unique(tk, c, rows)
        nc = _sorted_unique(dj, c, cols)
        if nr > SMALL_ASSIGNMENT or nc > SMALL_ASSIGNMENT:
            e = np.zeros(0, dtype=np.int64)
            return False, e, e, e
        sub = np.full((nr, nc), np.inf)
        for p in range(n):
            if oi[p] == i:
                sub[_find(rows, nr, ki[p]), _find(cols, nc, sj[p])] = d2[p]
        cost = np.where(np.isfinite(sub), sub, 1e9)
        npairs = assign_pairs(cost, pr, pc)
        for q in range(npairs):
            if np.isfinite(sub[pr[q], pc[q]]):
                o_out[m], s_out[m], k_out[m] = i, cols[pc[q]], rows[pr[q]]
                m += 1
    return True, o_out[:m].copy(), s_out[:m].copy(), k_out[:m].copy()


@njit(cache=True)
def tracks_camera(alive, mean, cov, team, ident, age, hits, misses, confirmed, frame_updated, frame_visible, last_known,
                  poses, pose_P, seen, z, var, teams, idents, heads, floats, ints):
    """One camera frame of every observer's robot tracks (``EKFBelief._update_tracks_camera``:
    detections into the field frame, the tracks in view, :meth:`TrackBank.update`), in
    place, but the naming of anonymous teammates.

    Args:
        alive ... last_known: the track bank's arrays.
        poses, pose_P: the observers' pose estimates.
        seen, z, var, teams, idents: (N, S) robot detections.
        heads: (N,) head yaws.
        floats: (3,) the view's half angle and range (rad, m) of "should be seen", gate.
        ints: (4,) confirm window, max misses, confirm hits, named at birth (0 / 1).

    Returns:
        (ok, newly, anonymous_mates): ``ok`` False (nothing changed) when a conflict needs
        an assignment larger than the compiled one; else the (N, K) newly confirmed tracks
        and whether one of them is an anonymous own-team track (to be named).
    """
    pts, C = detections_to_field(poses, pose_P, z, var)
    vis = tracks_visible(mean, poses, heads, floats[0], floats[1])
    oi, ki, sj, d2, shared = tracks_gate(alive, mean, cov, team, ident, seen, pts, C, teams, idents, floats[2])
    ok, oa, sa, ka = assign_tracks(oi, ki, sj, d2, shared)
    if not ok:
        return False, np.zeros(alive.shape, dtype=np.bool_), False
    newly, anonymous_mates = tracks_update(alive, mean, cov, team, ident, age, hits, misses, confirmed, frame_updated,
                                           frame_visible, last_known, oa, sa, ka, seen, pts, C, teams, idents, vis,
                                           True, ints[0], ints[1], ints[2], ints[3] != 0)
    return True, newly, anonymous_mates


# ---------------------------------------------------------------------- the snapshot
@njit(cache=True)
def picture_rows(alive, confirmed, team, ident, mean, cov, age):
    """The confirmed live tracks of every observer that go into its beliefs (named
    teammates and every robot not of its team), in (observer, slot) order
    (``EKFBelief._picture``).

    Returns:
        owner, team, ident (M,) int64; mean (M, 2), cov (M, 2, 2), age (M,) new arrays.
    """
    N, K = alive.shape
    m = 0
    for i in range(N):
        for k in range(K):
            m += alive[i, k] and confirmed[i, k] and ((team[i, k] > 0 and ident[i, k] >= 0) or team[i, k] <= 0)
    owner = np.empty(m, dtype=np.int64)
    t_out = np.empty(m, dtype=np.int64)
    i_out = np.empty(m, dtype=np.int64)
    mean_out = np.empty((m, 2))
    cov_out = np.empty((m, 2, 2))
    age_out = np.empty(m)
    q = 0
    for i in range(N):
        for k in range(K):
            if alive[i, k] and confirmed[i, k] and ((team[i, k] > 0 and ident[i, k] >= 0) or team[i, k] <= 0):
                owner[q], t_out[q], i_out[q], age_out[q] = i, team[i, k], ident[i, k], age[i, k]
                mean_out[q] = mean[i, k]
                cov_out[q] = cov[i, k]
                q += 1
    return owner, t_out, i_out, mean_out, cov_out, age_out


@njit(cache=True)
def fused_rows(mate, rep_ok, usable, alive, confirmed, team, ident, mean, cov, age, rep_pose, rep_pose_cov, rep_time,
               set_n, set_x, set_P, set_age, t_ref, poses, floats):
    """The other robots of the fused wrapper's team picture (``FusedEKFBelief._picture``):
    :func:`picture_rows` of the receivers' tracks, then
    :func:`~estimators.kernels.fused_picture` with the teammates' reports each receiver
    holds (``mate`` and ``rep_ok``, (N, N) bool) and uses (and ``usable``).

    Args:
        floats: (6,) time (s), walk (m/s), max_var (m^2), names_reliable (1 or 0), two, gate.

    Returns:
        :func:`~estimators.kernels.fused_picture`'s (owner, team, ident, mean, cov, age).
    """
    N = mate.shape[0]
    known = np.empty((N, N), dtype=np.bool_)
    reported = np.empty((N, N), dtype=np.bool_)
    for i in range(N):
        for j in range(N):
            known[i, j] = mate[i, j] and rep_ok[i, j]
            reported[i, j] = known[i, j] and usable[i, j]
    o_owner, o_team, o_ident, o_mean, o_cov, o_age = picture_rows(alive, confirmed, team, ident, mean, cov, age)
    return fused_picture(reported, rep_pose, rep_pose_cov, rep_time, floats[0], floats[1], floats[2], floats[3] != 0.0,
                         o_owner, o_team, o_ident, o_mean, o_cov, o_age, set_n, set_x, set_P, set_age, t_ref, poses, known,
                         floats[4], floats[5])


# ---------------------------------------------------------------------- prediction
@njit(cache=True)
def predict_filters(x, P, odo, trans2, rot, floor_var, max_var, pose_age, dt,
                    b_x, b_P, b_exists, b_age, b_poses, b_mean, b_cov, b_alive, cmd, Q_free, Q_contact, Q_stopped, cap,
                    half, b_floats, t_cov, t_age, t_alive, t_q, t_cap, t_dt, t_max_age):
    """Every filter's motion prediction over a step in one call (``EKFBelief._predict``),
    in place, in the order of the three calls it stands for, each with its filter's
    arguments: :func:`~estimators.kernels.localizer_predict`
    (:meth:`~estimators.localization.SelfLocalizer.prediction_args`), then, when any ball
    estimate exists, :func:`ball_motion` among the predicted poses and the robot tracks
    (:meth:`~estimators.ball.BallTracker.motion_args`), then
    :func:`~estimators.kernels.tracks_predict`
    (:meth:`~estimators.tracks.TrackBank.prediction_args`)."""
    localizer_predict(x, P, odo, trans2, rot, floor_var, max_var, pose_age, dt)
    known = False
    for i in range(b_exists.shape[0]):
        known = known or b_exists[i]
    if known:
        ball_motion(b_x, b_P, b_exists, b_age, b_poses, b_mean, b_cov, b_alive, cmd, Q_free, Q_contact, Q_stopped, cap,
                    half, b_floats)
    tracks_predict(t_cov, t_age, t_alive, t_q, t_cap, t_dt, t_max_age)


# ---------------------------------------------------------------------- ball motion
@njit(cache=True)
def own_kicks(cmd, ball_x, known, poses, floats):
    """(N, 2) ball velocity change each robot expects from its own kick command ``cmd``
    (N,) (``EKFBelief._own_kicks``): ``min(cmd, 1)`` times the kick speed along its
    heading, for a ball estimate ``ball_x`` (N, >= 2) that is ``known`` and at its feet
    (:func:`robocup_env.rules.ball_at_feet` from its pose estimate ``poses`` (N, 3); the
    distance is C's hypot, where ``ball_at_feet`` uses Python's ``math.hypot``: a
    decision within 1e-16 m of the reach could differ).

    Args:
        floats: (5,) robot radius, ball radius, kick reach (m), kick half angle (rad),
            kick speed (m/s).
    """
    N = cmd.shape[0]
    out = np.zeros((N, 2))
    for i in range(N):
        if not known[i] or cmd[i] <= 0:
            continue
        dx, dy = ball_x[i, 0] - poses[i, 0], ball_x[i, 1] - poses[i, 1]
        gap = hypot(dx, dy) - floats[0] - floats[1]
        if gap <= floats[2] and abs(wrap(math.atan2(dy, dx) - poses[i, 2])) <= floats[3]:
            s = min(cmd[i], 1.0) * floats[4]
            out[i, 0], out[i, 1] = s * math.cos(poses[i, 2]), s * math.sin(poses[i, 2])
    return out


@njit(cache=True)
def ball_motion(x, P, exists, age, poses, mean, cov, alive, cmd, Q_free, Q_contact, Q_stopped, cap, half, floats):
    """The prediction of every ball estimate over a step (``EKFBelief._predict``), in
    place: which balls a robot is within reach of (:func:`~estimators.kernels.ball_contact`),
    the robots' own kicks (:func:`own_kicks`) and :func:`~estimators.kernels.ball_predict`.

    Args:
        x, P, exists, age: the ball filters.
        poses: (N, 3) the robots' (predicted) pose estimates; mean, cov, alive: their tracks.
        cmd: (N,) kick commands (0 without one).
        Q_free, Q_contact, Q_stopped, cap, half: as :func:`~estimators.kernels.ball_predict`.
        floats: (13,) dt, deceleration, stop speed, its square, kick variance, max age,
            max position variance, contact distance, then the five of :func:`own_kicks`.
    """
    contact = ball_contact(x, poses, mean, cov, alive, floats[7])
    kick = own_kicks(cmd, x, exists, poses, floats[8:])
    use_kick = False
    for i in range(kick.shape[0]):
        use_kick = use_kick or kick[i, 0] != 0 or kick[i, 1] != 0
    xo, Po = ball_predict(x, P, exists, age, kick, use_kick, contact, True, floats[0], floats[1],
                          floats[2], floats[3], floats[4], Q_free, Q_contact, Q_stopped, cap, half, floats[5], floats[6])
    x[:] = xo
    P[:] = Po
