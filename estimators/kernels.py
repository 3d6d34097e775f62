"""Compiled kernels of the estimators' hot stages (numba, ``@njit(cache=True)``).

One kernel per filter stage, called once per step for every robot at once: the
self-localisation prediction, landmark association and grouped update; the ball
filter's prediction, detection gating, update and confirmation; the robot tracks'
prediction, gating and update; the EKF wrapper's contact / expected-visibility / own-kick
helpers; the fused wrapper's exchange (the team ball, the checks of a report and the
common-shift test, the trust's combination of evidence, the send rule, the merged reported
robots and the team picture). Inputs are C-contiguous float64 / int64 / bool arrays and Python floats, so a
kernel compiles once per signature and never again after warm-up (compiled code is
cached in ``__pycache__`` next to this file; ``NUMBA_CACHE_DIR`` moves it).

The motion and measurement models the stages apply live in :mod:`estimators.models`.
Bit-for-bit equal to the numpy code they replaced (kept beside the tests as the oracle):
the same operations in the same order, no fastmath, the matrix products of
:mod:`estimators.linalg` (OpenBLAS's order); linear solves call LAPACK
(``np.linalg.solve``; the localiser's update and the team ball's 4 x 4 inverses make its
LAPACK call into buffers, :func:`~estimators.linalg.solve_into` and
:func:`~estimators.linalg.inverse_into`) as numpy does. ``NUMBA_DISABLE_JIT=1`` runs the same code as
Python (with an exact fma).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robocup_env.spaces import CameraSlot as C

from .linalg import PIVOT_DTYPE, fma, hypot, inverse_into, mahalanobis2_2, mm, mm_bt, mv2, mv3, solve_into, spow, vm, wrap
from .models import ball_roll, landmark_range_sigma, odometry_step, range_bearing

__all__ = ["localizer_predict", "localizer_associate", "localizer_update", "ball_predict", "ball_propagate",
           "ball_update", "tracks_predict", "tracks_gate", "tracks_update", "record_last_known", "tracks_visible",
           "ball_contact", "ball_expected", "mean_fusion", "camera_percepts_into", "extra_opponents",
           "fuse_ball", "ball_loo_nis", "report_misses", "drop_missed", "team_picture", "team_ball", "team_fusion", "propagate_reports",
           "send_due", "send_order", "message_rows", "shift_test", "report_evidence", "combine_evidence", "merge_reports",
           "merge_stale", "merge_changed", "fused_picture", "ball_evidence", "clip_mass", "assign_pairs"]


@njit(cache=True)
def _symmetrize_into(A, out):
    n = A.shape[0]
    for r in range(n):
        for c in range(n):
            out[r, c] = 0.5 * (A[r, c] + A[c, r])


@njit(cache=True)
def _cap_into(P, max_var):
    """Scale covariance P (n, n) in place so no diagonal entry exceeds ``max_var`` (n,)
    (as :func:`estimators.bank.cap_covariance`, which leaves uncapped ones bit for bit)."""
    n = P.shape[0]
    over = False
    for r in range(n):
        if not P[r, r] <= max_var[r]:
            over = True
    if not over:
        return
    scale = np.empty(n)
    for r in range(n):
        scale[r] = math.sqrt(min(1.0, max_var[r] / max(P[r, r], 1e-300)))
    for r in range(n):
        for c in range(n):
            P[r, c] = P[r, c] * scale[r] * scale[c]


@njit(cache=True)
def _any_over(P, max_var):
    """Whether any covariance of the bank P (N, n, n) has a diagonal entry above ``max_var``."""
    for i in range(P.shape[0]):
        for r in range(P.shape[1]):
            if not P[i, r, r] <= max_var[r]:
                return True
    return False


@njit(cache=True)
def _cap_bank(P, max_var):
    """:func:`estimators.bank.cap_covariance` of a bank (N, n, n), in place: all or nothing,
    as numpy's version (which returns P itself when nothing exceeds the cap)."""
    if not _any_over(P, max_var):
        return
    n = P.shape[1]
    scale = np.empty(n)
    for i in range(P.shape[0]):
        for r in range(n):
            scale[r] = math.sqrt(min(1.0, max_var[r] / max(P[i, r, r], 1e-300)))
        for r in range(n):
            for c in range(n):
                P[i, r, c] = P[i, r, c] * scale[r] * scale[c]


@njit(cache=True)
def _predict_cov(F, P, Q, FP, FPF, out, use_spread, spread):
    """out = sym(F P F' + Q) (as ``symmetrize(bank_predict(...))``), with ``spread`` added
    to the first two variances before symmetrising when ``use_spread``; FP, FPF are scratch."""
    mm(F, P, FP)
    mm_bt(FP, F, FPF)
    n = P.shape[0]
    for r in range(n):
        for k in range(n):
            FPF[r, k] = FPF[r, k] + Q[r, k]
    if use_spread:
        FPF[0, 0] = FPF[0, 0] + spread
        FPF[1, 1] = FPF[1, 1] + spread
    _symmetrize_into(FPF, out)


# ---------------------------------------------------------------------- self-localisation
@njit(cache=True)
def localizer_predict(x, P, odo, trans2, rot, floor_var, max_var, age, dt):
    """Odometry prediction of every robot (:meth:`SelfLocalizer.predict`), in place.

    Args:
        x, P: (N, 3), (N, 3, 3) pose estimates, overwritten by x' (by
            :func:`~estimators.models.odometry_step`) and P' = cap(sym(F P F' + Q)).
        odo: (N, 3) robot-frame motion.
        trans2: odometry_translation squared; rot: odometry_rotation.
        floor_var, max_var: (3,) process-noise floor and cap variances.
        age, dt: (N,) the estimates' ages, which grow by ``dt`` (s).
    """
    n = x.shape[0]
    F = np.eye(3)
    Q = np.zeros((3, 3))
    FP = np.empty((3, 3))
    FPF = np.empty((3, 3))
    for i in range(n):  # the pose is read into scalars and P[i] into FP before either is written
        odometry_step(x[i, 0], x[i, 1], x[i, 2], odo[i, 0], odo[i, 1], odo[i, 2], trans2, rot, floor_var, x[i], F, Q)
        _predict_cov(F, P[i], Q, FP, FPF, P[i], False, 0.0)
        age[i] = age[i] + dt
    _cap_bank(P, max_var)


@njit(cache=True)
def _innovation_cov(H, P, r0, r1, HP, S):
    """S = H P H' + diag(r0, r1) for H (2, 3) and P (3, 3)."""
    mm(H, P, HP)
    mm_bt(HP, H, S)
    S[0, 0] = S[0, 0] + r0
    S[1, 1] = S[1, 1] + r1


@njit(cache=True)
def localizer_associate(x, P, seen, z, var, lm_id, lm_type, map_xy, map_type, height, angle_sigma, gate):
    """Flat association of every robot's landmark detections (:meth:`SelfLocalizer.associate`).

    Args:
        x, P: (N, 3), (N, 3, 3) pose estimates.
        seen, z, var, lm_id, lm_type: (N, S) landmark percepts (bool, (N, S, 2) range and
            bearing, (N, S, 2) their variances, ids or -1, type codes or -1).
        map_xy, map_type: (L, 2), (L,) the landmark map.
        height, angle_sigma: camera model of the range variance at the predicted range
            (``angle_sigma`` < 0: use the percept's range variance).
        gate: Mahalanobis gate.

    Returns:
        (owner, landmark, y, H, r, d2, ok, seen_n, bad_n): per detection (row-major) the
        robot, map landmark (by id, or the nearest by Mahalanobis distance among its
        type), residual (2,), Jacobian (2, 3), variances (2,), distance^2 and whether it
        passes the gate; per robot the counts of detections and of gated-out ones.
    """
    N, S = seen.shape
    L = map_xy.shape[0]
    m = np.count_nonzero(seen)
    owner = np.empty(m, dtype=np.int64)
    ids = np.empty(m, dtype=np.int64)
    y = np.empty((m, 2))
    H = np.empty((m, 2, 3))
    r = np.empty((m, 2))
    d2 = np.empty(m)
    ok = np.empty(m, dtype=np.bool_)
    seen_n = np.zeros(N, dtype=np.int64)
    bad_n = np.zeros(N, dtype=np.int64)
    zh = np.empty(2)
    Hl = np.empty((2, 3))
    HP = np.empty((2, 3))
    Sm = np.empty((2, 2))
    k = 0
    for i in range(N):
        px, py, th = x[i, 0], x[i, 1], x[i, 2]
        for j in range(S):
            if not seen[i, j]:
                continue
            r0, r1 = var[i, j, 0], var[i, j, 1]
            lid = lm_id[i, j]
            if lid < 0:
                best = np.inf
                lid = 0
                for ll in range(L):
                    range_bearing(px, py, th, map_xy[ll, 0], map_xy[ll, 1], zh, Hl)
                    _innovation_cov(Hl, P[i], r0, r1, HP, Sm)
                    if lm_type[i, j] == map_type[ll]:
                        dl = mahalanobis2_2(z[i, j, 0] - zh[0], wrap(z[i, j, 1] - zh[1]), Sm[0, 0], Sm[0, 1], Sm[1, 1])
                    else:
                        dl = np.inf
                    if ll == 0 or dl < best:
                        best = dl
                        lid = ll
            range_bearing(px, py, th, map_xy[lid, 0], map_xy[lid, 1], zh, H[k])
            if angle_sigma >= 0:
                sd = landmark_range_sigma(zh[0], height, angle_sigma)
                r0 = sd * sd
            y[k, 0] = z[i, j, 0] - zh[0]
            y[k, 1] = wrap(z[i, j, 1] - zh[1])
            _innovation_cov(H[k], P[i], r0, r1, HP, Sm)
            d2[k] = mahalanobis2_2(y[k, 0], y[k, 1], Sm[0, 0], Sm[0, 1], Sm[1, 1])
            ok[k] = d2[k] < gate
            owner[k], ids[k], r[k, 0], r[k, 1] = i, lid, r0, r1
            seen_n[i] += 1
            if not ok[k]:
                bad_n[i] += 1
            k += 1
    return owner, ids, y, H, r, d2, ok, seen_n, bad_n


@njit(cache=True)
def localizer_update(x, P, owner, y, H, r, ok):
    """Joint update of every robot with its gated landmark detections
    (:func:`estimators.bank.bank_update_grouped` of the ``ok`` ones, then the heading
    wrapped and P symmetrised, as :meth:`SelfLocalizer.update`).

    Returns:
        (x', P', nis, used): new arrays, and the (N,) count of detections used per robot.
    """
    N = x.shape[0]
    m = 0
    for k in range(len(ok)):
        if ok[k]:
            m += 1
    used = np.zeros(N, dtype=np.int64)
    xn = x.copy()
    Pu = P.copy()
    nis = np.zeros(N)
    if m > 0:
        A = np.zeros((N, 4, 4))  # per robot: [[Lam, b], [b', c]] = sum Ha' R^-1 Ha with Ha = [H | y]
        Ha = np.empty((2, 4))
        G = np.empty((4, 2))
        for k in range(len(ok)):
            if not ok[k]:
                continue
            i = owner[k]
            used[i] += 1
            for d in range(2):
                Ha[d, 0], Ha[d, 1], Ha[d, 2], Ha[d, 3] = H[k, d, 0], H[k, d, 1], H[k, d, 2], y[k, d]
            for a in range(4):
                for d in range(2):
                    G[a, d] = Ha[d, a] / r[k, d]
            for a in range(4):
                for b in range(4):
                    A[i, a, b] = A[i, a, b] + fma(G[a, 1], Ha[1, b], G[a, 0] * Ha[0, b])
        Lam = np.empty((3, 3))
        PL = np.empty((3, 3))
        M = np.empty((3, 3))
        KH = np.empty((3, 3))
        IKH = np.empty((3, 3))
        T = np.empty((3, 3))
        T2 = np.empty((3, 3))
        T3 = np.empty((3, 3))
        bv = np.empty(3)
        Pib = np.empty(3)
        Pi, work, rhs, piv = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3, dtype=PIVOT_DTYPE)
        for i in range(N):
            for a in range(3):
                bv[a] = A[i, a, 3]
                for b in range(3):
                    Lam[a, b] = A[i, a, b]
            mm(P[i], Lam, PL)
            for a in range(3):
                for b in range(3):
                    M[a, b] = (1.0 if a == b else 0.0) + PL[a, b]
            solve_into(M, P[i], Pi, work, rhs, piv)  # (P^-1 + Lam)^-1 = (I + P Lam)^-1 P
            mv3(Pi, bv, Pib)
            mm(Pi, Lam, KH)
            for a in range(3):
                for b in range(3):
                    IKH[a, b] = (1.0 if a == b else 0.0) - KH[a, b]
            mm(IKH, P[i], T)
            mm_bt(T, IKH, T2)
            mm(KH, Pi, T3)
            for a in range(3):
                xn[i, a] = x[i, a] + Pib[a]
                for b in range(3):
                    Pu[i, a, b] = T2[a, b] + T3[a, b]
            nis[i] = A[i, 3, 3] - (bv[0] * Pib[0] + bv[1] * Pib[1] + bv[2] * Pib[2])
    Pn = np.empty_like(P)
    for i in range(N):
        xn[i, 2] = wrap(xn[i, 2])
        _symmetrize_into(Pu[i], Pn[i])
    return xn, Pn, nis, used


# ---------------------------------------------------------------------- detections
@njit(cache=True)
def _update_position_into(x, P, z0, z1, R, xo, Po, sym):
    """Joseph-form update of one filter whose first two states are measured directly
    (as :func:`estimators.bank.bank_update_position`; then symmetrised if ``sym``);
    returns the nis."""
    n = x.shape[0]
    y = np.empty(2)
    y[0], y[1] = z0 - x[0], z1 - x[1]
    S00, S01, S10, S11 = P[0, 0] + R[0, 0], P[0, 1] + R[0, 1], P[1, 0] + R[1, 0], P[1, 1] + R[1, 1]
    det = S00 * S11 - S01 * S10
    Si = np.empty((2, 2))
    Si[0, 0], Si[1, 1], Si[0, 1], Si[1, 0] = S11 / det, S00 / det, -S01 / det, -S10 / det
    K = np.empty((n, 2))
    mm(P[:, :2], Si, K)
    Ky = np.empty(n)
    mv2(K, y, Ky)
    IKH = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            IKH[a, b] = (1.0 if a == b else 0.0) - (K[a, b] if b < 2 else 0.0)
    T = np.empty((n, n))
    T2 = np.empty((n, n))
    mm(IKH, P, T)
    mm_bt(T, IKH, T2)
    KR = np.empty((n, 2))
    mm(K, R, KR)
    T3 = np.empty((n, n))
    mm_bt(KR, K, T3)
    for a in range(n):
        xo[a] = x[a] + Ky[a]
        for b in range(n):
            T[a, b] = T2[a, b] + T3[a, b]
    if sym:
        _symmetrize_into(T, Po)
    else:
        Po[:] = T
    t = np.empty(2)
    vm(y, Si, t)
    return 0.0 + t[0] * y[0] + t[1] * y[1]


# ---------------------------------------------------------------------- ball
@njit(cache=True)
def _roll_bank(x, P, active, contact, use_contact, dt, decel, stop_speed, stop2, Q_free, Q_contact, Q_stopped,
               use_spread, spread, cap, half):
    """The ball's motion (:func:`~estimators.models.ball_roll`) for the ``active`` rows of
    ``x`` (N, 4), ``P`` (N, 4, 4) (not modified; inactive rows keep x, P symmetrised).

    P' = sym(F P F' + Q (+ ``spread`` on both position variances when ``use_spread``)),
    Q the stopped, contact (``contact`` (N,) when ``use_contact``) or free process noise;
    then every P' capped at ``cap`` (4,) and every estimate kept on the carpet ``half``
    (2,): beyond its edge it stops there.

    Returns:
        (x', P') new arrays.
    """
    N = x.shape[0]
    xo = np.empty_like(x)
    Po = np.empty_like(P)
    F = np.zeros((4, 4))
    FP = np.empty((4, 4))
    FPF = np.empty((4, 4))
    for i in range(N):
        if not active[i]:
            xo[i] = x[i]
            _symmetrize_into(P[i], Po[i])
            continue
        touched = use_contact and contact[i]
        stopped = ball_roll(x[i], P[i], touched, dt, decel, stop_speed, stop2, F, xo[i])
        Q = Q_stopped if stopped else (Q_contact if touched else Q_free)
        _predict_cov(F, P[i], Q, FP, FPF, Po[i], use_spread, spread)
    _cap_bank(Po, cap)
    for i in range(N):
        for a in range(2):
            if abs(xo[i, a]) > half[a]:
                xo[i, a] = min(max(xo[i, a], -half[a]), half[a])
                xo[i, 2 + a] = 0.0
    return xo, Po


@njit(cache=True)
def ball_predict(x, P, exists, age, kick, use_kick, contact, use_contact, dt, decel, stop_speed, stop2, kick_var,
                 Q_free, Q_contact, Q_stopped, cap, half, max_age, max_var):
    """Prediction of every ball estimate (:meth:`BallTracker.predict`).

    The own kick ``kick`` (N, 2) is added in place to ``x`` (and ``kick_var`` to the
    velocity variances of the kicked ones) when ``use_kick``; ``contact`` (N,) marks
    touched balls when ``use_contact``. ``exists`` and ``age`` (N,) change in place.

    Returns:
        (x', P') new arrays: the rolling/stopped model of the existing estimates
        (:func:`_roll_bank`); estimates older than ``max_age`` or with a position variance
        above ``max_var`` cease to exist.
    """
    N = x.shape[0]
    if use_kick:
        for i in range(N):
            x[i, 2] = x[i, 2] + kick[i, 0]
            x[i, 3] = x[i, 3] + kick[i, 1]
            if kick[i, 0] != 0 or kick[i, 1] != 0:
                P[i, 2, 2] = P[i, 2, 2] + kick_var
                P[i, 3, 3] = P[i, 3, 3] + kick_var
    xo, Po = _roll_bank(x, P, exists, contact, use_contact, dt, decel, stop_speed, stop2, Q_free, Q_contact, Q_stopped,
                        False, 0.0, cap, half)
    for i in range(N):
        age[i] = age[i] + (dt if exists[i] else 0.0)
        vague = max(Po[i, 0, 0], Po[i, 1, 1]) > max_var
        exists[i] = exists[i] and (age[i] <= max_age) and not vague
    return xo, Po


@njit(cache=True)
def ball_propagate(x, P, contact, use_contact, dt, decel, stop_speed, stop2, Q_free, Q_contact, Q_stopped, spread,
                   cap, half):
    """Prediction of ball estimates no camera of the tracker updates (:meth:`BallTracker.propagate`):
    :func:`_roll_bank` of every row of ``x`` (k, 4), ``P`` (k, 4, 4) (not modified), with
    ``spread`` added to both position variances after the process noise; ``contact`` (k,)
    touched ones when ``use_contact`` (contact noise, never stopped).

    Returns:
        (x', P') new arrays.
    """
    return _roll_bank(x, P, np.ones(x.shape[0], dtype=np.bool_), contact, use_contact, dt, decel, stop_speed, stop2,
                      Q_free, Q_contact, Q_stopped, True, spread, cap, half)


@njit(cache=True)
def ball_update(x, P, exists, age, updated, misses, cand, cand_C, cand_t, cand_hits, seen, pts, C, rng_key,
                half, gate, spread, use_expected, expected, max_misses, time, confirm_time, confirm_speed,
                confirm_gate, max_var_confirm, confirm_hits, init_var, max_speed, two):
    """One camera frame of every ball filter (:meth:`BallTracker.update`), state in place.

    Args:
        x, P, exists, age, updated, misses: the filters ((N, 4), (N, 4, 4), (N,) ...).
        cand, cand_C, cand_t, cand_hits: the candidate chains ((N, 2), (N, 2, 2), (N,), (N,)).
        seen, pts, C: (N, K) detections as field points (N, K, 2) with covariances.
        rng_key: (N, K) which detection starts a candidate when there is no track (smallest).
        spread: position variance added to existing balls not updated (unseen motion).
        use_expected, expected: (N,) balls the camera should have seen (misses counted).
        two: 2.0, as a run-time value (see :func:`spow`).

    Returns:
        (N,) normalised innovation squared of the accepted updates (0 elsewhere).
    """
    N, K = seen.shape
    nis = np.zeros(N)
    accept = np.zeros(N, dtype=np.bool_)
    best = np.zeros(N, dtype=np.int64)
    ok = np.zeros((N, K), dtype=np.bool_)
    xo = np.empty(4)
    Po = np.empty((4, 4))
    for i in range(N):
        updated[i] = False
        d2min = np.inf
        for k in range(K):
            ok[i, k] = seen[i, k] and abs(pts[i, k, 0]) <= half[0] and abs(pts[i, k, 1]) <= half[1]
            if ok[i, k]:
                d2 = mahalanobis2_2(pts[i, k, 0] - x[i, 0], pts[i, k, 1] - x[i, 1], P[i, 0, 0] + C[i, k, 0, 0],
                                    P[i, 0, 1] + C[i, k, 0, 1], P[i, 1, 1] + C[i, k, 1, 1])
                if d2 < d2min:
                    d2min = d2
                    best[i] = k
        accept[i] = exists[i] and d2min < gate
        if accept[i]:
            k = best[i]
            nis[i] = _update_position_into(x[i], P[i], pts[i, k, 0], pts[i, k, 1], C[i, k], xo, Po, True)
            x[i] = xo
            P[i] = Po
            age[i] = 0.0
            updated[i] = True
    # end of frame: unseen balls spread; misses of balls that should have been seen
    for i in range(N):
        if spread > 0 and exists[i] and not updated[i]:
            P[i, 0, 0] = P[i, 0, 0] + spread
            P[i, 1, 1] = P[i, 1, 1] + spread
        if use_expected:
            if updated[i]:
                misses[i] = 0
            elif exists[i] and expected[i]:
                misses[i] += 1
            if misses[i] >= max_misses:
                exists[i] = False
                misses[i] = 0
    # detections not explaining the track: candidates for a new (or kicked) ball
    for i in range(N):
        if accept[i]:
            continue
        j = -1
        key = np.inf
        for k in range(K):
            if ok[i, k] and (j < 0 or rng_key[i, k] < key):
                j, key = k, rng_key[i, k]
        if j < 0:
            continue  # nothing seen
        if exists[i]:
            j = best[i]
        c0, c1 = pts[i, j, 0], pts[i, j, 1]
        cC = C[i, j]
        dtc = time - cand_t[i]
        span = min(max(dtc, 0.0), 1e3)
        fresh = dtc <= confirm_time
        w = confirm_speed * (span if fresh else 0.0)
        w2 = w * w
        near = mahalanobis2_2(c0 - cand[i, 0], c1 - cand[i, 1], (cC[0, 0] + cand_C[i, 0, 0]) + w2,
                              (cC[0, 1] + cand_C[i, 0, 1]) + w2 * 0.0, (cC[1, 1] + cand_C[i, 1, 1]) + w2) < confirm_gate
        precise = max(cC[0, 0], cC[1, 1]) <= max_var_confirm
        chain = near and fresh and precise
        cand_hits[i] = cand_hits[i] + 1 if chain else (1 if precise else 0)
        if precise and cand_hits[i] >= confirm_hits:
            # the two detections give position and velocity: v = (p2 - p1) / dt with
            # Cov(v) = (C1 + C2) / dt^2 and Cov(p2, v) = C2 / dt; when that velocity is
            # vaguer than init_speed_sigma the ball starts at rest with that sigma instead
            s = max(time - cand_t[i], 1e-3)
            s2 = spow(s, two)
            Cv00, Cv01 = (cC[0, 0] + cand_C[i, 0, 0]) / s2, (cC[0, 1] + cand_C[i, 0, 1]) / s2
            Cv10, Cv11 = (cC[1, 0] + cand_C[i, 1, 0]) / s2, (cC[1, 1] + cand_C[i, 1, 1]) / s2
            P[i] = 0.0
            P[i, 0, 0], P[i, 0, 1], P[i, 1, 0], P[i, 1, 1] = cC[0, 0], cC[0, 1], cC[1, 0], cC[1, 1]
            v0, v1 = (c0 - cand[i, 0]) / s, (c1 - cand[i, 1]) / s
            if chain and max(Cv00, Cv11) <= init_var and hypot(v0, v1) <= max_speed:
                x[i, 0], x[i, 1], x[i, 2], x[i, 3] = c0, c1, v0, v1
                for a in range(2):
                    for b in range(2):
                        P[i, a, 2 + b] = cC[a, b] / s
                        P[i, 2 + a, b] = cC[a, b] / s
                P[i, 2, 2], P[i, 2, 3], P[i, 3, 2], P[i, 3, 3] = Cv00, Cv01, Cv10, Cv11
            else:
                x[i, 0], x[i, 1], x[i, 2], x[i, 3] = c0, c1, 0.0, 0.0
                P[i, 2, 2], P[i, 2, 3], P[i, 3, 2], P[i, 3, 3] = init_var, 0.0, 0.0, init_var
            exists[i] = True
            age[i] = 0.0
            updated[i] = True
            cand_hits[i] = 0
            cand_t[i] = -np.inf
        else:  # the newest detection becomes (or extends) the candidate
            cand[i, 0], cand[i, 1] = c0, c1
            cand_C[i] = cC
            cand_t[i] = time
    return nis


# ---------------------------------------------------------------------- robot tracks
@njit(cache=True)
def tracks_predict(cov, age, alive, q, cap, dt, max_age):
    """Random-walk prediction of every track (:meth:`TrackBank.predict`), in place:
    variance ``q`` added per axis, covariances whose larger variance passed ``cap``
    shrunk (both axes alike), ``dt`` added to the ages and tracks older than ``max_age``
    dropped."""
    N, K = age.shape
    for i in range(N):
        for k in range(K):
            c = cov[i, k]
            c[0, 0] = c[0, 0] + q
            c[1, 1] = c[1, 1] + q
            big = max(c[0, 0], c[1, 1])
            if big > cap:
                f = math.sqrt(min(1.0, cap / big))
                for a in range(2):
                    for b in range(2):
                        c[a, b] = c[a, b] * f
            age[i, k] = age[i, k] + dt
            alive[i, k] = alive[i, k] and age[i, k] <= max_age


@njit(cache=True)
def tracks_gate(alive, mean, cov, team, ident, seen, pts, C, teams, idents, gate):
    """Gated candidate pairs of live tracks and detections of the same observer
    (:meth:`TrackBank._associate` before the assignment).

    Returns:
        (observer, track slot, detection slot, d2, shared): every pair whose Mahalanobis
        distance^2 passes ``gate`` and whose team colours and identities agree (unknown
        agrees with anything), in (observer, track, detection) order, and whether its
        track or its detection has another gated pair (a conflict to assign).
    """
    N, K = alive.shape
    S = seen.shape[1]
    m = N * K * S  # room for every pair
    oi = np.empty(m, dtype=np.int64)
    ki = np.empty(m, dtype=np.int64)
    sj = np.empty(m, dtype=np.int64)
    d2 = np.empty(m)
    n = 0
    for i in range(N):
        for k in range(K):
            if not alive[i, k]:
                continue
            tt, ti = team[i, k], ident[i, k]
            for j in range(S):
                if not seen[i, j]:
                    continue
                c = cov[i, k]
                dC = C[i, j]
                d = mahalanobis2_2(pts[i, j, 0] - mean[i, k, 0], pts[i, j, 1] - mean[i, k, 1], c[0, 0] + dC[0, 0],
                                   c[0, 1] + dC[0, 1], c[1, 1] + dC[1, 1])
                dt_, di = teams[i, j], idents[i, j]
                if d < gate and (tt == 0 or dt_ == 0 or tt == dt_) and (ti < 0 or di < 0 or ti == di):
                    oi[n], ki[n], sj[n], d2[n] = i, k, j, d
                    n += 1
    tcount = np.zeros((N, K), dtype=np.int64)
    dcount = np.zeros((N, S), dtype=np.int64)
    for p in range(n):
        tcount[oi[p], ki[p]] += 1
        dcount[oi[p], sj[p]] += 1
    shared = np.empty(n, dtype=np.bool_)
    for p in range(n):
        shared[p] = tcount[oi[p], ki[p]] > 1 or dcount[oi[p], sj[p]] > 1
    return oi[:n].copy(), ki[:n].copy(), sj[:n].copy(), d2[:n].copy(), shared


@njit(cache=True)
def tracks_update(alive, mean, cov, team, ident, age, hits, misses, confirmed, frame_updated, frame_visible,
                  last_known, oi, sj, tk, seen, pts, C, teams, idents, visible, frame_end, confirm_window,
                  max_misses, confirm_hits, named_at_birth):
    """Update of every observer's tracks with its assigned detections, then (at the end
    of a frame) M-of-N confirmation and misses, and new tentative tracks from the
    unassigned detections (:meth:`TrackBank.update` but the teammate naming). In place.

    Args:
        oi, sj, tk: (M,) assigned (observer, detection slot, track slot) pairs.
        named_at_birth: whether a new track is confirmed at once (``confirm_hits <= 1``).

    Returns:
        newly: (N, K) tracks confirmed in this frame (to be named by the caller), and
        whether any of them is an anonymous own-team track (the caller names those and
        then records the last known positions again).
    """
    N, K = alive.shape
    S = seen.shape[1]
    xo = np.empty(2)
    Po = np.empty((2, 2))
    unassigned = seen.copy()
    for p in range(len(oi)):
        i, j, k = oi[p], sj[p], tk[p]
        _update_position_into(mean[i, k], cov[i, k], pts[i, j, 0], pts[i, j, 1], C[i, j], xo, Po, False)
        mean[i, k] = xo
        cov[i, k] = Po
        age[i, k] = 0.0
        # a track takes the team colour / name of its first detection that has one
        if team[i, k] == 0:
            team[i, k] = teams[i, j]
        if ident[i, k] < 0:
            ident[i, k] = idents[i, j]
        frame_updated[i, k] = True
        unassigned[i, j] = False
    newly = np.zeros((N, K), dtype=np.bool_)
    for i in range(N):
        for k in range(K):
            frame_visible[i, k] = frame_visible[i, k] or visible[i, k]
    if frame_end:
        window = (1 << confirm_window) - 1
        for i in range(N):
            for k in range(K):
                u = frame_updated[i, k]
                if alive[i, k]:
                    hits[i, k] = ((hits[i, k] << 1) | (1 if u else 0)) & window
                else:
                    hits[i, k] = 0
                if u:
                    misses[i, k] = 0
                elif alive[i, k] and frame_visible[i, k]:
                    misses[i, k] += 1
                alive[i, k] = alive[i, k] and misses[i, k] < max_misses
                h, count = hits[i, k], 0
                while h:
                    count += h & 1
                    h >>= 1
                newly[i, k] = alive[i, k] and not confirmed[i, k] and count >= confirm_hits
                confirmed[i, k] = confirmed[i, k] or newly[i, k]
                frame_updated[i, k] = False
                frame_visible[i, k] = False
    # new tentative tracks in the free slots (lowest first), detections in slot order
    for i in range(N):
        k = 0
        for j in range(S):
            if not unassigned[i, j]:
                continue
            while k < K and alive[i, k]:
                k += 1
            if k == K:
                break
            alive[i, k] = True
            mean[i, k, 0], mean[i, k, 1] = pts[i, j, 0], pts[i, j, 1]
            cov[i, k] = C[i, j]
            team[i, k], ident[i, k] = teams[i, j], idents[i, j]
            age[i, k] = 0.0
            hits[i, k] = 1
            misses[i, k] = 0
            confirmed[i, k] = idents[i, j] >= 0 or named_at_birth  # a named robot needs no confirmation
            newly[i, k] = False
    anonymous_mates = False
    if frame_end:
        for i in range(N):
            for k in range(K):
                confirmed[i, k] = confirmed[i, k] and alive[i, k]
                if newly[i, k] and team[i, k] > 0 and ident[i, k] < 0:
                    anonymous_mates = True
        _record_last_known(alive, confirmed, ident, mean, last_known)
    return newly, anonymous_mates


@njit(cache=True)
def _record_last_known(alive, confirmed, ident, mean, last_known):
    N, K = alive.shape
    for i in range(N):
        for k in range(K):
            if alive[i, k] and confirmed[i, k] and ident[i, k] >= 0:
                last_known[i, ident[i, k], 0] = mean[i, k, 0]
                last_known[i, ident[i, k], 1] = mean[i, k, 1]


@njit(cache=True)
def record_last_known(alive, confirmed, ident, mean, last_known):
    """last_known[i, ident] = mean of every confirmed, named live track (in place)."""
    _record_last_known(alive, confirmed, ident, mean, last_known)


@njit(cache=True)
def tracks_visible(mean, poses, heads, half_fov, max_range):
    """(N, K) whether each track lies well inside its observer's camera cone
    (|bearing| < ``half_fov``) and range (< ``max_range``) (:meth:`TrackBank.visible`)."""
    N, K = mean.shape[0], mean.shape[1]
    out = np.empty((N, K), dtype=np.bool_)
    for i in range(N):
        for k in range(K):
            dx, dy = mean[i, k, 0] - poses[i, 0], mean[i, k, 1] - poses[i, 1]
            r = hypot(dx, dy)
            b = wrap(math.atan2(dy, dx) - poses[i, 2] - heads[i])
            out[i, k] = abs(b) < half_fov and r < max_range
    return out


# ---------------------------------------------------------------------- EKF wrapper helpers
@njit(cache=True)
def ball_contact(ball_x, poses, mean, cov, alive, reach):
    """(N,) whether a robot is within ``reach`` of each observer's ball estimate: the
    observer itself, or a live track within reach plus two sigma (in :func:`~estimators.stages.ball_motion`)."""
    N, K = alive.shape
    out = np.empty(N, dtype=np.bool_)
    for i in range(N):
        bx, by = ball_x[i, 0], ball_x[i, 1]
        hit = hypot(bx - poses[i, 0], by - poses[i, 1]) < reach
        for k in range(K):
            if hit:
                break
            if alive[i, k]:
                d = hypot(mean[i, k, 0] - bx, mean[i, k, 1] - by)
                hit = d < reach + 2 * math.sqrt(max(cov[i, k, 0, 0], cov[i, k, 1, 1]))
        out[i] = hit
    return out


@njit(cache=True)
def ball_expected(ball_x, ball_P, poses, heads, mean, alive, max_off, max_range, min_range):
    """(N,) whether each ball estimate lies well inside its observer's view (bearing off
    the camera axis below ``max_off``, range between ``min_range`` and ``max_range``,
    position sigma below 0.5 m) with no live track in front of it (within 0.35 m of the
    line of sight) (in :func:`~estimators.stages.ball_camera`)."""
    N, K = alive.shape
    out = np.empty(N, dtype=np.bool_)
    for i in range(N):
        d0, d1 = ball_x[i, 0] - poses[i, 0], ball_x[i, 1] - poses[i, 1]
        r = hypot(d0, d1)
        off = abs(wrap(math.atan2(d1, d0) - poses[i, 2] - heads[i]))
        sig = math.sqrt(max(ball_P[i, 0, 0], ball_P[i, 1, 1]))
        inside = off < max_off and r < max_range and r > min_range and sig < 0.5
        rr = max(r, 1e-9)
        hidden = False
        for k in range(K):
            if alive[i, k]:
                v0, v1 = mean[i, k, 0] - poses[i, 0], mean[i, k, 1] - poses[i, 1]
                along = (v0 * d0 + v1 * d1) / rr
                perp = abs(v0 * d1 - v1 * d0) / rr
                if along > 0 and along < rr and perp < 0.35:
                    hidden = True
        out[i] = inside and not hidden
    return out


@njit(cache=True)
def report_misses(rep_ok, rep_ball, rep_P, cols, own_x, own_P, updated, exists, miss, poses, heads, mean, alive, max_off,
                  max_range, min_range, gate, max_misses):
    """"Should have seen it" for the teammates' reported balls (``FusedEKFBelief._report_misses``),
    one camera frame: for the k-th teammate ``cols[:, k]`` of every receiver at once (a
    column none of whose reports holds a ball is skipped), a reported ball the receiver's
    camera should show (:func:`ball_expected`) but that no own detection explained this
    frame (its ball updated, existing and within ``gate`` of the report) adds a miss; one
    explained resets them. ``miss`` (N, N) int64 is updated in place.

    Args:
        rep_ok, rep_ball, rep_P: (N, N), (N, N, 4), (N, N, 4, 4) the reported balls.
        cols: (N, W) int64 each receiver's teammates (padded with itself).
        own_x, own_P, updated, exists: the receivers' own balls.
        poses, heads, mean, alive, max_off, max_range, min_range: see :func:`ball_expected`.

    Returns:
        (N, W) bool: the reports missed ``max_misses`` frames in a row.
    """
    N, W = cols.shape
    gone = np.zeros((N, W), dtype=np.bool_)
    x, P = np.empty((N, 4)), np.empty((N, 4, 4))
    for k in range(W):
        any_ok = False
        for i in range(N):
            any_ok = any_ok or rep_ok[i, cols[i, k]]
            x[i], P[i] = rep_ball[i, cols[i, k]], rep_P[i, cols[i, k]]
        if not any_ok:
            continue
        expected = ball_expected(x, P, poses, heads, mean, alive, max_off, max_range, min_range)
        for i in range(N):
            j = cols[i, k]
            seen = updated[i] and exists[i] and mahalanobis2_2(
                own_x[i, 0] - x[i, 0], own_x[i, 1] - x[i, 1], own_P[i, 0, 0] + P[i, 0, 0], own_P[i, 0, 1] + P[i, 0, 1],
                own_P[i, 1, 1] + P[i, 1, 1]) <= gate
            miss[i, j] = 0 if seen else miss[i, j] + (1 if rep_ok[i, j] and expected[i] else 0)
            gone[i, k] = miss[i, j] >= max_misses
    return gone


@njit(cache=True)
def drop_missed(rep_ok, rep_ball, rep_P, rep_seen, cols, own_x, own_P, updated, exists, miss, poses, heads, mean, alive,
                floats, max_misses):
    """:func:`report_misses`, then the reports missed ``max_misses`` frames in a row dropped
    in place (``rep_ok`` False, their misses 0) (``FusedEKFBelief._report_misses``).

    Args:
        rep_seen: (N, N) s, the time of each reported ball's sighting.
        floats: (6,) max_off, max_range, min_range, gate (:func:`report_misses`), now and
            evidence_age (s).
        the others: as :func:`report_misses`.

    Returns:
        (G, 3) int64: receiver, teammate, and 1 where the dropped report held a sighting at
        most ``evidence_age`` old (else 0), teammate column by column (``cols``), each
        column's receivers ascending.
    """
    N, W = cols.shape
    gone = report_misses(rep_ok, rep_ball, rep_P, cols, own_x, own_P, updated, exists, miss, poses, heads, mean, alive,
                         floats[0], floats[1], floats[2], floats[3], max_misses)
    g = 0
    for i in range(N):
        for k in range(W):
            g += gone[i, k]
    out = np.empty((g, 3), dtype=np.int64)
    g = 0
    for k in range(W):
        for i in range(N):
            if gone[i, k]:
                j = cols[i, k]
                out[g, 0], out[g, 1], out[g, 2] = i, j, 1 if floats[4] - rep_seen[i, j] <= floats[5] else 0
                rep_ok[i, j] = False
                miss[i, j] = 0
                g += 1
    return out


# ---------------------------------------------------------------------- mean baseline
@njit(cache=True)
def mean_fusion(team_signs, own_xy, b_owner, b_pts, b_C, r_owner, r_pts, r_C, r_team, r_ident, radius):
    """The averaging baseline's pooling of one step (``MeanFusionBelief``), both teams.

    Args:
        team_signs: (N,) +1 / -1 team of each robot.
        own_xy: (N, 2) each robot's own position estimate.
        b_owner, b_pts, b_C: (B,) observer, (B, 2) field point and (B, 2, 2) covariance of
            every ball detection (observer-major order).
        r_owner, r_pts, r_C, r_team, r_ident: the same for robot detections, with the
            detected robot's absolute team (+1 / -1 / 0) and identity (or -1).
        radius: cluster radius (m).

    Returns:
        ball_ok (N,), ball_mean (N, 4), ball_cov (N, 4, 4): each robot's team ball (the
        mean of the team's detections; covariance their mean over their number; the
        velocity unknown: mean 0, infinite variance);
        g_mean (G, 2), g_cov (G, 2, 2): the robot clusters of both teams (greedy, in pool
        order; a named robot only joins its own name or an anonymous cluster);
        row_owner, row_group, row_kind, row_ident (M,): for each robot, in order, its
        team's clusters that are not itself: kind 1 an opponent, 2 a named teammate
        (``row_ident``), 3 an anonymous teammate.
    """
    N = team_signs.shape[0]
    R = r_owner.shape[0]
    ball_ok = np.zeros(N, dtype=np.bool_)
    ball_mean = np.zeros((N, 4))
    ball_cov = np.zeros((N, 4, 4))
    g_sum = np.zeros((R, 2))
    g_csum = np.zeros((R, 2, 2))
    g_n = np.zeros(R, dtype=np.int64)
    g_teams = np.zeros(R, dtype=np.int64)
    g_named = np.full(R, -1, dtype=np.int64)
    g_team = np.zeros(R, dtype=np.int64)
    G = 0
    for t in (1, -1):
        # the team ball
        m = 0
        s0 = s1 = 0.0
        c = np.zeros((2, 2))
        for b in range(b_owner.shape[0]):
            if team_signs[b_owner[b]] == t:
                if m == 0:
                    s0, s1 = b_pts[b, 0], b_pts[b, 1]
                    c[:] = b_C[b]
                else:
                    s0, s1 = s0 + b_pts[b, 0], s1 + b_pts[b, 1]
                    for u in range(2):
                        for v in range(2):
                            c[u, v] = c[u, v] + b_C[b, u, v]
                m += 1
        # robot clusters of the team
        first = G
        for q in range(R):
            if team_signs[r_owner[q]] != t:
                continue
            ident = r_ident[q]
            p0, p1 = r_pts[q, 0], r_pts[q, 1]
            g = -1
            for h in range(first, G):
                if ident >= 0 and g_named[h] == ident:
                    g = h
                    break
                if (ident < 0 or g_named[h] < 0) and hypot(g_sum[h, 0] / g_n[h] - p0, g_sum[h, 1] / g_n[h] - p1) < radius:
                    g = h
                    break
            if g < 0:
                g = G
                G += 1
                g_sum[g, 0], g_sum[g, 1] = p0, p1
                g_csum[g] = r_C[q]
                g_team[g] = t
            else:
                g_sum[g, 0], g_sum[g, 1] = g_sum[g, 0] + p0, g_sum[g, 1] + p1
                for u in range(2):
                    for v in range(2):
                        g_csum[g, u, v] = g_csum[g, u, v] + r_C[q, u, v]
            g_n[g] += 1
            g_teams[g] += r_team[q]
            if ident >= 0:
                g_named[g] = ident
        for me in range(N):
            if team_signs[me] != t or m == 0:
                continue
            ball_ok[me] = True
            ball_mean[me, 0], ball_mean[me, 1] = s0 / m, s1 / m
            for u in range(2):
                for v in range(2):
                    ball_cov[me, u, v] = c[u, v] / m / m
            ball_cov[me, 2, 2] = ball_cov[me, 3, 3] = np.inf  # velocity is not estimated: unknown, no information
    g_mean = np.empty((G, 2))
    g_cov = np.empty((G, 2, 2))
    for g in range(G):
        g_mean[g, 0], g_mean[g, 1] = g_sum[g, 0] / g_n[g], g_sum[g, 1] / g_n[g]
        for u in range(2):
            for v in range(2):
                g_cov[g, u, v] = g_csum[g, u, v] / g_n[g] / g_n[g]
    row_owner = np.empty(N * G, dtype=np.int64)
    row_group = np.empty(N * G, dtype=np.int64)
    row_kind = np.empty(N * G, dtype=np.int64)
    row_ident = np.empty(N * G, dtype=np.int64)
    M = 0
    for me in range(N):
        t = team_signs[me]
        for g in range(G):
            if g_team[g] != t or g_named[g] == me:
                continue  # another team's cluster, or a teammate's view of the robot itself
            named = g_named[g] >= 0
            side = 1 if g_teams[g] > 0 else (-1 if g_teams[g] < 0 else 0)
            mine = side == t or (side == 0 and named and team_signs[g_named[g]] == t)
            if mine and not named and hypot(g_mean[g, 0] - own_xy[me, 0], g_mean[g, 1] - own_xy[me, 1]) < radius:
                continue  # an anonymous view of the robot itself
            row_owner[M], row_group[M], row_ident[M] = me, g, g_named[g]
            row_kind[M] = 1 if not mine else (2 if named else 3)
            M += 1
    return (ball_ok, ball_mean, ball_cov, g_mean, g_cov, row_owner[:M].copy(), row_group[:M].copy(), row_kind[:M].copy(),
            row_ident[:M].copy())


# ---------------------------------------------------------------------- percepts
@njit(cache=True)
def _section_into(obs, header, width, start, floor0, floor1, seen, z, var):
    """Fill seen (N, S), z (N, S, 2) and var (N, S, 2) (floored) of one observation
    section (slots ``start`` .. ``start + S``)."""
    for i in range(obs.shape[0]):
        for k in range(seen.shape[1]):
            col = header + (start + k) * width
            seen[i, k] = obs[i, col + C.SEEN] > 0.5
            z[i, k, 0], z[i, k, 1] = obs[i, col + C.RANGE], obs[i, col + C.BEARING]
            var[i, k, 0], var[i, k, 1] = max(obs[i, col + C.VAR_RANGE], floor0), max(obs[i, col + C.VAR_BEARING], floor1)


@njit(cache=True)
def camera_percepts_into(obs, header, width, starts, floor0, floor1, odo, head, b_seen, b_z, b_var, r_seen, r_z, r_var,
                         team, ident, l_seen, l_z, l_var, lm_id, lm_type):
    """Every section of the camera observations ``obs`` (N, size) decoded at once into
    the given C-contiguous arrays (:func:`estimators.percepts.read_percepts`; the slot
    counts are their second dimensions): odometry (N, 3) and head yaw (N,) (header
    columns 1 to 4); the ball's seen, z, var; the robots' seen, z, var, team code and
    agent index (ident code - 1); the landmarks' seen, z, var, id and type (codes - 1).
    Codes are rounded to the nearest integer."""
    for i in range(obs.shape[0]):
        odo[i, 0], odo[i, 1], odo[i, 2], head[i] = obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4]
    _section_into(obs, header, width, starts[0], floor0, floor1, b_seen, b_z, b_var)
    _section_into(obs, header, width, starts[1], floor0, floor1, r_seen, r_z, r_var)
    _section_into(obs, header, width, starts[2], floor0, floor1, l_seen, l_z, l_var)
    for i in range(obs.shape[0]):
        for k in range(team.shape[1]):
            col = header + (starts[1] + k) * width
            team[i, k] = np.int64(np.rint(obs[i, col + C.TEAM]))
            ident[i, k] = np.int64(np.rint(obs[i, col + C.TEAM + 1])) - 1
        for k in range(lm_id.shape[1]):
            col = header + (starts[2] + k) * width
            lm_id[i, k] = np.int64(np.rint(obs[i, col + C.TEAM + 1])) - 1
            lm_type[i, k] = np.int64(np.rint(obs[i, col + C.TEAM + 2])) - 1


# ---------------------------------------------------------------------- fused estimator
@njit(cache=True)
def _max_nan(a, b):
    """np.maximum of two floats (NaN propagates)."""
    return a if (a >= b or a != a) else b


@njit(cache=True)
def extra_opponents(src, mean, cov, age, t_ref, time, walk, two, max_var, poses, rep_pose, known, owner, team,
                    track_mean, track_cov, gate):
    """The teammates' merged reported opponents that each receiver adds to its picture
    (``FusedEKFBelief._extra_opponents``, every receiver at once).

    Each receiver's merged set (made at ``t_ref``) is propagated to ``time`` as a random
    walk (``estimators.fusion.random_walk_position``: variance ``(walk * span) ** 2``, a
    scalar power, added to the diagonal); a robot is kept when it is still precise (both
    position variances <= ``max_var``), stands at least 0.5 m from the receiver and from
    every teammate it holds a report of, and no own opponent track (team <= 0) of the
    receiver explains it (Mahalanobis distance on the summed covariances <= ``gate``).

    Args:
        src: (k,) int64 receiver of each merged robot, ascending.
        mean, cov, age: (k, 2) m, (k, 2, 2) m^2, (k,) s: the merged sets at ``t_ref``.
        t_ref: (N,) s, the time of each receiver's merged set.
        time, walk, two, max_var: s, m/s, 2.0 as a run-time value (:func:`spow`), m^2.
        poses: (N, 3) the receivers' own poses; rep_pose (N, N, 3) their teammates' reported
            poses, ``known`` (N, N) where a teammate's report is held.
        owner, team, track_mean, track_cov: (M,) int64, (M,) int64, (M, 2), (M, 2, 2) the
            receivers' own robot estimates (their local picture).
        gate: chi-square bound (2 dof).

    Returns:
        (keep (k,) bool, cov (k, 2, 2) at ``time``, age (k,) at ``time``).
    """
    k = len(src)
    N = len(t_ref)
    keep = np.zeros(k, dtype=np.bool_)
    C = np.empty((k, 2, 2))
    ages = np.empty(k)
    for m in range(k):
        i = src[m]
        span = time - t_ref[i]
        var = spow(walk * span, two)
        zero = var * 0.0
        c00, c01 = cov[m, 0, 0] + var, cov[m, 0, 1] + zero
        c10, c11 = cov[m, 1, 0] + zero, cov[m, 1, 1] + var
        C[m, 0, 0], C[m, 0, 1], C[m, 1, 0], C[m, 1, 1] = c00, c01, c10, c11
        ages[m] = age[m] + span
        if not _max_nan(c00, c11) <= max_var:
            continue
        x0, x1 = mean[m, 0], mean[m, 1]
        ok = hypot(x0 - poses[i, 0], x1 - poses[i, 1]) >= 0.5
        for j in range(N):
            if ok and known[i, j]:
                ok = hypot(x0 - rep_pose[i, j, 0], x1 - rep_pose[i, j, 1]) >= 0.5
        for t in range(len(owner)):
            if not ok:
                break
            if owner[t] == i and team[t] <= 0:
                ok = not (mahalanobis2_2(x0 - track_mean[t, 0], x1 - track_mean[t, 1], c00 + track_cov[t, 0, 0],
                                         c01 + track_cov[t, 0, 1], c11 + track_cov[t, 1, 1]) <= gate)
        keep[m] = ok
    return keep, C, ages


@njit(cache=True)
def _pairwise_sum(a):
    """numpy's sum of a contiguous float row (its pairwise summation: 8 accumulators from
    8 elements on, halves above 128), without the initial 0.0 numpy's reduction adds."""
    n = len(a)
    if n < 8:
        res = 0.0
        for v in a:
            res += v
        return res
    if n <= 128:
        r = a[:8].copy()
        i = 8
        while i < n - n % 8:
            for j in range(8):
                r[j] += a[i + j]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += a[i]
            i += 1
        return res
    h = n // 2
    h -= h % 8
    return _pairwise_sum(a[:h]) + _pairwise_sum(a[h:])


@njit(cache=True)
def _mv4(A, v, out):
    """out = A @ v for (4, 4) A: numpy's order for stacked 4 x 4 by 4 x 1 products,
    (a0 v0 + a2 v2) + (a1 v1 + a3 v3), no fma."""
    for r in range(4):
        out[r] = (A[r, 0] * v[0] + A[r, 2] * v[2]) + (A[r, 1] * v[1] + A[r, 3] * v[3])


@njit(cache=True)
def _ball_information(x, P, use, eye4):
    """(N, S, 4, 4) inverses of the used sources' covariances (the identity elsewhere; an
    inverse is ``np.linalg.solve(P, I)``, LAPACK's gesv as ``np.linalg.inv`` calls it) and
    (N, S, 4) the information vectors P^-1 x."""
    N, S = use.shape
    Pinv = np.empty((N, S, 4, 4))
    info = np.empty((N, S, 4))
    work, ipiv = np.empty((4, 4)), np.empty(4, dtype=PIVOT_DTYPE)
    for n in range(N):
        for s in range(S):
            if use[n, s]:
                inverse_into(P[n, s], Pinv[n, s], work, ipiv)
            else:
                Pinv[n, s] = eye4
            _mv4(Pinv[n, s], x[n, s], info[n, s])
    return Pinv, info


@njit(cache=True)
def _leave_one_out_into(x, P, Pinv, info, fresh, eye4):
    """(N, S) NIS of each source's position against the information sum of the other fresh
    sources of its row, NaN where there is none (``estimators.fusion.leave_one_out_nis``)."""
    N, S = fresh.shape
    out = np.full((N, S), np.nan)
    Yall, yall = np.empty((4, 4)), np.empty(4)
    Y, yv, xo = np.empty((4, 4)), np.empty(4), np.empty(4)
    Po_rest, xo_rest = np.empty((4, 4)), np.empty(4)
    Pw, work, ipiv = np.empty((4, 4)), np.empty((4, 4)), np.empty(4, dtype=PIVOT_DTYPE)
    for n in range(N):
        Yall[:] = 0.0
        yall[:] = 0.0
        count = 0
        rest = False  # Po_rest, xo_rest hold row n's solve for the sources that are not fresh
        for s in range(S):  # einsum's order: a sum over the sources from 0.0
            f = 1.0 if fresh[n, s] else 0.0
            count += 1 if fresh[n, s] else 0
            for a in range(4):
                for b in range(4):
                    Yall[a, b] = Yall[a, b] + f * Pinv[n, s, a, b]
                yall[a] = yall[a] + f * info[n, s, a]
        for s in range(S):
            if count - (1 if fresh[n, s] else 0) <= 0:
                continue
            if fresh[n, s] or not rest:
                for a in range(4):
                    for b in range(4):
                        Y[a, b] = Yall[a, b] - (Pinv[n, s, a, b] if fresh[n, s] else 0.0)
                    yv[a] = yall[a] - (info[n, s, a] if fresh[n, s] else 0.0)
                inverse_into(Y, Pw, work, ipiv)
                Po = Pw
                _mv4(Po, yv, xo)
                if not fresh[n, s]:  # every source of the row that is not fresh has this same Y and y
                    Po_rest[:] = Po
                    xo_rest[:] = xo
                    rest = True
            else:
                Po = Po_rest
                xo[:] = xo_rest
            out[n, s] = mahalanobis2_2(x[n, s, 0] - xo[0], x[n, s, 1] - xo[1], P[n, s, 0, 0] + Po[0, 0],
                                       P[n, s, 0, 1] + Po[0, 1], P[n, s, 1, 1] + Po[1, 1])
    return out


@njit(cache=True)
def ball_loo_nis(x, P, fresh):
    """(N, S) NIS of each source's position against the information sum of the other
    ``fresh`` sources of its row, NaN where there is none: x (N, S, 4), P (N, S, 4, 4),
    fresh (N, S) bool (:func:`estimators.fusion.leave_one_out_nis`)."""
    eye4 = np.eye(4)
    Pinv, info = _ball_information(x, P, fresh, eye4)
    return _leave_one_out_into(x, P, Pinv, info, fresh, eye4)


@njit(cache=True)
def fuse_ball(x, P, age, ok, prefer, fresh_age, gate):
    """The team ball of N receivers from S sources each (:func:`estimators.fusion.fuse_ball_sources`,
    which documents the rule), in numpy's order of operations.

    Args:
        x, P: (N, S, 4), (N, S, 4, 4) the sources' estimates at the receiving time.
        age: (N, S) s since each source's sighting; ok, prefer: (N, S) bool.
        fresh_age: s; gate: chi-square bound (2 dof).

    Returns:
        (x (N, 4), P (N, 4, 4), age (N,), exists (N,), used (N, S)).
    """
    N, S = ok.shape
    eye4 = np.eye(4)
    big = np.finfo(np.float64).max
    Pinv, info = _ball_information(x, P, ok, eye4)
    fresh = ok & (age <= fresh_age)
    loo = _leave_one_out_into(x, P, Pinv, info, fresh, eye4)
    x_f, P_f = np.empty((N, 4)), np.empty((N, 4, 4))
    age_f, exists, used = np.empty(N), np.zeros(N, dtype=np.bool_), np.zeros((N, S), dtype=np.bool_)
    tr, w = np.empty(S), np.empty(S)
    Y, y = np.empty((4, 4)), np.empty(4)
    Pi, work, ipiv = np.empty((4, 4)), np.empty((4, 4)), np.empty(4, dtype=PIVOT_DTYPE)
    for n in range(N):
        # drop the most inconsistent fresh source where it fails the gate (of two equal ones, not the preferred)
        best, worst = -np.inf, 0
        for s in range(S):
            v = -np.inf
            if fresh[n, s]:
                v = loo[n, s]
                v = -np.inf if v != v else (big if v == np.inf else (-big if v == -np.inf else v))  # nan_to_num
                v = v * (1.0 - 1e-6 * (1.0 if prefer[n, s] else 0.0))
            if s == 0 or v > best:
                best, worst = v, s
        if best > gate:
            fresh[n, worst] = False
        # stale rows: covariance intersection of the sources consistent with the most precise one
        anchor = 0
        for s in range(S):
            tr[s] = P[n, s, 0, 0] + P[n, s, 1, 1] if ok[n, s] else np.inf
            if tr[s] < tr[anchor]:
                anchor = s
        for s in range(S):
            consistent = ok[n, s] and mahalanobis2_2(
                x[n, s, 0] - x[n, anchor, 0], x[n, s, 1] - x[n, anchor, 1], P[n, s, 0, 0] + P[n, anchor, 0, 0],
                P[n, s, 0, 1] + P[n, anchor, 0, 1], P[n, s, 1, 1] + P[n, anchor, 1, 1]) <= gate
            w[s] = 1.0 / tr[s] if consistent else 0.0
        total = max(0.0 + _pairwise_sum(w), 1e-300)
        has_fresh = False
        for s in range(S):
            has_fresh = has_fresh or fresh[n, s]
        for s in range(S):
            w[s] = (1.0 if fresh[n, s] else 0.0) if has_fresh else w[s] / total
            used[n, s] = w[s] > 0
            exists[n] = exists[n] or used[n, s]
        Y[:] = 0.0
        y[:] = 0.0
        age_f[n] = np.inf
        for s in range(S):  # P^-1 = sum w_s P_s^-1, y = sum w_s P_s^-1 x_s (einsum's order)
            for a in range(4):
                for b in range(4):
                    Y[a, b] = Y[a, b] + w[s] * Pinv[n, s, a, b]
                y[a] = y[a] + w[s] * info[n, s, a]
            if used[n, s]:
                age_f[n] = min(age_f[n], age[n, s])
        pad = 0.0 if exists[n] else 1.0
        for a in range(4):
            for b in range(4):
                Y[a, b] = Y[a, b] + (pad if a == b else 0.0)
        inverse_into(Y, Pi, work, ipiv)
        for a in range(4):
            for b in range(4):
                P_f[n, a, b] = 0.5 * (Pi[a, b] + Pi[b, a])
        _mv4(P_f[n], y, x_f[n])
        if not exists[n]:
            age_f[n] = 0.0
    return x_f, P_f, age_f, exists, used


@njit(cache=True)
def team_picture(reported, rep_pose, rep_pose_cov, rep_time, time, walk, max_var, names_reliable, owner, team, ident,
                 mean, cov, age, ex_src, ex_mean, ex_cov, ex_age):
    """The other robots of every receiver's team picture (``FusedEKFBelief._picture``).

    Teammates' reported poses are propagated to ``time`` as a random walk (variance
    ``(walk * age) ** 2`` added to the diagonal); a report replaces the receiver's own
    named track of that teammate when it is still precise (both variances <= ``max_var``)
    and, with ``names_reliable``, more precise (smaller trace) than that track.

    Args:
        reported: (N, N) bool the usable teammates' reports held.
        rep_pose, rep_pose_cov, rep_time: (N, N, 3), (N, N, 3, 3), (N, N) those reports.
        time, walk, max_var: s, m/s, m^2; names_reliable: bool.
        owner, team, ident, mean, cov, age: the receivers' own robot estimates (M,) ...,
            owner ascending.
        ex_src, ex_mean, ex_cov, ex_age: the teammates' reported opponents each receiver
            adds (:func:`extra_opponents`), ex_src ascending.

    Returns:
        (owner, team, ident, mean, cov, age) of the picture, owner ascending; per owner
        its own estimates kept, then the reports by teammate, then the reported opponents.
    """
    N = reported.shape[0]
    C = np.empty((N, N, 2, 2))
    rage = np.empty((N, N))
    rep = np.zeros((N, N), dtype=np.bool_)
    for i in range(N):
        for j in range(N):
            a = time - rep_time[i, j]
            v = walk * a
            var = v * v
            zero = var * 0.0
            C[i, j, 0, 0], C[i, j, 0, 1] = rep_pose_cov[i, j, 0, 0] + var, rep_pose_cov[i, j, 0, 1] + zero
            C[i, j, 1, 0], C[i, j, 1, 1] = rep_pose_cov[i, j, 1, 0] + zero, rep_pose_cov[i, j, 1, 1] + var
            rage[i, j] = a
            rep[i, j] = reported[i, j] and _max_nan(C[i, j, 0, 0], C[i, j, 1, 1]) <= max_var
    M = len(owner)
    if names_reliable:  # a named own track more precise than the report replaces it
        tr_own = np.full((N, N), np.inf)
        for t in range(M):
            if team[t] > 0 and ident[t] >= 0:
                tr_own[owner[t], ident[t]] = cov[t, 0, 0] + cov[t, 1, 1]
        for i in range(N):
            for j in range(N):
                rep[i, j] = rep[i, j] and C[i, j, 0, 0] + C[i, j, 1, 1] < tr_own[i, j]
    keep = np.empty(M, dtype=np.bool_)
    total = len(ex_src)
    for t in range(M):
        keep[t] = team[t] <= 0 or not rep[owner[t], max(ident[t], 0)]
        total += 1 if keep[t] else 0
    for i in range(N):
        for j in range(N):
            total += 1 if rep[i, j] else 0
    o_owner, o_team, o_ident = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    o_mean, o_cov, o_age = np.empty((total, 2)), np.empty((total, 2, 2)), np.empty(total)
    n, t, e = 0, 0, 0
    for i in range(N):
        while t < M and owner[t] == i:
            if keep[t]:
                o_owner[n], o_team[n], o_ident[n] = i, team[t], ident[t]
                o_mean[n], o_cov[n], o_age[n] = mean[t], cov[t], age[t]
                n += 1
            t += 1
        for j in range(N):
            if rep[i, j]:
                o_owner[n], o_team[n], o_ident[n] = i, 1, j
                o_mean[n, 0], o_mean[n, 1] = rep_pose[i, j, 0], rep_pose[i, j, 1]
                o_cov[n], o_age[n] = C[i, j], rage[i, j]
                n += 1
        while e < len(ex_src) and ex_src[e] == i:
            o_owner[n], o_team[n], o_ident[n] = i, -1, -1
            o_mean[n], o_cov[n], o_age[n] = ex_mean[e], ex_cov[e], ex_age[e]
            n += 1
            e += 1
    return o_owner, o_team, o_ident, o_mean, o_cov, o_age


@njit(cache=True)
def team_ball(own_exists, own_age, own_x, own_P, rep_ok, rep_seen, rep_x, rep_P, trust, now, keep_report, fresh_age,
              gate):
    """Every receiver's team ball from its own estimate and its usable teammates' reports
    (``FusedEKFBelief._fuse``): source (i, i) is receiver i's own ball, (i, j) teammate
    j's report, used while its sighting is at most ``keep_report`` s old, its covariance
    divided by the trust (clipped to [0.05, 1]; NaN counts as 1); then :func:`fuse_ball`
    (the receiver's own source preferred).

    Args:
        own_exists, own_age, own_x, own_P: (N,), (N,), (N, 4), (N, 4, 4) the receivers' balls.
        rep_ok, rep_seen, rep_x, rep_P: (N, N) bool (held and usable), (N, N) s, (N, N, 4),
            (N, N, 4, 4) the reported balls.
        trust: (N, N) each receiver's trust in each teammate (NaN elsewhere).
        now, keep_report, fresh_age, gate: s, s, s, chi-square bound (2 dof).

    Returns:
        :func:`fuse_ball`'s (x, P, age, exists, used), then the sources' x (N, N, 4), age
        (N, N) and whether each is used (N, N) (before the fusion's own choice).
    """
    N = len(own_age)
    x, P = np.empty((N, N, 4)), np.empty((N, N, 4, 4))
    age, ok, prefer = np.empty((N, N)), np.empty((N, N), dtype=np.bool_), np.zeros((N, N), dtype=np.bool_)
    for i in range(N):
        for j in range(N):
            if i == j:
                age[i, j] = own_age[i]
                ok[i, j] = own_exists[i] and age[i, j] <= np.inf
                scale, src_x, src_P = 1.0, own_x[i], own_P[i]
                prefer[i, j] = True
            else:
                age[i, j] = now - rep_seen[i, j]
                ok[i, j] = rep_ok[i, j] and age[i, j] <= keep_report
                t = 1.0 if trust[i, j] != trust[i, j] else trust[i, j]
                scale, src_x, src_P = 1.0 / min(max(t, 0.05), 1.0), rep_x[i, j], rep_P[i, j]
            for a in range(4):  # x, P * scale element by element (no small array per source)
                x[i, j, a] = src_x[a]
                for b in range(4):
                    P[i, j, a, b] = src_P[a, b] * scale
    x_f, P_f, age_f, exists, used = fuse_ball(x, P, age, ok, prefer, fresh_age, gate)
    return x_f, P_f, age_f, exists, used, x, age, ok


@njit(cache=True)
def team_fusion(own_exists, own_age, own_x, own_P, rep_ok, usable, rep_seen, rep_x, rep_P, trust, new, floats, src_x,
                src_age, src_ok):
    """:func:`team_ball` of the reported balls held (``rep_ok``) and usable (``usable``,
    (N, N) bool) as ``FusedEKFBelief._fuse`` needs it: its sources' x, age and use written
    into ``src_x`` (N, N, 4), ``src_age`` (N, N), ``src_ok`` (N, N) in place, and whether
    the team ball goes into the belief (it exists and its position sigma, the larger of
    the two, is at most ``report_sigma``).

    Args:
        own_exists .. trust: as :func:`team_ball` (``rep_ok`` the reports held).
        new: (N, N) bool the reports that arrived this step.
        floats: (5,) now, keep_report, fresh_age, gate (as :func:`team_ball`), report_sigma (m).

    Returns:
        (in_belief (N,) bool, x (N, 4), P (N, 4, 4), age (N,), whether any report is new).
    """
    N = len(own_age)
    held = np.empty((N, N), dtype=np.bool_)
    any_new = False
    for i in range(N):
        for j in range(N):
            held[i, j] = rep_ok[i, j] and usable[i, j]
            any_new = any_new or new[i, j]
    x_f, P_f, age_f, exists, _, x, age, ok = team_ball(own_exists, own_age, own_x, own_P, held, rep_seen, rep_x, rep_P,
                                                       trust, floats[0], floats[1], floats[2], floats[3])
    src_x[:] = x
    src_age[:] = age
    src_ok[:] = ok
    in_belief = np.empty(N, dtype=np.bool_)
    for i in range(N):
        in_belief[i] = exists[i] and np.sqrt(_max_nan(P_f[i, 0, 0], P_f[i, 1, 1])) <= floats[4]
    return in_belief, x_f, P_f, age_f, any_new


@njit(cache=True)
def _roll_in_place(x, P, touched, f, Q_free, Q_contact, Q_stopped, cap, half, F, FP, FPF, xo, Po):
    """:func:`ball_propagate` of one estimate ``x`` (4,), ``P`` (4, 4), in place (the same
    operations as :func:`_roll_bank`'s row: the bank's all-or-nothing cap scales the rows
    under it by exactly 1); ``f``: dt, deceleration, stop speed, its square, spread."""
    stopped = ball_roll(x, P, touched, f[0], f[1], f[2], f[3], F, xo)
    Q = Q_stopped if stopped else (Q_contact if touched else Q_free)
    _predict_cov(F, P, Q, FP, FPF, Po, True, f[4])
    _cap_into(Po, cap)
    for a in range(2):
        if abs(xo[a]) > half[a]:
            xo[a] = min(max(xo[a], -half[a]), half[a])
            xo[2 + a] = 0.0
    x[:] = xo
    P[:] = Po


@njit(cache=True)
def propagate_reports(rep_ok, rep_ball, rep_P, poses, rep_pose, known, mean, alive, told_ok, told_ball, told_P, f,
                      Q_free, Q_contact, Q_stopped, cap, half):
    """One control period of the balls teammates reported (``FusedEKFBelief._propagate_reports``)
    and of the ball of each robot's last message (``SendPolicy``'s ``told_*``), in place:
    :func:`ball_propagate` of each held one, with contact noise where a robot the receiver
    knows of stands within reach of a reported ball (the receiver itself, a teammate whose
    report it holds, one of its live tracks; never for the told balls).

    Args:
        rep_ok, rep_ball, rep_P: (N, N), (N, N, 4), (N, N, 4, 4) the reported balls (changed in place).
        poses, rep_pose, known, mean, alive: (N, 3), (N, N, 3), (N, N) bool (reports held),
            (N, K, 2), (N, K) the robots each receiver knows of.
        told_ok, told_ball, told_P: (N,), (N, 4), (N, 4, 4) (changed in place).
        f: (6,) dt, deceleration, stop speed, its square, spread (m^2), reach (m).
        Q_free, Q_contact, Q_stopped, cap, half: :meth:`BallTracker.roll_constants`.
    """
    N, K = rep_ok.shape[1], alive.shape[1]
    reach = f[5]
    F, FP, FPF, xo, Po = np.zeros((4, 4)), np.empty((4, 4)), np.empty((4, 4)), np.empty(4), np.empty((4, 4))
    for i in range(rep_ok.shape[0]):
        for j in range(N):
            if not rep_ok[i, j]:
                continue
            b0, b1 = rep_ball[i, j, 0], rep_ball[i, j, 1]
            hit = hypot(poses[i, 0] - b0, poses[i, 1] - b1) < reach
            for m in range(N):
                if not hit and known[i, m]:
                    hit = hypot(rep_pose[i, m, 0] - b0, rep_pose[i, m, 1] - b1) < reach
            for t in range(K):
                if not hit and alive[i, t]:
                    hit = hypot(mean[i, t, 0] - b0, mean[i, t, 1] - b1) < reach
            _roll_in_place(rep_ball[i, j], rep_P[i, j], hit, f, Q_free, Q_contact, Q_stopped, cap, half, F, FP, FPF, xo,
                           Po)
    for i in range(len(told_ok)):
        if told_ok[i]:
            _roll_in_place(told_ball[i], told_P[i], False, f, Q_free, Q_contact, Q_stopped, cap, half, F, FP, FPF, xo, Po)


@njit(cache=True)
def age_reports(rep_ok, rep_ball, rep_P, rep_seen, rep_pose, known, cols, own_x, own_P, updated, exists, miss, poses, heads,
                mean, alive, told_ok, told_ball, told_P, floats, roll, Qs, cap, half, ints):
    """The start of the fused wrapper's exchange in one call (``FusedEKFBelief._exchange``):
    on a camera frame (``ints[1]``) the "should have seen it" drop of :func:`drop_missed`,
    then (``ints[2]``, after the first step) :func:`propagate_reports` of the reports
    still held and of the told balls, all in place.

    Args:
        rep_ok .. alive: as :func:`drop_missed` (``rep_ok`` the reports holding a ball);
            ``rep_pose`` and ``known`` as :func:`propagate_reports` (the reports held).
        told_ok, told_ball, told_P: as :func:`propagate_reports`.
        floats: (6,) :func:`drop_missed`'s floats.
        roll, Qs, cap, half: :func:`propagate_reports`' (6,) ``f``, its (3, 4, 4) process
            noise rolling freely, in contact and stopped, the (4,) covariance cap and the
            (2,) carpet half extent (whole arrays, as :func:`propagate_reports` and
            :func:`drop_missed` are called from Python: no further specialisations).
        ints: (3,) max_misses, whether to check the misses, whether to propagate.

    Returns:
        :func:`drop_missed`'s (G, 3) rows (none when the misses are not checked).
    """
    if ints[1]:
        gone = drop_missed(rep_ok, rep_ball, rep_P, rep_seen, cols, own_x, own_P, updated, exists, miss, poses, heads, mean,
                           alive, floats, ints[0])
    else:
        gone = np.empty((0, 3), dtype=np.int64)
    if ints[2]:
        propagate_reports(rep_ok, rep_ball, rep_P, poses, rep_pose, known, mean, alive, told_ok, told_ball, told_P,
                          roll, Qs[0], Qs[1], Qs[2], cap, half)
    return gone


@njit(cache=True)
def message_rows(i, alive, confirmed, team, ident, mean, cov, pose):
    """The robots observer ``i`` reports in its message (``FusedEKFBelief._message_fields``):
    its confirmed live tracks of named teammates in slot order, then those of every robot
    not of its team, nearest ``pose`` (N, 3) first (ties in slot order).

    Returns:
        positions (m, 2), covariances (m, 2, 2), teams (m,) int64 (+1, -1, 0) and idents
        (m,) int64, new arrays.
    """
    K = alive.shape[1]
    order = np.empty(K, dtype=np.int64)
    dist = np.empty(K)
    m = 0
    for k in range(K):
        if alive[i, k] and confirmed[i, k] and team[i, k] > 0 and ident[i, k] >= 0:
            order[m] = k
            m += 1
    first = m
    for k in range(K):
        if alive[i, k] and confirmed[i, k] and team[i, k] <= 0:
            d = hypot(mean[i, k, 0] - pose[i, 0], mean[i, k, 1] - pose[i, 1])
            q = m
            while q > first and dist[q - 1] > d:  # insertion: stable, as Python's sort
                order[q], dist[q] = order[q - 1], dist[q - 1]
                q -= 1
            order[q], dist[q] = k, d
            m += 1
    pos, C = np.empty((m, 2)), np.empty((m, 2, 2))
    teams, idents = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    for r in range(m):
        k = order[r]
        pos[r], C[r] = mean[i, k], cov[i, k]
        teams[r] = 1 if team[i, k] > 0 else (-1 if team[i, k] < 0 else 0)
        idents[r] = ident[i, k]
    return pos, C, teams, idents


# ---------------------------------------------------------------------- assignment
#: the largest side of a cost matrix solved by :func:`_assignment_search` (above: scipy)
SMALL_ASSIGNMENT = 8


@njit(cache=True)
def _assignment_search(cost):
    """Columns (r,) of the minimum-cost injective map of the r rows of ``cost`` (r, c),
    r <= c, entries >= 0: depth-first search in lexicographic column order, pruned by
    the best total so far (of equal totals the first found is kept)."""
    r, c = cost.shape
    best = np.inf
    best_cols = np.zeros(r, dtype=np.int64)
    cols = np.full(r, -1, dtype=np.int64)
    used = np.zeros(c, dtype=np.bool_)
    partial = np.zeros(r + 1)
    depth = 0
    while depth >= 0:
        j = cols[depth]
        if j >= 0:
            used[j] = False
        j += 1
        while j < c and used[j]:
            j += 1
        if j == c:
            cols[depth] = -1
            depth -= 1
            continue
        cols[depth] = j
        s = partial[depth] + cost[depth, j]
        if s >= best:
            continue
        if depth == r - 1:
            best = s
            best_cols[:] = cols
            continue
        used[j] = True
        partial[depth + 1] = s
        depth += 1
    return best_cols


@njit(cache=True)
def assign_pairs(cost, out_row, out_col):
    """``linear_assignment(cost)`` for a small (r, c) cost (at most :data:`SMALL_ASSIGNMENT`
    rows and columns): the pairs in ascending row order into ``out_row``, ``out_col``;
    returns their number, min(r, c)."""
    r, c = cost.shape
    if r <= c:
        cols = _assignment_search(cost)
        for q in range(r):
            out_row[q], out_col[q] = q, cols[q]
        return r
    rows = _assignment_search(np.ascontiguousarray(cost.T))
    order = np.argsort(rows, kind="mergesort")  # stable, as numpy's argsort(kind="stable")
    for q in range(c):
        out_row[q], out_col[q] = rows[order[q]], order[q]
    return c


def linear_assignment(cost) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-cost assignment of a finite, non-negative cost matrix (r, c): like
    ``scipy.optimize.linear_sum_assignment`` (min(r, c) pairs, row indices ascending),
    compiled for matrices of at most :data:`SMALL_ASSIGNMENT` rows and columns (the
    robots of a team; scipy above). Of two assignments with exactly equal totals the
    two may pick different ones."""
    cost = np.ascontiguousarray(cost, dtype=float)
    r, c = cost.shape
    if r == 0 or c == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if max(r, c) > SMALL_ASSIGNMENT:
        from scipy.optimize import linear_sum_assignment
        return linear_sum_assignment(cost)
    return _assign(cost)


# ---------------------------------------------------------------------- the fused wrapper's radio (send rule)
@njit(cache=True)
def send_due(now, last_time, told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, remaining, n_team,
             match_seconds, min_interval, max_interval, pose_threshold, ball_threshold):
    """(N,) priority of a message of each robot now (:meth:`estimators.sending.SendPolicy.senders`
    documents the rule: 3 ball event, 2 pose event, 1 heartbeat, 0 none; :func:`send_order`).

    Args:
        now: s; last_time: (N,) s of each robot's last message (NaN: none yet, set to
            ``now - min_interval`` in place).
        told_pose, told_ok, told_ball: (N, 2), (N,) bool, (N, 4) what its teammates know.
        pose, ball_ok, ball, ball_P: (N, 3), (N,) bool, (N, 4), (N, 4, 4) its estimates.
        remaining: (N,) int64 messages left to its team; n_team: robots per team.
        match_seconds, min_interval, max_interval, pose_threshold, ball_threshold: s, s, s, m, m.
    """
    N = len(last_time)
    prio = np.zeros(N, dtype=np.int64)
    spread = n_team * max(match_seconds - now, 0.0)
    for i in range(N):
        if last_time[i] != last_time[i]:
            last_time[i] = now - min_interval
        since = now - last_time[i]
        if not since >= min_interval - 1e-9:
            continue
        if ball_ok[i] != told_ok[i]:
            prio[i] = 3
            continue
        sig = math.sqrt(_max_nan(ball_P[i, 0, 0], ball_P[i, 1, 1]))
        off = math.hypot(ball[i, 0] - told_ball[i, 0], ball[i, 1] - told_ball[i, 1]) > ball_threshold + 2 * sig
        if ball_ok[i] and told_ok[i] and off:
            prio[i] = 3
        elif math.hypot(pose[i, 0] - told_pose[i, 0], pose[i, 1] - told_pose[i, 1]) > pose_threshold:
            prio[i] = 2
        elif since >= min(max(spread / max(remaining[i], 1), min_interval), max_interval) - 1e-9:
            prio[i] = 1
    return prio


@njit(cache=True)
def send_order(now, last_time, told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, team, left, floats):
    """The robots that send now, in the order they send (:meth:`estimators.sending.SendPolicy.senders`):
    :func:`send_due`'s priorities, then the due robots by priority (ties by index), each
    sending while its team has budget left and has used no more than its allowance on an
    even pace (:meth:`~estimators.sending.SendPolicy.allowance`: ``budget`` times the
    match fraction at ``now`` plus the pacing slack, less the ball reserve below priority 3).

    Args:
        now .. ball_P: as :func:`send_due` (``last_time`` set in place where NaN).
        team: (N,) int64 each robot's team, an index into ``left``.
        left: (T,) int64 messages each team may still send (lowered in place per sender).
        floats: (9,) robots per team, match seconds, min_interval, max_interval,
            pose_threshold, ball_threshold (as :func:`send_due`), the budget of the team's
            allowance, pacing_slack, ball_reserve (s); and (10,) the radio's budget.

    Returns:
        (k,) int64 the senders in order.
    """
    N = len(last_time)
    remaining = np.empty(N, dtype=np.int64)
    for i in range(N):
        remaining[i] = left[team[i]]
    prio = send_due(now, last_time, told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, remaining,
                    int(floats[0]), floats[1], floats[2], floats[3], floats[4], floats[5])
    out = np.empty(N, dtype=np.int64)
    k = 0
    for p in range(3, 0, -1):  # np.argsort(-prio, kind="stable")
        ahead = floats[7] - (0.0 if p >= 3 else floats[8])
        allowance = floats[6] * min(1.0, (now + ahead) / floats[1])
        for i in range(N):
            if prio[i] != p:
                continue
            t = team[i]
            if floats[9] - left[t] + 1 > allowance or left[t] <= 0:
                continue
            left[t] -= 1
            out[k] = i
            k += 1
    return out[:k]


# ---------------------------------------------------------------------- the fused wrapper's trust evidence
@njit(cache=True)
def _sum_items(X):
    """X.sum(axis=0) of a (k, ...) stack as numpy reduces it: from 0.0, item by item."""
    out = np.zeros(X.shape[1:])
    for m in range(X.shape[0]):
        out += X[m]
    return out


@njit(cache=True)
def _shift_stats_into(d, W, Wc, keep, n, C, eye2, drop, t, cov):
    """``estimators.shift._shift_stats`` of the items ``keep[:n]`` in numpy's order: with
    ``drop`` < 0 for all of them, else leaving item ``drop`` (a position in ``keep``) out.
    Writes the shift t (2,) and its covariance cov (2, 2); returns (t' cov^-1 t, sum of the
    items' NIS)."""
    A, b, q = np.zeros((2, 2)), np.zeros(2), np.empty(n)
    Wd = np.empty(2)
    for m in range(n):
        k = keep[m]
        for a in range(2):
            A[a, 0] = A[a, 0] + W[k, a, 0]
            A[a, 1] = A[a, 1] + W[k, a, 1]
        s = 0.0
        for a in range(2):  # einsum "ki,kij,kj->k": a flat sum over (i, j), nested when k = 1
            if n == 1:
                s = s + ((0.0 + (d[k, a] * Wc[k, a, 0]) * d[k, 0]) + (d[k, a] * Wc[k, a, 1]) * d[k, 1])
            else:
                s = s + (d[k, a] * Wc[k, a, 0]) * d[k, 0]
                s = s + (d[k, a] * Wc[k, a, 1]) * d[k, 1]
        q[m] = s
    total = 0.0 + _pairwise_sum(q)
    for m in range(n):
        k = keep[m]
        for a in range(2):
            b[a] = b[a] + ((0.0 + W[k, a, 0] * d[k, 0]) + W[k, a, 1] * d[k, 1])  # einsum "kij,kj->ki"
    if drop >= 0:
        k = keep[drop]
        for a in range(2):
            A[a, 0], A[a, 1] = A[a, 0] - W[k, a, 0], A[a, 1] - W[k, a, 1]
            Wd[a] = (0.0 + W[k, a, 0] * d[k, 0]) + W[k, a, 1] * d[k, 1]
        b[0], b[1] = b[0] - Wd[0], b[1] - Wd[1]
        total = total - q[drop]
    t[:] = np.linalg.solve(A, b)
    X = np.linalg.solve(A, eye2)
    for a in range(2):
        for c in range(2):
            X[a, c] = X[a, c] + C[a, c]
    for a in range(2):
        for c in range(2):
            cov[a, c] = 0.5 * (X[a, c] + X[c, a])
    s = np.linalg.solve(cov, t)
    return (0.0 + t[0] * s[0]) + t[1] * s[1], total


@njit(cache=True)
def shift_test(d, S, C, gate):
    """The statistics of :func:`estimators.shift.common_shift_test` (which documents the
    test and its robust drop of outliers beyond ``gate``), in numpy's order: the inverses
    are LAPACK's ``gesv`` as ``np.linalg.inv`` calls it, einsum's and the reductions' sums
    as numpy adds them.

    Args:
        d: (k, 2) differences, S: (k, 2, 2) their covariances, C: (2, 2) the common part.

    Returns:
        (t (2,), cov (2, 2), t' cov^-1 t, sum of the items' NIS, items kept).
    """
    n = len(d)
    eye2 = np.eye(2)
    W, Wc, SC = np.empty((n, 2, 2)), np.empty((n, 2, 2)), np.empty((2, 2))
    for m in range(n):
        W[m] = np.linalg.solve(S[m], eye2)
        for a in range(2):
            for c in range(2):
                SC[a, c] = S[m, a, c] + C[a, c]
        Wc[m] = np.linalg.solve(SC, eye2)
    keep = np.arange(n)
    kept = n
    t, cov = np.empty(2), np.empty((2, 2))
    for _ in range(0 if n < 3 else max(1, (n - 1) // 3)):
        worst, r_worst = 0, -np.inf
        for m in range(kept):
            _shift_stats_into(d, W, Wc, keep, kept, C, eye2, m, t, cov)
            k = keep[m]
            r = mahalanobis2_2(d[k, 0] - t[0], d[k, 1] - t[1], S[k, 0, 0] + cov[0, 0], S[k, 0, 1] + cov[0, 1],
                               S[k, 1, 1] + cov[1, 1])
            if r != r:  # np.argmax: the first NaN
                worst, r_worst = m, r
                break
            if r > r_worst:
                worst, r_worst = m, r
        if r_worst <= gate:
            break
        for m in range(worst, kept - 1):
            keep[m] = keep[m + 1]
        kept -= 1
    nis_t, total = _shift_stats_into(d, W, Wc, keep, kept, C, eye2, -1, t, cov)
    return t, cov, nis_t, total, kept


@njit(cache=True)
def _in_view(pose, head, p0, p1, max_off, max_range):
    """Whether field point (p0, p1) lies well inside the camera cone (bearing off its axis
    below ``max_off``) and robot range (0.5 m to ``max_range``) of a robot at ``pose`` (3,)."""
    d0, d1 = p0 - pose[0], p1 - pose[1]
    r = math.hypot(d0, d1)
    return abs(wrap(math.atan2(d1, d0) - pose[2] - head)) < max_off and 0.5 < r < max_range


@njit(cache=True)
def _nearest_item(p0, p1, c, ref, ref_cov, radius, d, S, n):
    """The common-shift item of point (p0, p1) with covariance c (2, 2) against the nearest
    (by Mahalanobis distance, the first of equals) of the references ``ref`` (k, 2) with
    covariances ``ref_cov`` (k, 2, 2), kept when within ``radius``: written to d[n], S[n]
    (difference point - reference, covariance reference + c); returns the new count."""
    best, arg = np.inf, -1
    for k in range(len(ref)):
        m = mahalanobis2_2(p0 - ref[k, 0], p1 - ref[k, 1], ref_cov[k, 0, 0] + c[0, 0], ref_cov[k, 0, 1] + c[0, 1],
                           ref_cov[k, 1, 1] + c[1, 1])
        if m != m:  # np.argmin: the first NaN
            arg = k
            break
        if arg < 0 or m < best:
            best, arg = m, k
    if arg < 0:
        return n
    e0, e1 = p0 - ref[arg, 0], p1 - ref[arg, 1]
    if math.hypot(e0, e1) > radius:
        return n
    d[n, 0], d[n, 1] = e0, e1
    for a in range(2):
        for b in range(2):
            S[n, a, b] = ref_cov[arg, a, b] + c[a, b]
    return n + 1


@njit(cache=True)
def _min_mahalanobis(p0, p1, ref, S):
    """min over the references ref (k, 2) of the Mahalanobis distance of ref - (p0, p1)
    with covariance S (k, 2, 2) (NaN propagates, as numpy's min)."""
    out = np.inf
    for k in range(len(ref)):
        m = mahalanobis2_2(ref[k, 0] - p0, ref[k, 1] - p1, S[k, 0, 0], S[k, 0, 1], S[k, 1, 1])
        if m != m:
            return m
        out = min(out, m)
    return out


@njit(cache=True)
def report_evidence(i, j, now, msg_time, pose, pose_cov, rob_pos, rob_cov, rob_team, loc_x, loc_P, heads, mate, rep_ok,
                    usable_last, rep_pose, rep_pose_cov, rep_time, alive, confirmed, team, age, mean, cov, ball_ok,
                    ball_seen, ball_x, ball_P, own_exists, own_x, own_P, walk_sigma, evidence_age, max_off, max_range,
                    radius, with_shift, with_ball, cov_scale, item_var, two):
    """What receiver ``i`` can check of teammate ``j``'s new report (``FusedEKFBelief._assess_seen``,
    ``_assess_mates_seen`` and ``_assess_shift``, which document the checks), in numpy's order.

    Args:
        i, j, now, msg_time: the receiver, the sender, s now and s of the message.
        pose, pose_cov, rob_pos, rob_cov, rob_team: the report: (3,), (3, 3) the sender's pose,
            (m, 2), (m, 2, 2), (m,) int64 the robots it tracks.
        loc_x, loc_P, heads: (N, 3), (N, 3, 3), (N,) the receivers' poses and head yaws.
        mate, rep_ok, usable_last: (N, N) bool teammates, reports held, usable last step.
        rep_pose, rep_pose_cov, rep_time: (N, N, 3), (N, N, 3, 3), (N, N) the reports held.
        alive, confirmed, team, age, mean, cov: (N, K) ... the receivers' robot tracks.
        ball_ok, ball_seen, ball_x, ball_P: the sender's reported ball at the receiver (bool,
            s of its sighting, (4,), (4, 4)); own_exists, own_x, own_P: the receiver's own ball.
        walk_sigma, evidence_age, max_off, max_range, radius: m/s, s, rad, m, m.
        with_shift: whether to gather the common-shift items; with_ball: whether the ball
            may be one (the put-back grace is over).
        cov_scale, item_var: factor on the items' covariances and variance added to them.
        two: 2.0 as a run-time value (:func:`spow`).

    Returns:
        (seen, seen_nis, mates, mates_nis, d, S, C): ``seen`` -1 (not in view), 0 (no own
        track) or 1 (``seen_nis`` the NIS against the nearest); ``mates`` the reported
        teammates and ``mates_nis`` their summed NIS; the common-shift items d (k, 2),
        S (k, 2, 2) (scaled) and the common covariance C (2, 2).
    """
    N, K = alive.shape
    M = len(rob_team)
    var = spow(walk_sigma * (now - msg_time), two)
    zero = var * 0.0
    walk = np.empty((2, 2))
    walk[0, 0], walk[0, 1], walk[1, 0], walk[1, 1] = var, zero, zero, var
    own = loc_P[i, :2, :2]
    c = np.empty((2, 2))
    # does the receiver's camera see the sender where it says it stands?
    viewed = _in_view(loc_x[i], heads[i], pose[0], pose[1], max_off, max_range)
    seen, seen_nis = -1, 0.0
    if viewed:
        idx = np.array([k for k in range(K) if alive[i, k] and confirmed[i, k] and team[i, k] >= 0
                        and age[i, k] <= evidence_age], dtype=np.int64)
        seen = 0 if len(idx) == 0 else 1
        R = np.empty((len(idx), 2, 2))
        for n in range(len(idx)):
            for a in range(2):
                for b in range(2):  # (track + (pose_cov + walk)) + own, as numpy adds them
                    R[n, a, b] = (cov[i, idx[n], a, b] + (pose_cov[a, b] + walk[a, b])) + own[a, b]
        seen_nis = _min_mahalanobis(pose[0], pose[1], mean[i, idx], R) if seen else 0.0
    # does the sender see its teammates where they are?
    mates, mates_nis = 0, 0.0
    for r in range(M):
        mates += 1 if rob_team[r] > 0 else 0
    if mates > 0:
        known = [q for q in range(N) if mate[i, q] and rep_ok[i, q] and usable_last[i, q] and q != j]
        ref = np.empty((len(known) + 1, 2))
        ref_cov = np.empty((len(known) + 1, 2, 2))
        ref[0], ref_cov[0] = loc_x[i, :2], loc_P[i, :2, :2]
        for n in range(len(known)):
            q = known[n]
            v = walk_sigma * (now - rep_time[i, q])
            v = v * v
            z = v * 0.0
            ref[n + 1] = rep_pose[i, q, :2]
            ref_cov[n + 1, 0, 0], ref_cov[n + 1, 0, 1] = rep_pose_cov[i, q, 0, 0] + v, rep_pose_cov[i, q, 0, 1] + z
            ref_cov[n + 1, 1, 0], ref_cov[n + 1, 1, 1] = rep_pose_cov[i, q, 1, 0] + z, rep_pose_cov[i, q, 1, 1] + v
        R = np.empty_like(ref_cov)
        for r in range(M):
            if rob_team[r] <= 0:
                continue
            for n in range(len(ref)):
                for a in range(2):
                    for b in range(2):
                        R[n, a, b] = (ref_cov[n, a, b] + rob_cov[r, a, b]) + walk[a, b]
            mates_nis = mates_nis + _min_mahalanobis(rob_pos[r, 0], rob_pos[r, 1], ref, R)
    # the common-shift items
    d, S = np.empty((M + 2, 2)), np.empty((M + 2, 2, 2))
    n = 0
    if with_shift:
        fresh = np.zeros(K, dtype=np.bool_)
        for k in range(K):
            fresh[k] = alive[i, k] and confirmed[i, k] and age[i, k] <= evidence_age
        if viewed:
            idx = np.array([k for k in range(K) if fresh[k] and team[i, k] > 0], dtype=np.int64)
            for a in range(2):
                for b in range(2):
                    c[a, b] = walk[a, b] + own[a, b]
            n = _nearest_item(pose[0], pose[1], c, mean[i, idx], cov[i, idx], np.inf, d, S, n)
        me = loc_x[i, :2]
        me_ref, own_ref = np.empty((1, 2)), np.empty((1, 2, 2))
        me_ref[0], own_ref[0] = me, own
        claims = [q for q in range(N) if mate[i, q] and rep_ok[i, q] and q != j]
        for r in range(M):
            p0, p1 = rob_pos[r, 0], rob_pos[r, 1]
            if rob_team[r] > 0:
                closest = np.inf
                for q in claims:
                    h = math.hypot(rep_pose[i, q, 0] - p0, rep_pose[i, q, 1] - p1)
                    if h != h:
                        closest = h
                        break
                    closest = min(closest, h)
                if len(claims) == 0 or math.hypot(p0 - me[0], p1 - me[1]) < closest:
                    for a in range(2):
                        for b in range(2):
                            c[a, b] = rob_cov[r, a, b] + walk[a, b]
                    n = _nearest_item(p0, p1, c, me_ref, own_ref, radius, d, S, n)
            elif _in_view(loc_x[i], heads[i], p0, p1, max_off, max_range):
                idx = np.array([k for k in range(K) if fresh[k] and ((team[i, k] < 0) if rob_team[r] < 0
                                                                    else (team[i, k] <= 0))], dtype=np.int64)
                for a in range(2):
                    for b in range(2):
                        c[a, b] = (rob_cov[r, a, b] + walk[a, b]) + own[a, b]
                n = _nearest_item(p0, p1, c, mean[i, idx], cov[i, idx], radius, d, S, n)
        if (with_ball and ball_ok and own_exists and now - ball_seen <= evidence_age
                and math.hypot(ball_x[2], ball_x[3]) < 0.5):
            for a in range(2):
                for b in range(2):
                    c[a, b] = ball_P[a, b] + own[a, b]
            me_ref[0], own_ref[0] = own_x[:2], own_P[:2, :2]
            n = _nearest_item(ball_x[0], ball_x[1], c, me_ref, own_ref, np.inf, d, S, n)
    d, S = d[:n].copy(), S[:n].copy()
    for m in range(n):
        for a in range(2):
            for b in range(2):
                S[m, a, b] = cov_scale * S[m, a, b] + (item_var if a == b else item_var * 0.0)
    C = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            C[a, b] = cov_scale * pose_cov[a, b]
    return seen, seen_nis, mates, mates_nis, d, S, C


@njit(cache=True)
def clip_mass(r, u):
    """``estimators.trust._mass`` in plain floats (Python's min and max, literally):
    (r, u, unknown, valid), valid False where a ``Mass`` would refuse them."""
    r = 0.0 if 0.0 > r else r
    r = 1.0 if 1.0 < r else r
    u = 0.0 if 0.0 > u else u
    u = 1.0 if 1.0 < u else u
    k = 1.0 - r - u
    k = k if k > 0.0 else 0.0
    return r, u, k, 0.0 <= r and 0.0 <= u and abs(r + u + k - 1.0) <= 1e-9


@njit(cache=True)
def _dempster(r, u, k, br, bu, bk):
    """``estimators.trust.combine`` of (r, u, k) with (br, bu, bk): (r, u, k, valid), valid
    False on total conflict (1 - K <= 1e-12) or where ``combine`` would raise."""
    norm = 1.0 - (r * bu + u * br)
    if norm <= 1e-12:
        return 0.0, 0.0, 1.0, False
    return clip_mass((r * br + r * bk + k * br) / norm, (u * bu + u * bk + k * bu) / norm)


@njit(cache=True)
def combine_evidence(kinds, masses, weights, summary, prior):
    """The trust's combination of one pair's evidence (``estimators.trust.TrustAssessor._combine``,
    which documents it): each kind's masses combined by Dempster's rule in time order (only
    the newest of a summary kind; a total conflict cancels the kind to ignorance), discounted
    by the kind's weight, then combined with the prior (a total conflict: ignorance); the
    operations of :func:`estimators.trust.combine_all` and :func:`estimators.trust.discount`
    in plain floats, in their order.

    Args:
        kinds: (n,) int64 index of each item's kind; masses: (n, 3) its (reliable,
            unreliable, unknown), in time order.
        weights: (n_kinds,) discount per kind; summary: (n_kinds,) bool kinds whose newest
            item alone counts; prior: (3,) the prior mass.

    Returns:
        (reliable, unreliable, unknown, ok): ok False where a discount would make an
        invalid mass (the Python form raises there).
    """
    fr, fu, fk, ok = _dempster(0.0, 0.0, 1.0, prior[0], prior[1], prior[2])
    fine = True
    for c in range(len(weights)):
        last = -1
        for m in range(len(kinds)):
            if kinds[m] == c:
                last = m
        if last < 0:
            continue
        r, u, k, valid = 0.0, 0.0, 1.0, True
        for m in range(last if summary[c] else 0, last + 1):
            if kinds[m] == c and valid:
                r, u, k, valid = _dempster(r, u, k, masses[m, 0], masses[m, 1], masses[m, 2])
        if not valid:
            r, u, k = 0.0, 0.0, 1.0
        r, u, k, valid = clip_mass(weights[c] * r, weights[c] * u)
        fine = fine and valid
        if ok:
            fr, fu, fk, ok = _dempster(fr, fu, fk, r, u, k)
    if not ok:
        fr, fu, fk = 0.0, 0.0, 1.0
    return fr, fu, fk, fine


# ---------------------------------------------------------------------- the fused wrapper's reported opponents
@njit(cache=True)
def _assign(cost):
    """:func:`linear_assignment` of a cost matrix of at most :data:`SMALL_ASSIGNMENT` rows
    and columns: (rows, cols), rows ascending (:func:`assign_pairs` into new arrays)."""
    k = min(cost.shape[0], cost.shape[1])
    rows, cols = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
    assign_pairs(cost, rows, cols)
    return rows, cols


@njit(cache=True)
def _ci_cluster(x, P, members, eye2, out_x, out_P):
    """:func:`estimators.fusion.covariance_intersection` (fast weights w ~ 1 / trace) of the
    tracks ``members`` (ascending) of x (n, 2), P (n, 2, 2), in numpy's order."""
    k = len(members)
    inv_tr, infos = np.empty(k), np.empty((k, 2, 2))
    for m in range(k):
        t = members[m]
        inv_tr[m] = 1.0 / ((0.0 + P[t, 0, 0]) + P[t, 1, 1])
        infos[m] = np.linalg.solve(P[t], eye2)
    total = 0.0 + _pairwise_sum(inv_tr)
    Y, y = np.zeros((2, 2)), np.zeros(2)
    for m in range(k):
        w = inv_tr[m] / total
        t = members[m]
        for a in range(2):
            for b in range(2):
                Y[a, b] = Y[a, b] + w * infos[m, a, b]
            y[a] = y[a] + ((0.0 + (w * infos[m, a, 0]) * x[t, 0]) + (w * infos[m, a, 1]) * x[t, 1])
    Pi = np.linalg.solve(Y, eye2)
    for a in range(2):
        for b in range(2):
            out_P[a, b] = 0.5 * (Pi[a, b] + Pi[b, a])
    mv2(out_P, y, out_x)


@njit(cache=True)
def merge_reports(x, P, start, dt, walk, gate):
    """The reported robots of S sources merged into one set (``FusedEKFBelief._reported_opponents``:
    each source's set predicted as a random walk by its ``dt``, then
    :func:`estimators.fusion.merge_track_sets` with covariance intersection), in numpy's order.

    Args:
        x, P: (n, 2), (n, 2, 2) the sources' robots, source by source.
        start: (S + 1,) int64 where each source's robots begin (and the end).
        dt: (S,) s each source is predicted by (its age at the newest report).
        walk: m/s of the random walk; gate: association gate on d' (Pa + Pb)^-1 d.

    Returns:
        (means (m, 2), covs (m, 2, 2), ages (m,), ok): the clusters in order of creation,
        age the youngest member's; ok False (nothing merged) when an assignment would be
        larger than :data:`SMALL_ASSIGNMENT` (the caller then merges with scipy's).
    """
    n, S = len(x), len(dt)
    Pw, age = np.empty((n, 2, 2)), np.empty(n)
    for s in range(S):
        v = walk * dt[s]
        var = v * v
        zero = var * 0.0
        for t in range(start[s], start[s + 1]):
            Pw[t, 0, 0], Pw[t, 0, 1] = P[t, 0, 0] + var, P[t, 0, 1] + zero
            Pw[t, 1, 0], Pw[t, 1, 1] = P[t, 1, 0] + zero, P[t, 1, 1] + var
            age[t] = dt[s]
    cluster = np.full(n, -1, dtype=np.int64)
    means, covs, ages = np.empty((n, 2)), np.empty((n, 2, 2)), np.empty(n)
    m = 0  # clusters so far
    eye2 = np.eye(2)
    dv = np.empty(2)
    for s in range(S):
        a0, a1 = start[s], start[s + 1]
        nb = a1 - a0
        matched = np.zeros(nb, dtype=np.bool_)
        grown = np.zeros(m, dtype=np.bool_)
        if m > 0 and nb > 0:
            if max(m, nb) > SMALL_ASSIGNMENT:
                return means[:0], covs[:0], ages[:0], False
            cost = np.empty((m, nb))
            for c in range(m):
                for b in range(nb):
                    dv[0], dv[1] = means[c, 0] - x[a0 + b, 0], means[c, 1] - x[a0 + b, 1]
                    Sab = covs[c] + Pw[a0 + b]
                    sol = np.linalg.solve(Sab, dv)
                    cost[c, b] = (0.0 + dv[0] * sol[0]) + dv[1] * sol[1]
            gated = np.where(cost <= gate, cost, 1e12)
            rows, cols = _assign(gated)
            for q in range(len(rows)):
                if cost[rows[q], cols[q]] <= gate:
                    cluster[a0 + cols[q]] = rows[q]
                    matched[cols[q]] = True
                    grown[rows[q]] = True
        for b in range(nb):
            if not matched[b]:
                t = a0 + b
                cluster[t] = m
                means[m], covs[m], ages[m] = x[t], Pw[t], age[t]
                m += 1
        for c in range(len(grown)):
            if grown[c]:
                members = np.array([t for t in range(a1) if cluster[t] == c], dtype=np.int64)
                _ci_cluster(x, Pw, members, eye2, means[c], covs[c])
    for t in range(n):
        c = cluster[t]
        if age[t] < ages[c]:
            ages[c] = age[t]
    return means[:m].copy(), covs[:m].copy(), ages[:m].copy(), True


@njit(cache=True)
def merge_stale(stale, mates, rep_n, rep_x, rep_P, rep_time, walk, gate, set_n, set_x, set_P, set_age, t_ref):
    """Each ``stale`` receiver's reported robots merged anew (``FusedEKFBelief._reported_opponents``):
    the sets of its teammates ``mates[i]`` that reported any, in teammate order, predicted to
    the newest report's time and merged by :func:`merge_reports`; written in place.

    Args:
        stale: (N,) bool the receivers to merge; mates: (N, N) bool their usable teammates.
        rep_n, rep_x, rep_P, rep_time: (N, N) int64 count, (N, N, R, 2), (N, N, R, 2, 2)
            the robots of each report, and (N, N) its time.
        walk, gate: m/s of the random walk, association gate.
        set_n, set_x, set_P, set_age, t_ref: (N,) int64, (N, C, 2), (N, C, 2, 2), (N, C),
            (N,) each receiver's merged set (0 rows and t_ref 0 for none).

    Returns:
        (N,) bool: the receivers left to the caller (an assignment beyond
        :data:`SMALL_ASSIGNMENT`); their sets are emptied.
    """
    N = rep_n.shape[0]
    left = np.zeros(N, dtype=np.bool_)
    for i in range(N):
        if not stale[i]:
            continue
        set_n[i], t_ref[i] = 0, 0.0
        S, n, newest = 0, 0, -np.inf
        for j in range(N):
            if mates[i, j] and rep_n[i, j] > 0:
                S += 1
                n += rep_n[i, j]
                newest = rep_time[i, j] if S == 1 else max(newest, rep_time[i, j])
        if S == 0:
            continue
        x, P = np.empty((n, 2)), np.empty((n, 2, 2))
        start, dt = np.zeros(S + 1, dtype=np.int64), np.empty(S)
        s = 0
        for j in range(N):
            if mates[i, j] and rep_n[i, j] > 0:
                k = rep_n[i, j]
                x[start[s]:start[s] + k], P[start[s]:start[s] + k] = rep_x[i, j, :k], rep_P[i, j, :k]
                start[s + 1] = start[s] + k
                dt[s] = newest - rep_time[i, j]
                s += 1
        means, covs, ages, ok = merge_reports(x, P, start, dt, walk, gate)
        if not ok:
            left[i] = True
            continue
        m = len(means)
        set_n[i], t_ref[i] = m, newest
        set_x[i, :m], set_P[i, :m], set_age[i, :m] = means, covs, ages
    return left


@njit(cache=True)
def merge_changed(mate, usable, valid, opp_mates, rep_n, rep_x, rep_P, rep_time, walk, gate, set_n, set_x, set_P, set_age,
                  t_ref):
    """The receivers' merged reported robots brought up to date (``FusedEKFBelief._merge_reported``):
    those whose set is not ``valid`` or whose usable teammates (``mate`` and ``usable``,
    (N, N) bool) are not the ``opp_mates`` it was merged from are merged anew
    (:func:`merge_stale`); ``valid`` and ``opp_mates`` are updated in place.

    Returns:
        :func:`merge_stale`'s (N,) bool receivers left to the caller.
    """
    N = mate.shape[0]
    mates = np.empty((N, N), dtype=np.bool_)
    stale = np.empty(N, dtype=np.bool_)
    for i in range(N):
        stale[i] = not valid[i]
        for j in range(N):
            mates[i, j] = mate[i, j] and usable[i, j]
            stale[i] = stale[i] or mates[i, j] != opp_mates[i, j]
    left = merge_stale(stale, mates, rep_n, rep_x, rep_P, rep_time, walk, gate, set_n, set_x, set_P, set_age, t_ref)
    for i in range(N):
        if stale[i]:
            opp_mates[i] = mates[i]
        valid[i] = True
    return left


@njit(cache=True)
def fused_picture(reported, rep_pose, rep_pose_cov, rep_time, time, walk, max_var, names_reliable, owner, team, ident,
                  mean, cov, age, set_n, set_x, set_P, set_age, t_ref, poses, known, two, gate):
    """The other robots of every receiver's team picture (``FusedEKFBelief._picture``) in
    one call: the receivers' merged reported robots (:func:`merge_stale`) that
    :func:`extra_opponents` keeps, then :func:`team_picture`.

    Args:
        reported .. age: as :func:`team_picture` (the receivers' own estimates ``owner`` ..
            ``age``).
        set_n, set_x, set_P, set_age, t_ref: the merged reported robots (:func:`merge_stale`).
        poses, known, two, gate: as :func:`extra_opponents` (``known`` the teammates whose
            report each receiver holds).

    Returns:
        :func:`team_picture`'s (owner, team, ident, mean, cov, age).
    """
    N = len(set_n)
    k = 0
    for i in range(N):
        k += set_n[i]
    src, m_, c_, a_ = np.empty(k, dtype=np.int64), np.empty((k, 2)), np.empty((k, 2, 2)), np.empty(k)
    r = 0
    for i in range(N):
        for q in range(set_n[i]):
            src[r], m_[r], c_[r], a_[r] = i, set_x[i, q], set_P[i, q], set_age[i, q]
            r += 1
    keep, C, ages = extra_opponents(src, m_, c_, a_, t_ref, time, walk, two, max_var, poses, rep_pose, known, owner, team,
                                    mean, cov, gate)
    e = 0
    for r in range(k):
        if keep[r]:
            src[e], m_[e], C[e], ages[e] = src[r], m_[r], C[r], ages[r]
            e += 1
    return team_picture(reported, rep_pose, rep_pose_cov, rep_time, time, walk, max_var, names_reliable, owner, team,
                        ident, mean, cov, age, src[:e], m_[:e], C[:e], ages[:e])


@njit(cache=True)
def ball_evidence(x, age, ok, own_P, rep_P, new, rep_ok, fresh_age, evidence_age):
    """The ball evidence about the teammates whose new report holds a recent sighting of a
    slow ball (``FusedEKFBelief._assess_balls``, which documents it): each such report's NIS
    against the information sum of the other fresh sources of its receiver, with the
    covariances as claimed (:func:`ball_loo_nis`).

    Args:
        x, age, ok: (N, N, 4), (N, N), (N, N) bool the team ball's sources (:func:`team_ball`).
        own_P, rep_P: (N, 4, 4), (N, N, 4, 4) the receivers' own and the reported covariances.
        new, rep_ok: (N, N) bool reports that arrived this step, reports holding a ball.
        fresh_age, evidence_age: s.

    Returns:
        (loo (N, N) NIS, NaN where no other source is fresh; use (N, N) bool the reports
        that are evidence).
    """
    N = len(age)
    P = np.empty((N, N, 4, 4))
    fresh = np.empty((N, N), dtype=np.bool_)
    for i in range(N):
        for j in range(N):
            P[i, j] = own_P[i] if i == j else rep_P[i, j]
            fresh[i, j] = (ok[i, j] or (new[i, j] and rep_ok[i, j])) and age[i, j] <= fresh_age
    loo = ball_loo_nis(x, P, fresh)
    use = np.zeros((N, N), dtype=np.bool_)
    for i in range(N):
        for j in range(N):
            use[i, j] = (new[i, j] and rep_ok[i, j] and age[i, j] <= evidence_age and math.isfinite(loo[i, j])
                         and math.hypot(x[i, j, 2], x[i, j, 3]) < 0.5)
    return loo, use
