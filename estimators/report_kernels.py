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

import numpy as np
from numba import njit

from .kernels import ball_propagate, clip_mass, combine_evidence, report_evidence, shift_test
from .linalg import hypot

__all__ = ["RULE_DS", "RULE_CHI2", "window_summary", "window_matrix", "localisation_mass", "jump_mass",
           "evidence_quantiles", "add_evidence", "shift_window_add", "KEEP_FLOATS", "ASSESS_NONE", "ASSESS_DS",
           "ASSESS_CHI2", "EV_MASS", "EV_NIS", "EV_SHIFT", "EV_COLUMNS", "ROW_HEAD", "ROW_ROBOT", "ROW_WIDTH",
           "keep_reports"]

RULE_DS, RULE_CHI2 = 0, 1


@njit(cache=True)
def _drop_before(i, j, start, times, count, a, b):
    """Drop pair (i, j)'s items older than ``start`` from ``times`` (n, n, cap) and the
    item arrays ``a``, ``b`` (n, n, cap, ...), compacted in place in their order: (items
    kept, the oldest time kept or inf)."""
    kept, first = 0, math.inf
    for m in range(count[i, j]):
        if times[i, j, m] >= start:
            if kept != m:
                times[i, j, kept] = times[i, j, m]
                a[i, j, kept] = a[i, j, m]
                b[i, j, kept] = b[i, j, m]
            if times[i, j, kept] < first:
                first = times[i, j, kept]
            kept += 1
    count[i, j] = kept
    return kept, first


@njit(cache=True)
def _summary_into(i, j, time, window, times, codes, values, count, cache, rule, weights, summary, prior, bounds,
                  min_samples):
    """The summary of pair (i, j) at ``time`` into ``cache[i, j]`` (unless the cached one
    is still valid), after dropping its items older than ``time - window`` (the arrays
    compacted in place, order kept). False where the Dempster-Shafer discount made an
    invalid mass (the Python form raises there; the items are dropped all the same)."""
    if time <= cache[i, j, 3]:
        return True
    kept, first = _drop_before(i, j, time - window, times, count, codes, values)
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
        (ok, i, j, changed, until): ok False at the first pair (i, j) whose combination is
        invalid (the pairs before it are updated and ``stale`` is left set, as the Python
        form leaves them); changed: whether any pair's value is not the one it held before;
        until: the earliest time a value is valid until (a later call before it, with no
        pair stale, would change nothing).
    """
    n = count.shape[0]
    changed = False
    until = math.inf
    for i in range(n):
        for j in range(n):
            if stale[i, j] or matrix[i, j, 1] < time:
                if not _summary_into(i, j, time, window, times, codes, values, count, cache, rule, weights, summary,
                                     prior, bounds, min_samples):
                    return False, i, j, True, -math.inf
                if rule == RULE_DS:
                    value = cache[i, j, 0] + 0.5 * cache[i, j, 2]
                else:
                    value = 0.0 if cache[i, j, 0] > 0.5 else 1.0
                changed = changed or not value == matrix[i, j, 0]
                matrix[i, j, 0] = value
                matrix[i, j, 1] = cache[i, j, 3]
            until = _lo(until, matrix[i, j, 1])
    stale[:, :] = False
    return True, -1, -1, changed, until


# ---------------------------------------------------------------------- evidence masses
@njit(cache=True)
def _lo(a, b):
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@njit(cache=True)
def _hi(a, b):
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return b if b > a else a


@njit(cache=True)
def localisation_mass(sigma, good, bad, strength):
    """:func:`estimators.trust.evidence_from_localisation`: (r, u, k)."""
    x = (sigma - good) / (bad - good)
    r, u, k, _ = clip_mass(strength * _lo(_hi(1.0 - 2.0 * x, 0.0), 1.0), strength * _lo(_hi(2.0 * x - 1.0, 0.0), 1.0))
    return r, u, k


@njit(cache=True)
def jump_mass(distance, allowed, strength):
    """:func:`estimators.trust.evidence_from_jump`: (r, u, k)."""
    r, u, k, _ = clip_mass(0.0, strength * _lo(_hi((distance - allowed) / allowed, 0.0), 1.0))
    return r, u, k


#: the kinds of evidence record of :func:`keep_reports`: a mass (r, u, k) (or a chi-square
#: item: its NIS as r), a NIS to turn into a mass, a common-shift test to turn into one
EV_MASS, EV_NIS, EV_SHIFT = 0, 1, 2
#: the columns of a record's values: the chi-square tails ``chdtrc(dof_a, x_a)`` and
#: ``chdtrc(dof_b, x_b)`` it needs (a NIS and its dof; a shift test's NIS (2 dof) and the sum
#: of its items' NIS (2 x items dof)), the mass's strength and p-value gate, the shift
#: test's items, and a ready mass
_XA, _DOFA, _XB, _DOFB, _STRENGTH, _LOW, _ITEMS, _R, _U, _K = range(10)
EV_COLUMNS = 10


@njit(cache=True)
def _record(ev, e, i, j, code, kind, xa, dofa, xb, dofb, strength, low, items, r, u, k):
    """Evidence record ``e`` (the trust's item code ``code``; ``kind`` one of ``EV_*``)."""
    pairs, codes, kinds, values = ev
    pairs[e, 0], pairs[e, 1], codes[e], kinds[e] = i, j, code, kind
    v = values[e]
    v[_XA], v[_DOFA], v[_XB], v[_DOFB], v[_STRENGTH], v[_LOW], v[_ITEMS] = xa, dofa, xb, dofb, strength, low, items
    v[_R], v[_U], v[_K] = r, u, k
    return e + 1


@njit(cache=True)
def evidence_quantiles(kinds, values, tails):
    """Step 2 of turning the records into masses (:func:`add_evidence`): for each
    common-shift record, ``max(p, 1e-300)`` of its test's p-value (``ShiftTest.p``:
    ``estimators.shift._shift_p``, from ``tails`` (E, 2) its two chi-square tails
    ``chdtrc`` of the record's columns, a and b); 1.0 for the others. The caller takes
    ``chdtri(2, q)`` (``chi2_isf``) and its ``chdtrc(2, .)``."""
    q = np.ones(len(kinds))
    for e in range(len(kinds)):
        if kinds[e] == EV_SHIFT:
            v = values[e]
            p = 1.0 if v[_XA] < 0 else tails[e, 0]
            if v[_ITEMS] != 1.0:
                p = _lo(1.0, 2.0 * _lo(p, 1.0 if v[_XB] < 0 else tails[e, 1]))
            q[e] = _hi(p, 1e-300)
    return q


@njit(cache=True)
def _p_mass(p, strength, low):
    """:func:`estimators.trust.evidence_from_nis` of a NIS whose tail probability is ``p``
    (support 0.9): (r, u, k)."""
    if p < low:
        r, u, k, _ = clip_mass(0.0, strength * (1.0 - p / low))
    else:
        r, u, k, _ = clip_mass(strength * 0.9 * (p - low) / (1.0 - low), 0.0)
    return r, u, k


@njit(cache=True)
def add_evidence(pairs, codes_in, kinds, values, tails, c, d, time, win):
    """The records into the trust's windows ``win`` (times, codes, values, count, cache,
    stale) at ``time``, in order (``_PairWindows.add``): a mass as it is, a NIS by its tail
    ``tails[:, 0]`` (``chi2_sf``), a common-shift test by the tail ``d`` of ``c`` = chi2_isf of its
    p-value (:func:`evidence_quantiles`), each as ``evidence_from_nis`` maps it. False,
    with nothing added, where a pair might lack room (fewer than ``len(pairs)`` free items:
    the caller grows the windows, ``_PairWindows.reserve``, and calls again)."""
    times, codes, vals, count, cache, stale = win
    if _most(count) + len(pairs) > times.shape[2]:
        return False
    for e in range(len(pairs)):
        i, j = pairs[e, 0], pairs[e, 1]
        v = values[e]
        if kinds[e] == EV_NIS:
            r, u, k = _p_mass(1.0 if v[_XA] < 0 else tails[e, 0], v[_STRENGTH], v[_LOW])
        elif kinds[e] == EV_SHIFT:
            r, u, k = _p_mass(1.0 if c[e] < 0 else d[e], v[_STRENGTH], v[_LOW])
        else:
            r, u, k = v[_R], v[_U], v[_K]
        n = count[i, j]
        times[i, j, n], codes[i, j, n] = time, codes_in[e]
        vals[i, j, n, 0], vals[i, j, n, 1], vals[i, j, n, 2] = r, u, k
        count[i, j] = n + 1
        cache[i, j, 3] = np.nan
        stale[i, j] = True
    return True


@njit(cache=True)
def _most(count):
    """The largest entry of the (n, n) item counts (0 for none)."""
    top = 0
    for i in range(count.shape[0]):
        for j in range(count.shape[1]):
            top = max(top, count[i, j])
    return top


# ---------------------------------------------------------------------- the common-shift windows
@njit(cache=True)
def shift_window_add(i, j, time, window, d, S, C, gate, sh_t, sh_d, sh_S, sh_count):
    """``ShiftWindows.add``: drop pair (i, j)'s items older than ``time - window``, append
    ``d`` (k, 2), ``S`` (k, 2, 2) at ``time`` (the caller made room) and test all of them
    (:func:`~estimators.kernels.shift_test` with common part ``C``, outlier ``gate``).

    Returns:
        (shift (2,), cov (2, 2), nis, total, items kept): the statistics of
        :func:`~estimators.shift.common_shift_test` (its p-value comes from them).
    """
    kept, _ = _drop_before(i, j, time - window, sh_t, sh_count, sh_d, sh_S)
    for m in range(len(d)):
        sh_t[i, j, kept] = time
        sh_d[i, j, kept] = d[m]
        sh_S[i, j, kept] = S[m]
        kept += 1
    sh_count[i, j] = kept
    return shift_test(sh_d[i, j, :kept].copy(), sh_S[i, j, :kept].copy(), C.copy(), gate)


# ---------------------------------------------------------------------- the step's reports
#: a received message as one row of floats (``FusedEKFBelief._message_row``): time, ball age,
#: position sigma, sender, has ball, number of robots, pose (3), pose_cov (9), ball (4),
#: ball_cov (16), then per robot (at most 15) x, y, its covariance (4) and team
ROW_HEAD, ROW_ROBOT = 38, 7
#: robots a message row holds (a message reports at most 15) and common-shift items a report may add
ROW_ROBOTS = 15
SHIFT_ITEMS_PER_REPORT = ROW_ROBOTS + 2
ROW_WIDTH = ROW_HEAD + ROW_ROBOTS * ROW_ROBOT


@njit(cache=True)
def _unpack(row):
    """The fields of a message row (:data:`ROW_WIDTH`): (pose (3,), pose_cov (3, 3), ball
    (1, 4), ball_cov (1, 4, 4), robots' positions (m, 2), covariances (m, 2, 2), teams (m,))."""
    pose, pose_cov = row[6:9].copy(), np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            pose_cov[a, b] = row[9 + 3 * a + b]
    ball, ball_cov = np.empty((1, 4)), np.empty((1, 4, 4))
    for a in range(4):
        ball[0, a] = row[18 + a]
        for b in range(4):
            ball_cov[0, a, b] = row[22 + 4 * a + b]
    m = int(row[5])
    pos, cov, team = np.empty((m, 2)), np.empty((m, 2, 2)), np.empty(m, dtype=np.int64)
    for r in range(m):
        o = ROW_HEAD + ROW_ROBOT * r
        pos[r, 0], pos[r, 1] = row[o], row[o + 1]
        cov[r, 0, 0], cov[r, 0, 1], cov[r, 1, 0], cov[r, 1, 1] = row[o + 2], row[o + 3], row[o + 4], row[o + 5]
        team[r] = int(row[o + 6])
    return pose, pose_cov, ball, ball_cov, pos, cov, team

#: the float parameters of :func:`keep_reports`, in order
KEEP_FLOATS = ("now", "dt", "put_back_time", "localisation_strength", "jump_strength", "max_forward", "evidence_p",
               "seen_strength", "tracks_strength", "shift_strength", "shift_evidence_p", "shift_window", "walk_sigma",
               "evidence_age", "max_off", "max_range", "shift_radius", "cov_scale", "item_var", "outlier_gate",
               "deceleration", "stop_speed", "stop_speed2", "spread", "half_length", "half_width", "no_track_nis")
#: assessment codes of :func:`keep_reports`
ASSESS_NONE, ASSESS_DS, ASSESS_CHI2 = 0, 1, 2
_KIND_BALL, _KIND_SEEN, _KIND_LOC, _KIND_JUMP, _KIND_TRACKS, _KIND_SHIFT = 0, 1, 2, 3, 4, 5


@njit(cache=True)
def _evidence(ev, e, i, j, kind, nis, dof, strength, f, assess):
    """``FusedEKFBelief._evidence`` of a NIS, recorded: a chi-square item, or the NIS of a
    mass. -1 where it is not >= 0 (the Python form raises), else the next record's index."""
    if not nis >= 0:
        return -1
    if assess == ASSESS_CHI2:
        return _record(ev, e, i, j, dof, EV_MASS, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, nis, 0.0, 0.0)
    return _record(ev, e, i, j, kind, EV_NIS, nis, float(dof), 0.0, 1.0, strength, f[6], 0.0, 0.0, 0.0, 0.0)


@njit(cache=True)
def keep_reports(reports, msgs, rep, prev, ctx, ball_Q, f, flags, ev, shifts):
    """``FusedEKFBelief._keep_report`` and ``_assess_report`` (which document them) of every
    report accepted this step, in order, on the wrapper's arrays in place.

    Args:
        reports: (R, 2) int64 receiver, index of its message in ``msgs`` (its ball is
            propagated ``round((now - time) / dt)`` steps).
        msgs: (M, :data:`ROW_WIDTH`) the step's messages as rows.
        rep: the report arrays (rep_ok, rep_time, rep_pose, rep_pose_cov, rep_ball_ok,
            rep_ball, rep_ball_P, rep_ball_seen, miss, rep_opp_n, rep_opp_x, rep_opp_P,
            opp_valid, new).
        prev: (ok (N, N) bool, time (N, N), xy (N, N, 2)) each pair's previous report's pose.
        ctx: the receivers' estimates (loc_x, loc_P, heads, mate, usable_last, alive,
            confirmed, team, age, mean, cov, ball exists, ball x, ball P).
        ball_Q: (Q_free, Q_contact, Q_stopped, cap, half extent) of the ball propagation.
        f: the float parameters :data:`KEEP_FLOATS`.
        flags: (assessment code, with_shift, with_ball) int64.
        ev: (pairs (E, 2) int64, codes (E,) int64, kinds (E,) int64, values (E, EV_COLUMNS))
            the evidence records, in the order the trust receives them (``EV_*``; at least
            five per report; :func:`add_evidence` turns them into masses); shifts: (times,
            d, S, count) of the common-shift windows.

    Returns:
        (status, records, evidence added, needs): status -1, or the index of the report
        whose evidence NIS was not >= 0 (the Python form raises there), or -2 with nothing
        done where a common-shift pair might lack room (fewer than 17 free items per
        report: the caller grows the windows, ``ShiftWindows.arrays``, and calls again);
        the number of records; what :func:`add_evidence` needs of the records: 0 nothing
        (masses only), 1 the first chi-square tail (NIS records), 2 everything
        (common-shift records).
    """
    (rep_ok, rep_time, rep_pose, rep_pose_cov, rep_ball_ok, rep_ball, rep_ball_P, rep_ball_seen, miss, rep_opp_n,
     rep_opp_x, rep_opp_P, opp_valid, new) = rep
    prev_ok, prev_t, prev_xy = prev
    loc_x, loc_P, heads, mate, usable_last, alive, confirmed, team, age, mean, cov, b_exists, b_x, b_P = ctx
    Q_free, Q_contact, Q_stopped, cap, half = ball_Q
    sh_t, sh_d, sh_S, sh_count = shifts
    assess, with_shift, with_ball = flags[0], flags[1] != 0, flags[2] != 0
    now, dt = f[0], f[1]
    if _most(sh_count) + SHIFT_ITEMS_PER_REPORT * len(reports) > sh_t.shape[2]:
        return -2, 0, False, 0
    touched = np.zeros(0, dtype=np.bool_)
    added = False
    e = 0
    for q in range(len(reports)):
        i, m = reports[q, 0], reports[q, 1]
        row = msgs[m]
        j, t = int(row[3]), row[0]
        steps = int(np.rint((now - t) / dt))  # Python's round: half to even
        pose, pose_cov, ball, ball_cov, r_pos, r_cov, r_team = _unpack(row)
        if rep_ok[i, j]:
            prev_ok[i, j], prev_t[i, j] = True, rep_time[i, j]
            prev_xy[i, j, 0], prev_xy[i, j, 1] = rep_pose[i, j, 0], rep_pose[i, j, 1]
        rep_ok[i, j], rep_time[i, j] = True, t
        rep_pose[i, j] = pose
        rep_pose_cov[i, j] = pose_cov
        has_ball = row[4] != 0
        rep_ball_ok[i, j] = has_ball
        miss[i, j] = 0
        if has_ball:
            x, P = ball, ball_cov
            for _ in range(steps):
                x, P = ball_propagate(x, P, touched, False, dt, f[20], f[21], f[22], Q_free, Q_contact, Q_stopped, f[23],
                                      cap, half)
            rep_ball[i, j], rep_ball_P[i, j] = x[0], P[0]
            rep_ball_seen[i, j] = t - row[1]
            if t < f[2] - 1e-9:  # made before the referee put the ball back: EKFBelief._put_back, at_rest
                hl, hw = f[24], f[25]
                bx, by = rep_ball[i, j, 0], rep_ball[i, j, 1]
                if hw - abs(by) < hl - abs(bx):  # nearer a touch line than a goal line
                    px, py = _lo(_hi(bx, -hl), hl), np.sign(by) * hw
                else:
                    px, py = np.sign(bx) * hl, _lo(_hi(by, -hw), hw)
                vx, vy = rep_ball_P[i, j, 0, 0] + 0.01, rep_ball_P[i, j, 1, 1] + 0.01
                rep_ball[i, j] = 0.0
                rep_ball[i, j, 0], rep_ball[i, j, 1] = px, py
                rep_ball_P[i, j] = 0.0
                rep_ball_P[i, j, 0, 0], rep_ball_P[i, j, 1, 1] = vx, vy
                rep_ball_P[i, j, 2, 2] = rep_ball_P[i, j, 3, 3] = 1e-4
        n = 0
        for s in range(len(r_team)):
            if r_team[s] <= 0:
                rep_opp_x[i, j, n] = r_pos[s]
                rep_opp_P[i, j, n] = r_cov[s]
                n += 1
        rep_opp_n[i, j] = n
        opp_valid[i] = False
        new[i, j] = True
        if assess == ASSESS_NONE:
            continue
        # _assess_report
        sigma = row[2]
        lr, lu, lk = localisation_mass(sigma, 0.15, 0.6, f[3])
        if lu > 0:  # a small sigma says little: a mislocalised robot is often confident
            added = True  # (_evidence marks the evidence even where the chi-square baseline skips it)
            if assess == ASSESS_DS:
                e = _record(ev, e, i, j, _KIND_LOC, EV_MASS, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, lr, lu, lk)
        if prev_ok[i, j]:
            added = True
            if assess == ASSESS_DS:
                allowed = f[5] * (t - prev_t[i, j]) + 3 * sigma + 0.3
                jr, ju, jk = jump_mass(hypot(pose[0] - prev_xy[i, j, 0], pose[1] - prev_xy[i, j, 1]), allowed,
                                       f[4])
                e = _record(ev, e, i, j, _KIND_JUMP, EV_MASS, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, jr, ju, jk)
        seen, seen_nis, mates, mates_nis, d, S, C = report_evidence(
            i, j, now, t, pose, pose_cov, r_pos, r_cov, r_team, loc_x, loc_P, heads, mate,
            rep_ok, usable_last, rep_pose, rep_pose_cov, rep_time, alive, confirmed, team, age, mean, cov,
            rep_ball_ok[i, j], rep_ball_seen[i, j], rep_ball[i, j], rep_ball_P[i, j], b_exists[i], b_x[i], b_P[i],
            f[12], f[13], f[14], f[15], f[16], with_shift, with_ball, f[17], f[18], 2.0)
        if seen >= 0:
            added = True
            e = _evidence(ev, e, i, j, _KIND_SEEN, f[26] if seen == 0 else seen_nis, 2, f[7], f, assess)
            if e < 0:
                return q, 0, added, 0
        if mates:
            added = True
            e = _evidence(ev, e, i, j, _KIND_TRACKS, mates_nis, 2 * mates, f[8], f, assess)
            if e < 0:
                return q, 0, added, 0
        if len(d):
            added = True
            _, _, nis_t, total, k = shift_window_add(i, j, now, f[11], d, S, C, f[19], sh_t, sh_d, sh_S, sh_count)
            e = _record(ev, e, i, j, _KIND_SHIFT, EV_SHIFT, nis_t, 2.0, total, 2.0 * k, f[9], f[10], float(k), 0.0, 0.0,
                        0.0)
    kinds = ev[2]
    needs = 0
    for r in range(e):
        needs = max(needs, 2 if kinds[r] == EV_SHIFT else (1 if kinds[r] == EV_NIS else 0))
    return -1, e, added, needs
