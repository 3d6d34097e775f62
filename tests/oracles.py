"""The numpy implementations the compiled kernels replaced, kept as the kernels' oracles.

``tests/estimators/test_kernels.py`` holds the kernels to these (and to the numpy bank
functions of :mod:`estimators.bank`) bit for bit on random inputs.
"""

from __future__ import annotations

import math

import numpy as np

from estimators.bank import cap_covariance, mahalanobis2, symmetrize
from estimators.models import ball_process_noise
from robocup_env.camera import range_sigma
from robocup_env.geometry import wrap_angle
from robocup_env.spaces import CameraSlot as C


def batch_range_bearing(poses: np.ndarray, points: np.ndarray):
    """Predicted (r, b) and Jacobian wrt pose of field points.

    Args:
        poses: (N, 3).
        points: (N, K, 2) field points per robot, or (N, 2): one point per pose.

    Returns:
        zhat (..., 2), H (..., 2, 3) in the shape of ``points``.
    """
    if points.ndim > poses.ndim:
        poses = poses[:, None]
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    q = np.maximum(dx * dx + dy * dy, 1e-12)
    r = np.sqrt(q)
    zhat = np.empty(points.shape)
    zhat[..., 0], zhat[..., 1] = r, wrap_angle(np.arctan2(dy, dx) - poses[..., 2])
    H = np.zeros(points.shape[:-1] + (2, 3))
    H[..., 0, 0], H[..., 0, 1] = -dx / r, -dy / r
    H[..., 1, 0], H[..., 1, 1], H[..., 1, 2] = dy / q, -dx / q, -1.0
    return zhat, H


def batch_detection_to_field(poses: np.ndarray, pose_P: np.ndarray, z: np.ndarray, R: np.ndarray):
    """Field positions (N, K, 2) and covariances (N, K, 2, 2) of range/bearing detections.

    C = J_z R J_z' + J_p P J_p' (measurement noise plus the robot's pose uncertainty).
    ``R`` is (N, K, 2, 2), or (N, K, 2) range and bearing variances (independent).
    The heading column of J_p equals the bearing column j of J_z, so
    J_p P J_p' = P_xy + j m' + m j' + P_tt j j' with m = P[:2, 2].
    """
    r, b = z[..., 0], z[..., 1]
    a = poses[:, None, 2] + b
    c, s = np.cos(a), np.sin(a)
    rc, rs = r * c, r * s
    p = np.empty(z.shape)
    p[..., 0], p[..., 1] = poses[:, None, 0] + rc, poses[:, None, 1] + rs
    Jz = np.empty(z.shape[:-1] + (2, 2))
    Jz[..., 0, 0], Jz[..., 0, 1], Jz[..., 1, 0], Jz[..., 1, 1] = c, -rs, s, rc
    JzR = Jz * R[..., None, :] if R.shape == z.shape else Jz @ R
    j = Jz[..., :, 1]
    jm = j[..., :, None] * pose_P[:, None, None, :2, 2]
    C = JzR @ Jz.swapaxes(-1, -2) + pose_P[:, None, :2, :2] + jm + jm.swapaxes(-1, -2)
    C += pose_P[:, None, 2, 2, None, None] * (j[..., :, None] * j[..., None, :])
    return p, C


def associate(x, P, pc, lm_xy, lm_type, camera_range=None):
    """``SelfLocalizer.associate`` before the kernels: (owner, landmark, y, H, r, d2)."""
    oi, sj = pc.lm_seen.nonzero()
    z = pc.lm_z[oi, sj]
    r = pc.lm_var[oi, sj]
    ids = pc.lm_id[oi, sj]
    need = ids < 0
    if need.any():
        q = need.nonzero()[0]
        L = len(lm_xy)
        zh, Hl = batch_range_bearing(x[oi[q]], np.broadcast_to(lm_xy, (len(q), L, 2)))
        Sl = Hl @ P[oi[q], None] @ Hl.swapaxes(-1, -2)
        Sl[..., 0, 0] += r[q, None, 0]
        Sl[..., 1, 1] += r[q, None, 1]
        yl = z[q, None, :] - zh
        yl[..., 1] = wrap_angle(yl[..., 1])
        d2l = np.where(pc.lm_type[oi[q], sj[q]][:, None] == lm_type[None, :], mahalanobis2(yl, Sl), np.inf)
        ids[q] = np.argmin(d2l, axis=1)
    zh, H = batch_range_bearing(x[oi], lm_xy[ids])
    if camera_range is not None:
        r[:, 0] = range_sigma(zh[:, 0], *camera_range) ** 2
    y = z - zh
    y[:, 1] = wrap_angle(y[:, 1])
    S = H @ P[oi] @ H.swapaxes(-1, -2)
    S[:, 0, 0] += r[:, 0]
    S[:, 1, 1] += r[:, 1]
    return oi, ids, y, H, r, mahalanobis2(y, S)


# ---------------------------------------------------------------------- belief vectors
_TRIU = {k: np.triu_indices(k, 1) for k in (2, 3, 4)}


def _sd_corr(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Standard deviations (n, k) and correlations (n, k (k - 1) / 2) of covariances (n, k, k)."""
    k = cov.shape[-1]
    sd = np.sqrt(np.maximum(np.diagonal(cov, axis1=-2, axis2=-1), 0.0))
    i, j = _TRIU[k]
    den = sd[:, i] * sd[:, j]
    den[den == 0.0] = np.inf
    return sd, cov[:, i, j] / den


def _rotated(cov: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Covariances (n, k, k) seen in frames turned by R(-theta): ``B C B^T``."""
    k = cov.shape[-1]
    b = np.zeros((len(c), k, k))
    for q in range(0, k - 1, 2):
        b[:, q, q] = b[:, q + 1, q + 1] = c
        b[:, q, q + 1] = s
        b[:, q + 1, q] = -s
    if k % 2:
        b[:, -1, -1] = 1.0
    return b @ cov @ b.transpose(0, 2, 1)


def encode_arrays(lay, observer, self_mean, self_cov, self_age, ball_present, ball_mean, ball_cov, ball_age,
                  owner, slot, mean, cov, age) -> np.ndarray:
    """``BeliefLayout.encode_arrays`` of layout ``lay`` in numpy (every slot >= 0)."""
    n = len(self_mean)
    p, t = lay.position_scale, lay.max_age
    self_mean = np.asarray(self_mean, dtype=np.float64)
    self_cov = np.asarray(self_cov, dtype=np.float64)
    sign = lay.sign[np.asarray(observer, dtype=np.int64)]
    robot = lay.frame == "robot"
    if robot:
        c, s = np.cos(self_mean[:, 2]), np.sin(self_mean[:, 2])
        origin = self_mean[:, :2]
        self_cov = _rotated(self_cov, c, s)
    else:
        c, s, origin = sign, np.zeros(n), np.zeros((n, 2))
    out = np.zeros((n, lay.size))
    k = 0
    if not robot:
        out[:, 0] = c * self_mean[:, 0] / p
        out[:, 1] = c * self_mean[:, 1] / p
        k = 2
    heading = self_mean[:, 2] + np.where(sign < 0, np.pi, 0.0)
    out[:, k] = np.cos(heading)
    out[:, k + 1] = np.sin(heading)
    sd, r = _sd_corr(self_cov)
    if not robot:
        r[:, 1:] *= sign[:, None]
    out[:, k + 2:k + 4] = sd[:, :2] / p
    out[:, k + 4] = sd[:, 2] / np.pi
    out[:, k + 5:k + 8] = r
    out[:, k + 8] = np.minimum(self_age, t) / t
    if robot:
        gx = sign[:, None] * lay.goal_points[None, :, 0] - origin[:, :1]
        gy = sign[:, None] * lay.goal_points[None, :, 1] - origin[:, 1:]
        out[:, lay.SELF:lay.SELF + 6:2] = (c[:, None] * gx + s[:, None] * gy) / p
        out[:, lay.SELF + 1:lay.SELF + 6:2] = (-s[:, None] * gx + c[:, None] * gy) / p
    _encode_ball(lay, out, c, s, origin, np.asarray(ball_present, dtype=bool), np.asarray(ball_mean, dtype=np.float64),
                 np.asarray(ball_cov, dtype=np.float64), np.asarray(ball_age, dtype=np.float64))
    if len(owner):
        owner = np.asarray(owner, dtype=np.int64)
        co, so = c[owner], s[owner]
        d = np.asarray(mean, dtype=np.float64) - origin[owner]
        cov = np.asarray(cov, dtype=np.float64)
        sd, r = _sd_corr(_rotated(cov, co, so) if robot else cov)
        rows = np.empty((len(owner), lay.OTHER))
        rows[:, 0] = 1.0
        rows[:, 1] = (co * d[:, 0] + so * d[:, 1]) / p
        rows[:, 2] = (-so * d[:, 0] + co * d[:, 1]) / p
        rows[:, 3:5] = sd / p
        rows[:, 5] = r[:, 0]
        rows[:, 6] = np.minimum(age, t) / t
        cols = (lay._other0 + lay.OTHER * np.asarray(slot, dtype=np.int64))[:, None] + np.arange(lay.OTHER)
        out[owner[:, None], cols] = rows
    np.clip(out, lay.low, lay.high, out=out)
    return out.astype(np.float32)


def _encode_ball(lay, out, c, s, origin, present, mean, cov, age) -> None:
    if not present.any():
        return
    p, v, t = lay.position_scale, lay.speed_scale, lay.max_age
    rows = np.flatnonzero(present)
    c, s, origin, mean, cov, age = c[rows], s[rows], origin[rows], mean[rows], cov[rows], age[rows]
    vel_known = np.isfinite(cov[:, 2, 2]) & np.isfinite(cov[:, 3, 3])
    if not vel_known.all():
        cov = cov.copy()
        cov[~vel_known, 2:, :] = 0.0
        cov[~vel_known, :, 2:] = 0.0
    if lay.frame == "robot":
        cov = _rotated(cov, c, s)
    sd, r = _sd_corr(cov)
    d = mean[:, :2] - origin
    vx, vy = mean[:, 2] * vel_known, mean[:, 3] * vel_known
    block = np.empty((len(rows), lay.BALL))
    block[:, 0] = 1.0
    block[:, 1] = (c * d[:, 0] + s * d[:, 1]) / p
    block[:, 2] = (-s * d[:, 0] + c * d[:, 1]) / p
    block[:, 3] = (c * vx + s * vy) / v
    block[:, 4] = (-s * vx + c * vy) / v
    block[:, 5] = vel_known
    block[:, 6:8] = sd[:, :2] / p
    block[:, 8:10] = sd[:, 2:] / v
    block[:, 10:16] = r
    block[:, 16] = np.minimum(age, t) / t
    out[rows, lay._ball0:lay._ball0 + lay.BALL] = block


def rank_in_groups(groups: np.ndarray) -> np.ndarray:
    """Position of each element within its run of equal values in a sorted (m,) array
    ([0, 0, 3, 3, 3, 5] -> [0, 1, 0, 1, 2, 0])."""
    first = np.ones(len(groups), dtype=bool)
    first[1:] = groups[1:] != groups[:-1]
    idx = np.arange(len(groups))
    return idx - np.maximum.accumulate(np.where(first, idx, 0))


def encode_picture(lay, pic) -> np.ndarray:
    """``BeliefLayout.encode_picture`` of layout ``lay`` in numpy."""
    n = len(pic.self_mean)
    mate = pic.team > 0
    slot = np.full(len(pic.owner), -1)
    if mate.any():
        slot[mate] = lay._mate_slots[pic.owner[mate], pic.ident[mate]]
    opp = ~mate
    if opp.any():
        rows = opp.nonzero()[0]
        d = pic.mean[rows] - pic.self_mean[pic.owner[rows], :2]
        order = rows[np.lexsort((d[:, 0] ** 2 + d[:, 1] ** 2, pic.owner[rows]))]
        rank = rank_in_groups(pic.owner[order])
        keep = rank < lay.opponent_slots
        slot[order[keep]] = lay.mate_slots + rank[keep]
    use = slot >= 0
    return encode_arrays(lay, np.arange(n), pic.self_mean, pic.self_cov, pic.self_age, pic.ball_exists, pic.ball_mean,
                         pic.ball_cov, pic.ball_age, pic.owner[use], slot[use], pic.mean[use], pic.cov[use],
                         pic.age[use])[:n]


# ---------------------------------------------------------------------- walk commands
def walk_command(config, act: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The env's executed walk commands (N, 3) and walking flags (N,) in numpy."""
    rc, nc = config.robot, config.noise
    cmd = np.empty((len(act), 3))
    cmd[:, 0] = np.where(act[:, 0] >= 0, act[:, 0] * rc.max_forward, act[:, 0] * rc.max_backward)
    cmd[:, 1] = act[:, 1] * rc.max_sideways
    cmd[:, 2] = act[:, 2] * rc.max_turn
    moving = (cmd != 0.0).any(axis=1, keepdims=True)
    sig = np.array([nc.motion_sigma_xy, nc.motion_sigma_xy, nc.motion_sigma_theta])
    cmd = cmd + moving * sig * z[:, :3]
    low = np.array([-rc.max_backward, -rc.max_sideways, -rc.max_turn])
    high = np.array([rc.max_forward, rc.max_sideways, rc.max_turn])
    walk = np.minimum(np.maximum(cmd, low), high)
    return walk, (walk != 0.0).any(axis=1)


# ---------------------------------------------------------------------- ball prediction
def batch_ball_predict(x: np.ndarray, dt: float, decel: float, stop_speed: float,
                       vel_var: np.ndarray | None = None):
    """Vectorised rolling/stopped prediction: x (N, 4) -> (x', F (N, 4, 4), stopped (N,)).

    The stopped model applies where the speed is below ``stop_speed`` and, if the largest
    velocity variance ``vel_var`` (N,) is given, the velocity is known that well.
    Both velocity blocks of F have the form a I + b v v' / |v| (``U``): while the ball
    rolls through the step, d(pos)/dv = (dt - k / |v|) I + (k / |v|^2) U with
    k = decel dt^2 / 2 and d(vel)/dv = (1 - decel dt / |v|) I + (decel dt / |v|^2) U; when
    it stops within the step, d(pos)/dv = (|v| I + U) / (2 decel) and d(vel)/dv = 0.
    """
    vel = x[:, 2:4]
    v = np.hypot(vel[:, 0], vel[:, 1])
    stopped = v < stop_speed if vel_var is None else (v < stop_speed) & (vel_var < stop_speed ** 2)
    safe = np.maximum(v, 1e-12)
    t = np.minimum(dt, safe / decel)
    dist = safe * t - 0.5 * decel * t * t
    u = vel / safe[:, None]
    x_new = np.empty_like(x)
    x_new[:, :2] = x[:, :2] + u * dist[:, None]
    x_new[:, 2:] = u * np.maximum(safe - decel * t, 0.0)[:, None]
    rolls = safe > decel * dt
    k = 0.5 * decel * dt * dt
    ap = np.where(rolls, dt - k / safe, safe / (2 * decel))
    bp = np.where(rolls, k / safe ** 2, 1.0 / (2 * decel))
    av = np.where(rolls, 1.0 - decel * dt / safe, 0.0)
    bv = np.where(rolls, decel * dt / safe ** 2, 0.0)
    U = vel[:, :, None] * u[:, None, :]  # v v' / |v|
    F = np.zeros((len(x), 4, 4))
    F[:, 0, 0] = F[:, 1, 1] = 1.0
    F[:, 0:2, 2:4] = bp[:, None, None] * U
    F[:, 2:4, 2:4] = bv[:, None, None] * U
    F[:, 0, 2] += ap
    F[:, 1, 3] += ap
    F[:, 2, 2] += av
    F[:, 3, 3] += av
    # stopped model: keep position, velocity zero
    if stopped.any():
        x_new[stopped, :2] = x[stopped, :2]
        x_new[stopped, 2:] = 0.0
        F[stopped, :, 2:4] = 0.0
    return x_new, F, stopped


def ball_propagate(tracker, x: np.ndarray, P: np.ndarray, dt: float, contact: np.ndarray | None = None):
    """``BallTracker.propagate`` in numpy (``tracker`` gives the parameters)."""
    p = tracker.params
    vel_var = np.maximum(P[:, 2, 2], P[:, 3, 3])
    if contact is not None:
        vel_var = np.where(contact, np.inf, vel_var)
    x_new, F, stopped = batch_ball_predict(x, dt, p.deceleration, p.stop_speed, vel_var)
    Q_free, Q_contact, Q_stopped = ball_process_noise(dt, p.accel_sigma, p.contact_accel_sigma, p.stopped_position_sigma,
                                                      p.stopped_sigma)
    Q = Q_free if contact is None else np.where(contact[:, None, None], Q_contact, Q_free)
    P_new = F @ P @ F.swapaxes(-1, -2) + np.where(stopped[:, None, None], Q_stopped, Q)
    P_new[:, 0, 0] += p.unseen_move_rate * dt
    P_new[:, 1, 1] += p.unseen_move_rate * dt
    lim = np.asarray(p.field_half_extent, dtype=float)
    out = np.abs(x_new[:, :2]) > lim
    if out.any():
        x_new[:, :2] = np.minimum(np.maximum(x_new[:, :2], -lim), lim)
        x_new[:, 2:] = np.where(out, 0.0, x_new[:, 2:])
    return x_new, cap_covariance(symmetrize(P_new), tracker._cap)


def propagate_reports(tracker, rep_ok, rep_ball, rep_P, poses, rep_pose, known, mean, alive, told_ok, told_ball, told_P,
                      dt, reach):
    """The numpy form of ``FusedEKFBelief._propagate_reports`` and ``SendPolicy.propagate``
    (what :func:`estimators.kernels.propagate_reports` replaced), in place: the contact
    check of every held reported ball, then :func:`ball_propagate` of the held reported
    and told balls."""
    oi, oj = np.nonzero(rep_ok)
    ball = rep_ball[oi, oj, :2]
    near = np.hypot(*(poses[oi, :2] - ball).T) < reach
    near |= ((np.hypot(*(rep_pose[oi, :, :2] - ball[:, None]).transpose(2, 0, 1)) < reach) & known[oi]).any(axis=1)
    near |= ((np.hypot(*(mean[oi] - ball[:, None]).transpose(2, 0, 1)) < reach) & alive[oi]).any(axis=1)
    rep_ball[oi, oj], rep_P[oi, oj] = ball_propagate(tracker, rep_ball[oi, oj], rep_P[oi, oj], dt, near)
    told_ball[told_ok], told_P[told_ok] = ball_propagate(tracker, told_ball[told_ok], told_P[told_ok], dt)
    return near


def fused_message(w, i: int, now: float):
    """``FusedEKFBelief._message`` (what ``_message_fields`` with the compiled
    :func:`estimators.kernels.message_rows` replaced): robot ``i``'s estimates of wrapper
    ``w`` as a TeamMessage, named teammates first, then the others nearest first."""
    from estimators.messages import RobotReport, TeamMessage
    loc, balls, tb = w.localizer, w.balls, w.tracks
    good = np.flatnonzero(tb.alive[i] & tb.confirmed[i])
    mates = [k for k in good if tb.team[i, k] > 0 and tb.ident[i, k] >= 0]
    others = sorted((k for k in good if tb.team[i, k] <= 0), key=lambda k: float(np.hypot(*(tb.mean[i, k] - loc.x[i, :2]))))
    robots = tuple(RobotReport(tb.mean[i, k], tb.cov[i, k], 1 if tb.team[i, k] > 0 else (-1 if tb.team[i, k] < 0 else 0),
                               int(tb.ident[i, k])) for k in mates + others)
    has_ball = bool(balls.exists[i])
    return TeamMessage(i, 0 if w.team_signs[i] > 0 else 1, now, int(w._seq[i]), loc.x[i], loc.P[i],
                       balls.x[i] if has_ball else None, balls.P[i] if has_ball else None,
                       float(balls.age[i]) if has_ball else 0.0, robots)


def drop_missed(rep_ok, rep_ball, rep_P, rep_seen, cols, own_x, own_P, updated, exists, miss, poses, heads, mean, alive,
                floats, max_misses):
    """``FusedEKFBelief._report_misses``' loop around the compiled ``report_misses`` (what
    :func:`estimators.kernels.drop_missed` replaced), in place; returns the (receiver,
    teammate, recent sighting) rows it visited, in its order."""
    from estimators.kernels import report_misses
    gone = report_misses(rep_ok, rep_ball, rep_P, cols, own_x, own_P, updated, exists, miss, poses, heads, mean, alive,
                         *floats[:4], max_misses)
    out = []
    for k in range(gone.shape[1]):
        j = cols[:, k]
        for i in np.flatnonzero(gone[:, k]):
            out.append((int(i), int(j[i]), int(floats[4] - rep_seen[i, j[i]] <= floats[5])))
            rep_ok[i, j[i]] = False
            miss[i, j[i]] = 0
    return out


def age_reports(w, pc_time, check, dt, known):
    """``FusedEKFBelief._report_misses`` then ``_propagate_reports`` of wrapper ``w`` (what
    :func:`estimators.kernels.age_reports` in ``_age_reports`` replaced): the compiled
    ``drop_missed`` on a camera frame (``check``) and ``propagate_reports`` after the first
    step (``known``: the reports held, ``w.rep_ok`` in the wrapper), in place; returns
    ``drop_missed``'s rows (none unchecked)."""
    from estimators.kernels import drop_missed, propagate_reports
    gone = np.empty((0, 3), dtype=np.int64)
    balls, tb, s = w.balls, w.tracks, w.sender
    if check:
        f = np.array([*w._expected_view(), 9.21, pc_time, w.fusion_params.evidence_age])
        from estimators.fusion import chi2_bound
        f[3] = chi2_bound(2, w.fusion_params.gate_prob)
        gone = drop_missed(w.rep_ball_ok, w.rep_ball, w.rep_ball_P, w.rep_ball_seen, w._mate_cols, balls.x, balls.P,
                           balls.updated, balls.exists, w._miss, w.localizer.x, w._heads, tb.mean, tb.alive, f,
                           int(w.ball_params.max_misses))
    if pc_time > 0:
        f, *rest = balls.roll_constants(dt)
        propagate_reports(w.rep_ball_ok, w.rep_ball, w.rep_ball_P, w.localizer.x, w.rep_pose, known, tb.mean, tb.alive,
                          s.ball_ok, s.ball, s.ball_P, np.append(f, w.ball_params.contact_distance), *rest)
    return gone


def merge_changed(mate, usable, valid, opp_mates, rep_n, rep_x, rep_P, rep_time, walk, gate, set_n, set_x, set_P, set_age,
                  t_ref):
    """The numpy masks of ``FusedEKFBelief._merge_reported`` around the compiled
    ``merge_stale`` (what :func:`estimators.kernels.merge_changed` replaced), in place;
    returns merge_stale's left receivers (all False when nothing was stale)."""
    from estimators.kernels import merge_stale
    mates = mate & usable
    stale = ~valid | (opp_mates != mates).any(axis=1)
    if not stale.any():
        return np.zeros(len(valid), dtype=bool)
    left = merge_stale(stale, mates, rep_n, rep_x, rep_P, rep_time, walk, gate, set_n, set_x, set_P, set_age, t_ref)
    opp_mates[stale] = mates[stale]
    valid[:] = True
    return left


def fuse_ball_sources(x, P, age, ok, fresh_age, gate, prefer=None):
    """The numpy form of :func:`estimators.fusion.fuse_ball_sources` (the oracle of
    ``estimators.kernels.fuse_ball``)."""
    N, S = ok.shape
    eye4 = np.eye(4)
    Pinv = np.linalg.inv(np.where(ok[..., None, None], P, eye4))  # P_s^-1
    info = Pinv @ x[..., None]  # P_s^-1 x_s, (N, S, 4, 1)
    fresh = ok & (age <= fresh_age)
    loo = _leave_one_out(x, P, Pinv, info, fresh)
    # drop the most inconsistent fresh source where it fails the gate (of two equal ones, not the preferred)
    pref = np.zeros((N, S)) if prefer is None else prefer.astype(float)
    bad = np.where(fresh, np.nan_to_num(loo, nan=-np.inf) * (1.0 - 1e-6 * pref), -np.inf)
    worst = np.argmax(bad, axis=1)
    drop = bad[np.arange(N), worst] > gate
    fresh[np.arange(N)[drop], worst[drop]] = False
    # stale rows: covariance intersection of the sources consistent with the most precise one
    tr = np.where(ok, P[..., 0, 0] + P[..., 1, 1], np.inf)
    anchor = np.argmin(tr, axis=1)
    xa, Pa = x[np.arange(N), anchor], P[np.arange(N), anchor]
    d = x[..., :2] - xa[:, None, :2]
    consistent = ok & (mahalanobis2(d, P[..., :2, :2] + Pa[:, None, :2, :2]) <= gate)
    w_ci = np.where(consistent, 1.0 / tr, 0.0)
    w_ci /= np.maximum(w_ci.sum(axis=1, keepdims=True), 1e-300)  # w_s ~ 1 / tr(P_s), sum w = 1
    has_fresh = fresh.any(axis=1)
    w = np.where(has_fresh[:, None], fresh.astype(float), w_ci)  # information sum where fresh, else CI
    used = w > 0
    exists = used.any(axis=1)
    Y = np.einsum("ns,nsij->nij", w, Pinv) + (~exists)[:, None, None] * eye4  # P^-1 = sum w_s P_s^-1
    P_f = symmetrize(np.linalg.inv(Y))
    x_f = (P_f @ np.einsum("ns,nsij->nij", w, info))[..., 0]  # x = P sum w_s P_s^-1 x_s
    age_f = np.where(used, age, np.inf).min(axis=1)
    return x_f, P_f, np.where(exists, age_f, 0.0), exists, used


def _leave_one_out(x, P, Pinv, info, fresh) -> np.ndarray:
    """(N, S) NIS of each source's position against the information sum of the *other*
    fresh sources of its row (NaN where there is no other)."""
    Yall = np.einsum("ns,nsij->nij", fresh.astype(float), Pinv)
    yall = np.einsum("ns,nsij->nij", fresh.astype(float), info)
    Y = Yall[:, None] - np.where(fresh[..., None, None], Pinv, 0.0)  # information of the others
    yv = yall[:, None] - np.where(fresh[..., None, None], info, 0.0)
    others = fresh.sum(axis=1, keepdims=True) - fresh
    has = others > 0
    Y = np.where(has[..., None, None], Y, np.eye(4))
    Po = np.linalg.inv(Y)
    xo = (Po @ yv)[..., 0]
    nis = mahalanobis2(x[..., :2] - xo[..., :2], P[..., :2, :2] + Po[..., :2, :2])
    return np.where(has, nis, np.nan)


def leave_one_out_nis(x, P, fresh):
    """The numpy form of :func:`estimators.fusion.leave_one_out_nis` (``estimators.kernels.ball_loo_nis``)."""
    Pinv = np.linalg.inv(np.where(fresh[..., None, None], P, np.eye(4)))
    return _leave_one_out(x, P, Pinv, Pinv @ x[..., None], fresh)


def extra_opponents(src, mean, cov, age, t_ref, time, walk, max_var, poses, rep_pose, known, owner, team, track_mean,
                    track_cov, gate):
    """The numpy form of ``estimators.kernels.extra_opponents`` (what ``FusedEKFBelief``
    computed receiver by receiver): keep (k,), cov (k, 2, 2), age (k,)."""
    from estimators.fusion import random_walk_position
    keep, C, ages = np.zeros(len(src), dtype=bool), np.empty_like(cov), np.empty_like(age)
    for i in np.unique(src):
        rows = np.flatnonzero(src == i)
        span = time - t_ref[i]
        rm, rc = random_walk_position(mean[rows], cov[rows], span, walk)
        C[rows], ages[rows] = rc, age[rows] + span
        ok = np.maximum(rc[:, 0, 0], rc[:, 1, 1]) <= max_var
        mates = np.vstack([poses[i, :2], rep_pose[i, known[i], :2]])
        ok &= (np.hypot(*(rm[:, None, :] - mates[None]).transpose(2, 0, 1)) >= 0.5).all(axis=1)
        own = (owner == i) & (team <= 0)
        if own.any():
            S = rc[:, None] + track_cov[own][None]
            ok &= ~(mahalanobis2(rm[:, None, :] - track_mean[own][None], S) <= gate).any(axis=1)
        keep[rows] = ok
    return keep, C, ages


def team_picture(reported, rep_pose, rep_pose_cov, rep_time, time, walk, max_var, names_reliable, owner, team, ident,
                 mean, cov, age, ex_src, ex_mean, ex_cov, ex_age):
    """The numpy form of ``estimators.kernels.team_picture`` (what ``FusedEKFBelief._picture`` computed)."""
    from estimators.fusion import random_walk_position
    r_age = time - rep_time
    _, C = random_walk_position(rep_pose[..., :2], rep_pose_cov[..., :2, :2], r_age, walk)
    rep = reported & (np.maximum(C[..., 0, 0], C[..., 1, 1]) <= max_var)
    if names_reliable:
        own = (team > 0) & (ident >= 0)
        tr_own = np.full(rep.shape, np.inf)
        tr_own[owner[own], ident[own]] = cov[own, 0, 0] + cov[own, 1, 1]
        rep &= C[..., 0, 0] + C[..., 1, 1] < tr_own
    ri, rj = np.nonzero(rep)
    keep = (team <= 0) | ~rep[owner, np.maximum(ident, 0)]
    parts = [(owner[keep], team[keep], ident[keep], mean[keep], cov[keep], age[keep]),
             (ri, np.ones(len(ri), dtype=int), rj, rep_pose[ri, rj, :2], C[ri, rj], r_age[ri, rj]),
             (ex_src, np.full(len(ex_src), -1), np.full(len(ex_src), -1), ex_mean, ex_cov, ex_age)]
    out = [np.concatenate(z) for z in zip(*parts)]
    order = np.argsort(out[0], kind="stable")
    return tuple(a[order] for a in out)


# ---------------------------------------------------------------------- the fused wrapper's radio and trust (fused4)
def send_due(now, last_time, told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, remaining, n_team,
             match_seconds, min_interval, max_interval, pose_threshold, ball_threshold):
    """The numpy form of ``estimators.kernels.send_due`` (what ``SendPolicy.due`` computed):
    (priorities (N,), the updated last_time (N,))."""
    last_time = np.where(np.isnan(last_time), now - min_interval, last_time)
    since = now - last_time
    moved = np.hypot(*(pose[:, :2] - told_pose).T) > pose_threshold
    seen_lost = ball_ok != told_ok
    sig = np.sqrt(np.maximum(ball_P[:, 0, 0], ball_P[:, 1, 1]))
    off = np.hypot(*(ball[:, :2] - told_ball[:, :2]).T) > ball_threshold + 2 * sig
    ball_off = ball_ok & told_ok & off
    even = n_team * max(match_seconds - now, 0.0) / np.maximum(remaining, 1)
    heartbeat = since >= np.minimum(np.maximum(even, min_interval), max_interval) - 1e-9
    prio = np.where(seen_lost | ball_off, 3, np.where(moved, 2, np.where(heartbeat, 1, 0)))
    return np.where(since >= min_interval - 1e-9, prio, 0), last_time


def team_fusion(own_exists, own_age, own_x, own_P, rep_ok, usable, rep_seen, rep_x, rep_P, trust, new, floats):
    """The numpy lines of ``FusedEKFBelief._fuse`` around the compiled ``team_ball`` (what
    :func:`estimators.kernels.team_fusion` replaced): (in_belief, x, P, age, any new
    report) and the sources (x, age, ok)."""
    from estimators.kernels import team_ball
    now, keep, fresh, gate, report_sigma = floats.tolist()
    bx, bP, bage, bexists, _, x, age, ok = team_ball(own_exists, own_age, own_x, own_P, rep_ok & usable, rep_seen, rep_x,
                                                     rep_P, trust, now, keep, fresh, gate)
    sig = np.sqrt(np.maximum(bP[:, 0, 0], bP[:, 1, 1]))
    return (bexists & (sig <= report_sigma), bx, bP, bage, bool(new.any())), (x, age, ok)


def send_order(policy, now, prio, team, left, radio_budget):
    """The Python loop of ``FusedEKFBelief._send`` over ``SendPolicy.due``'s priorities
    (what :func:`estimators.kernels.send_order` replaced): the senders in order, each
    team's ``left`` lowered in place per sender."""
    out = []
    for i in np.argsort(-prio, kind="stable"):
        if prio[i] == 0:
            break
        t = team[i]
        if radio_budget - left[t] + 1 > policy.allowance(now, int(prio[i])) or left[t] <= 0:
            continue
        left[t] -= 1
        out.append(int(i))
    return out


def _in_view(loc_x, heads, i, pos, max_off, max_range):
    from robocup_env.geometry import wrap_angle
    pose = loc_x[i]
    d = pos - pose[:2]
    r = float(np.hypot(*d))
    off = abs(float(wrap_angle(np.arctan2(d[1], d[0]) - pose[2] - heads[i])))
    return off < max_off and 0.5 < r < max_range


def report_evidence(i, j, now, msg_time, pose, pose_cov, rob_pos, rob_cov, rob_team, loc_x, loc_P, heads, mate, rep_ok,
                    usable_last, rep_pose, rep_pose_cov, rep_time, alive, confirmed, team, age, mean, cov, ball_ok,
                    ball_seen, ball_x, ball_P, own_exists, own_x, own_P, walk_sigma, evidence_age, max_off, max_range,
                    radius, with_shift, with_ball, cov_scale, item_var, two):
    """The numpy form of ``estimators.kernels.report_evidence`` (what ``FusedEKFBelief._assess_seen``,
    ``_assess_mates_seen`` and ``_assess_shift`` computed)."""
    from estimators.fusion import random_walk_position
    walk = (walk_sigma * (now - msg_time)) ** 2 * np.eye(2)
    # _assess_seen
    seen, seen_nis = -1, 0.0
    pos, pcov = pose[:2], pose_cov[:2, :2] + walk
    viewed = _in_view(loc_x, heads, i, pos, max_off, max_range)
    if viewed:
        k = np.flatnonzero(alive[i] & confirmed[i] & (team[i] >= 0) & (age[i] <= evidence_age))
        seen = 0 if len(k) == 0 else 1
        if seen:
            seen_nis = float(mahalanobis2(mean[i, k] - pos, cov[i, k] + pcov + loc_P[i, :2, :2]).min())
    # _assess_mates_seen
    mates_idx = np.flatnonzero(rob_team > 0)
    mates, mates_nis = len(mates_idx), 0.0
    if mates:
        known = mate[i] & rep_ok[i] & usable_last[i]
        known[j] = False
        ref = np.vstack([loc_x[i, :2], rep_pose[i, known, :2]])
        _, mates_cov = random_walk_position(ref[1:], rep_pose_cov[i, known, :2, :2], now - rep_time[i, known], walk_sigma)
        ref_cov = np.concatenate([loc_P[i, None, :2, :2], mates_cov])
        mates_nis = sum(float(mahalanobis2(ref - rob_pos[r], ref_cov + rob_cov[r] + walk).min()) for r in mates_idx)
    # _assess_shift
    own_cov = loc_P[i, :2, :2]
    d, S = [], []

    def nearest(p, c, ref, ref_cov, radius=np.inf):
        if len(ref) == 0:
            return
        e = p - ref
        k = int(np.argmin(mahalanobis2(e, ref_cov + c)))
        if np.hypot(*e[k]) > radius:
            return
        d.append(e[k])
        S.append(ref_cov[k] + c)

    if with_shift:
        fresh = alive[i] & confirmed[i] & (age[i] <= evidence_age)
        if viewed:
            k = np.flatnonzero(fresh & (team[i] > 0))
            nearest(pos, walk + own_cov, mean[i, k], cov[i, k])
        known = mate[i] & rep_ok[i]
        known[j] = False
        claims = rep_pose[i, known, :2]
        me = loc_x[i, :2]
        for r in range(len(rob_team)):
            p, c = rob_pos[r], rob_cov[r]
            if rob_team[r] > 0:
                if len(claims) == 0 or np.hypot(*(p - me)) < np.hypot(*(claims - p).T).min():
                    nearest(p, c + walk, me[None], own_cov[None], radius)
            elif _in_view(loc_x, heads, i, p, max_off, max_range):
                k = np.flatnonzero(fresh & ((team[i] < 0) if rob_team[r] < 0 else (team[i] <= 0)))
                nearest(p, c + walk + own_cov, mean[i, k], cov[i, k], radius)
        if with_ball and ball_ok and own_exists and now - ball_seen <= evidence_age and np.hypot(*ball_x[2:]) < 0.5:
            nearest(ball_x[:2], ball_P[:2, :2] + own_cov, own_x[None, :2], own_P[None, :2, :2])
    d = np.array(d).reshape(-1, 2)
    S = cov_scale * np.array(S).reshape(-1, 2, 2) + item_var * np.eye(2)
    return seen, seen_nis, mates, mates_nis, d, S, cov_scale * pose_cov[:2, :2]


def _shift_stats(d, W, Wc, common, drop):
    Wd = np.einsum("kij,kj->ki", W, d)
    q = np.einsum("ki,kij,kj->k", d, Wc, d)
    A, b, total = W.sum(axis=0)[None], Wd.sum(axis=0)[None], q.sum()[None]
    if drop is not None:
        A, b, total = A - W[drop], b - Wd[drop], total - q[drop]
    t = np.linalg.solve(A, b[..., None])[..., 0]
    cov = symmetrize(np.linalg.inv(A) + common)
    nis_t = np.einsum("mi,mi->m", t, np.linalg.solve(cov, t[..., None])[..., 0])
    return t, cov, nis_t, total


def shift_test(d, S, C, gate):
    """The numpy form of ``estimators.kernels.shift_test`` (what ``estimators.shift.common_shift_test``
    computed): (t (2,), cov (2, 2), t' cov^-1 t, sum of the items' NIS, items kept)."""
    W, Wc = np.linalg.inv(S), np.linalg.inv(S + C)
    keep = np.arange(len(d))
    for _ in range(0 if len(d) < 3 else max(1, (len(d) - 1) // 3)):
        loo, loo_cov = _shift_stats(d[keep], W[keep], Wc[keep], C, np.arange(len(keep)))[:2]
        r = mahalanobis2(d[keep] - loo, S[keep] + loo_cov)
        worst = int(np.argmax(r))
        if r[worst] <= gate:
            break
        keep = np.delete(keep, worst)
    t, cov, nis_t, total = _shift_stats(d[keep], W[keep], Wc[keep], C, None)
    return t[0], cov[0], nis_t[0], total[0], len(keep)


def ball_evidence(x, age, ok, own_P, rep_P, new, rep_ok, fresh_age, evidence_age):
    """The numpy form of ``estimators.kernels.ball_evidence`` (what ``FusedEKFBelief._assess_balls``
    computed): (loo (N, N), use (N, N))."""
    eye = np.eye(len(age), dtype=bool)
    P = np.where(eye[..., None, None], own_P[:, None], rep_P)
    fresh = (ok | (new & rep_ok)) & (age <= fresh_age)
    loo = leave_one_out_nis(x, P, fresh)
    slow = np.hypot(x[..., 2], x[..., 3]) < 0.5
    return loo, new & rep_ok & (age <= evidence_age) & np.isfinite(loo) & slow


def localizer_update(loc, pc) -> None:
    """:meth:`SelfLocalizer.update` as numpy code (association, kidnap history, grouped
    update; a lost robot's RANSAC re-localisation stays the production Python), on ``loc``
    in place."""
    from estimators.kernels import localizer_update as grouped_update
    p = loc.params
    loc.reinitialised[:] = False
    if pc.lm_seen.shape[1] == 0:
        return

    def record(seen, bad):
        k = loc._k = (loc._k + 1) % p.lost_window
        loc._sum_seen += seen - loc._hist_seen[:, k]
        loc._sum_bad += bad - loc._hist_bad[:, k]
        loc._hist_seen[:, k] = seen
        loc._hist_bad[:, k] = bad

    if not pc.lm_seen.any():
        record(np.zeros(loc.n, dtype=int), np.zeros(loc.n, dtype=int))
        loc.used, loc.nis = np.zeros(loc.n, dtype=int), np.zeros(loc.n)
        return
    oi, ids, y, H, r, d2, ok, seen_n, bad_n = loc.associate(pc)
    record(seen_n, bad_n)
    lost = (loc._sum_seen >= p.lost_min_seen) & (loc._sum_bad > p.lost_fraction * np.maximum(loc._sum_seen, 1))
    if (lost & (seen_n >= 2)).any():
        loc._relocalise(pc)  # RANSAC and the update (Python in production too)
        return
    loc.x, loc.P, loc.nis, loc.used = grouped_update(loc.x, loc.P, oi, y, H, r, ok)
    loc.age[loc.used > 0] = 0.0


def ball_update_camera(tracker, pc, poses, pose_P, heads, mean, alive, view) -> None:
    """:meth:`BallTracker.update_camera` as the calls it replaced: the expected view
    (:func:`estimators.kernels.ball_expected`) when a ball exists, then :meth:`BallTracker.update`."""
    from estimators.kernels import ball_expected
    expected = ball_expected(tracker.x, tracker.P, poses, heads, mean, alive, *view) if tracker.exists.any() else None
    tracker.update(pc.ball_seen, pc.ball_z, pc.ball_var, poses, pose_P, pc.time, expected=expected)


def tracks_update_camera(bank, poses, pose_P, pc, fov, max_range) -> None:
    """:meth:`TrackBank.update_camera` as the calls it replaced: detections into the field
    frame, the tracks in view, :meth:`TrackBank.update`."""
    from estimators.models import batch_detection_to_field
    pts, C = batch_detection_to_field(poses, pose_P, pc.rb_z, pc.rb_var)
    vis = bank.visible(poses, pc.head_yaw, fov, max_range)
    bank.update(pc.rb_seen, pts, C, pc.rb_team, pc.rb_ident, vis)


def own_kicks(config, poses, ball_xy, known, cmd) -> np.ndarray:
    """``EKFBelief._own_kicks`` as the Python loop it replaced: (N, 2) velocity changes
    of the robots' own kicks ``cmd`` (N,) of balls at ``ball_xy`` where ``known``."""
    from robocup_env.rules import ball_at_feet
    out = np.zeros((len(poses), 2))
    rc, bc = config.robot, config.ball
    for i, pose in enumerate(poses):
        if not known[i] or float(cmd[i]) <= 0:
            continue
        if ball_at_feet(pose, ball_xy[i], rc, bc):
            out[i] = min(float(cmd[i]), 1.0) * rc.kick_speed * np.array([np.cos(pose[2]), np.sin(pose[2])])
    return out


def mean_pool(team_signs, own_xy, poses, pose_P, pc, radius):
    """``mean_stages.mean_pool`` as the numpy pooling it replaced: the detections into the
    field frame, gathered in observer order, then ``kernels.mean_fusion``."""
    from estimators.kernels import mean_fusion
    bp, bC = batch_detection_to_field(poses, pose_P, pc.ball_z, pc.ball_var)
    rp, rC = batch_detection_to_field(poses, pose_P, pc.rb_z, pc.rb_var)
    bi, bk = pc.ball_seen.nonzero()
    ri, rk = pc.rb_seen.nonzero()
    pooled = (bi, bp[bi, bk], bC[bi, bk], ri, rp[ri, rk], rC[ri, rk], pc.rb_team[ri, rk] * team_signs[ri], pc.rb_ident[ri, rk])
    return mean_fusion(team_signs, own_xy, *map(np.ascontiguousarray, pooled), radius)


class PairWindows:
    """``estimators.trust._PairWindows`` as the dicts of lists it replaced: timestamped
    items per pair, the summary cached until an item expires or is added."""

    def __init__(self, n_agents: int, window: float) -> None:
        self.window = float(window)
        self._items, self._cache = {}, {}
        self._values, self._until = None, np.full((n_agents, n_agents), np.inf)
        self._stale = np.zeros((n_agents, n_agents), dtype=bool)

    def add(self, key, time, item) -> None:
        self._items.setdefault(key, []).append((float(time), item))
        self._cache.pop(key, None)
        self._stale[key] = True

    def summary(self, key, time, compute):
        cached = self._cache.get(key)
        if cached is not None and time <= cached[1]:
            return cached[0]
        start = time - self.window
        items = [it for it in self._items.get(key, ()) if it[0] >= start]
        if key in self._items:
            self._items[key] = items
        value = compute([it[1] for it in items])
        self._cache[key] = (value, min((it[0] for it in items), default=math.inf) + self.window)
        return value

    def matrix(self, time, compute, value) -> np.ndarray:
        if self._values is None:
            self._values = np.full(self._until.shape, float(value(compute([]))))
        stale = self._stale | (self._until < time)
        if stale.any():
            for i, j in zip(*np.nonzero(stale)):
                key = (int(i), int(j))
                self._values[key] = value(self.summary(key, time, compute))
                self._until[key] = self._cache[key][1]
            self._stale[:] = False
        return self._values.copy()


class TrustAssessorOracle:
    """``estimators.trust.TrustAssessor`` on :class:`PairWindows` (its combination is the
    assessor's own ``_combine``, itself held to ``combine_all`` and ``discount`` in
    ``tests/estimators/test_trust.py``)."""

    def __init__(self, n_agents: int, params=None) -> None:
        from estimators.trust import TrustAssessor
        self._combine = TrustAssessor(n_agents, params)._combine
        self._windows = PairWindows(n_agents, TrustAssessor(n_agents, params).params.window)

    def add(self, observer, teammate, kind, mass, time) -> None:
        self._windows.add((observer, teammate), time, (kind, mass))

    def mass(self, observer, teammate, time):
        return self._windows.summary((observer, teammate), time, self._combine)

    def trust_matrix(self, time) -> np.ndarray:
        from estimators.trust import pignistic
        return self._windows.matrix(time, self._combine, pignistic)


class ChiSquareTrustOracle:
    """``estimators.trust.ChiSquareTrust`` on :class:`PairWindows`."""

    def __init__(self, n_agents: int, window: float = 4.0, prob: float = 0.99, min_samples: int = 3) -> None:
        self.prob, self.min_samples = prob, min_samples
        self._windows = PairWindows(n_agents, window)

    def _test(self, items) -> bool:
        from estimators.fusion import chi2_bound
        if len(items) < self.min_samples:
            return False
        return sum(n for n, _ in items) > chi2_bound(sum(d for _, d in items), self.prob)

    def add(self, observer, teammate, nis, dof, time) -> None:
        self._windows.add((observer, teammate), time, (float(nis), dof))

    def flagged(self, observer, teammate, time) -> bool:
        return self._windows.summary((observer, teammate), time, self._test)

    def trust_matrix(self, time) -> np.ndarray:
        return self._windows.matrix(time, self._test, lambda flagged: 0.0 if flagged else 1.0)


class ShiftWindowsOracle:
    """``estimators.shift.ShiftWindows`` as the dict of lists it replaced."""

    def __init__(self, window: float) -> None:
        self.window = float(window)
        self._items = {}

    def add(self, observer, teammate, time, d, S, common):
        from estimators.shift import common_shift_test
        d, S = np.asarray(d, dtype=float).reshape(-1, 2), np.asarray(S, dtype=float).reshape(-1, 2, 2)
        key = (int(observer), int(teammate))
        items = [it for it in self._items.get(key, ()) if it[0] >= time - self.window]
        items.append((float(time), d, S))
        self._items[key] = items
        return common_shift_test(np.concatenate([it[1] for it in items]), np.concatenate([it[2] for it in items]), common)


def row_message(row):
    """The :class:`estimators.messages.TeamMessage` whose ``message_row`` is ``row`` (team,
    seq and the robots' identities, which a row does not hold, as 0, 0 and -1)."""
    from estimators.messages import RobotReport, TeamMessage
    from estimators.report_kernels import ROW_HEAD, ROW_ROBOT
    blocks = [row[ROW_HEAD + ROW_ROBOT * k:ROW_HEAD + ROW_ROBOT * (k + 1)] for k in range(int(row[5]))]
    robots = tuple(RobotReport(b[:2], b[2:6].reshape(2, 2), int(b[6])) for b in blocks)
    ball = row[4] != 0
    return TeamMessage(int(row[3]), 0, float(row[0]), 0, row[6:9], row[9:18].reshape(3, 3), row[18:22] if ball else None,
                       row[22:38].reshape(4, 4) if ball else None, float(row[1]), robots)


def keep_report(w, st, i, msg, now) -> None:
    """``FusedEKFBelief._keep_report`` and ``_assess_report`` as the Python calls the
    compiled ``estimators.report_kernels.keep_reports`` replaced, on the state ``st`` (an
    object holding copies of ``w``'s report arrays, ``_prev``, ``assessor``, ``shifts`` and
    ``evidence_added``), with ``w``'s estimates, parameters and ball model."""
    from estimators.ball import at_rest
    from estimators.fusion import chi2_isf
    from estimators.kernels import report_evidence
    from estimators.trust import evidence_from_jump, evidence_from_localisation, evidence_from_nis
    j = msg.sender
    prev_ok, prev_t, prev_xy = st.prev
    if st.rep_ok[i, j]:
        prev_ok[i, j], prev_t[i, j], prev_xy[i, j] = True, st.rep_time[i, j], st.rep_pose[i, j, :2]
    st.rep_ok[i, j], st.rep_time[i, j] = True, msg.time
    st.rep_pose[i, j], st.rep_pose_cov[i, j] = msg.pose, msg.pose_cov
    ball = msg.ball is not None
    st.rep_ball_ok[i, j] = ball
    st.miss[i, j] = 0
    if ball:
        x, P = msg.ball[None].copy(), msg.ball_cov[None].copy()
        for _ in range(int(round((now - msg.time) / w.config.dt))):
            x, P = w.balls.propagate(x, P, w.config.dt)
        st.rep_ball[i, j], st.rep_ball_P[i, j] = x[0], P[0]
        st.rep_ball_seen[i, j] = msg.time - msg.ball_age
        if msg.time < w._put_back_time - 1e-9:
            rows = ([i], [j])
            st.rep_ball[rows], st.rep_ball_P[rows] = at_rest(*w._put_back(st.rep_ball[rows], st.rep_ball_P[rows]))
    robots = msg.robots
    pos = np.array([r.position for r in robots]).reshape(-1, 2)
    cov = np.array([r.cov for r in robots]).reshape(-1, 2, 2)
    team = np.array([r.team for r in robots], dtype=np.int64)
    opp = team <= 0
    st.rep_opp_n[i, j] = opp.sum()
    st.rep_opp_x[i, j, :opp.sum()], st.rep_opp_P[i, j, :opp.sum()] = pos[opp], cov[opp]
    st.opp_valid[i] = False
    st.new[i, j] = True
    if w.assessment == "none":
        return
    tp, fp, tb, balls, loc = w.trust_params, w.fusion_params, w.tracks, w.balls, w.localizer

    def evidence(kind, nis=None, dof=2, mass=None):
        st.evidence_added = True
        if w.assessment == "chi2":
            if nis is not None:
                st.assessor.add(i, j, nis, dof, now)
            return
        if mass is None:
            mass = evidence_from_nis(float(nis), dof, tp.strength(kind), low=w.EVIDENCE_P)
        st.assessor.add(i, j, kind, mass, now)

    sigma = float(np.sqrt(np.linalg.eigvalsh(msg.pose_cov[:2, :2])[-1]))
    loc_mass = evidence_from_localisation(sigma, strength=tp.localisation_strength)
    if loc_mass.unreliable > 0:
        evidence("localisation", mass=loc_mass)
    if prev_ok[i, j]:
        allowed = w.config.robot.max_forward * (msg.time - prev_t[i, j]) + 3 * sigma + 0.3
        evidence("jump", mass=evidence_from_jump(float(np.hypot(*(msg.pose[:2] - prev_xy[i, j]))), allowed,
                                                 tp.jump_strength))
    cam = w.config.camera
    shift = w.assessment == "ds" and now - max(w._discard_before, 0.0) >= w.SHIFT_GRACE
    seen, seen_nis, mates, mates_nis, d, S, C = report_evidence(
        i, j, float(now), float(msg.time), np.array(msg.pose), np.array(msg.pose_cov), pos, cov, team, loc.x, loc.P,
        w._heads, w._mate, st.rep_ok, w._usable_last, st.rep_pose, st.rep_pose_cov, st.rep_time, tb.alive,
        tb.confirmed, tb.team, tb.age, tb.mean, tb.cov, bool(st.rep_ball_ok[i, j]), float(st.rep_ball_seen[i, j]),
        st.rep_ball[i, j], st.rep_ball_P[i, j], bool(balls.exists[i]), balls.x[i], balls.P[i],
        float(fp.walk_sigma), float(fp.evidence_age), 0.35 * cam.fov, 0.7 * cam.robot_range, float(w.SHIFT_RADIUS),
        shift, now - w._put_back_time >= w.SHIFT_GRACE, float(w.SHIFT_COV_SCALE), w.SHIFT_ITEM_SIGMA ** 2, 2.0)
    if seen >= 0:
        evidence("seen", nis=6.0 if seen == 0 else seen_nis)
    if mates:
        evidence("tracks", nis=mates_nis, dof=2 * mates)
    if len(d):
        test = st.shifts.add(i, j, now, d, S, C)
        st.evidence_added = True
        st.assessor.add(i, j, "shift", evidence_from_nis(chi2_isf(max(test.p, 1e-300), 2), 2, tp.strength("shift"),
                                                         low=w.SHIFT_EVIDENCE_P), now)


def _camera_section(obs, header, width, start, count, floor0, floor1):
    """seen (N, S), z (N, S, 2), var (N, S, 2) floored, codes (N, S, 3) rounded, of one
    observation section (slots ``start`` .. ``start + count``)."""
    N = obs.shape[0]
    seen = np.empty((N, count), dtype=np.bool_)
    z = np.empty((N, count, 2))
    var = np.empty((N, count, 2))
    codes = np.empty((N, count, 3), dtype=np.int64)
    for i in range(N):
        for k in range(count):
            col = header + (start + k) * width
            seen[i, k] = obs[i, col + C.SEEN] > 0.5
            z[i, k, 0], z[i, k, 1] = obs[i, col + C.RANGE], obs[i, col + C.BEARING]
            var[i, k, 0], var[i, k, 1] = max(obs[i, col + C.VAR_RANGE], floor0), max(obs[i, col + C.VAR_BEARING], floor1)
            for c in range(3):  # team, ident, type
                codes[i, k, c] = np.int64(np.rint(obs[i, col + C.TEAM + c]))
    return seen, z, var, codes


def camera_percepts(obs, header, width, starts, counts, floor0, floor1):
    """The kernel that ``estimators.kernels.camera_percepts_into`` replaced: every section
    of the camera observations ``obs`` (N, size) decoded at once, each array a new one:
    odometry (N, 3) and head yaw (N,) (header columns 1 to 4); the ball's seen, z, var;
    the robots' seen, z, var, team code and agent index (ident code - 1); the landmarks'
    seen, z, var, id and type (codes - 1)."""
    N = obs.shape[0]
    odo = np.empty((N, 3))
    head = np.empty(N)
    for i in range(N):
        odo[i, 0], odo[i, 1], odo[i, 2], head[i] = obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4]
    b = _camera_section(obs, header, width, starts[0], counts[0], floor0, floor1)
    r = _camera_section(obs, header, width, starts[1], counts[1], floor0, floor1)
    lm = _camera_section(obs, header, width, starts[2], counts[2], floor0, floor1)
    rc, lc = r[3], lm[3]
    team = np.empty(rc.shape[:2], dtype=np.int64)
    ident = np.empty(rc.shape[:2], dtype=np.int64)
    for i in range(N):
        for k in range(rc.shape[1]):
            team[i, k], ident[i, k] = rc[i, k, 0], rc[i, k, 1] - 1
    lm_id = np.empty(lc.shape[:2], dtype=np.int64)
    lm_type = np.empty(lc.shape[:2], dtype=np.int64)
    for i in range(N):
        for k in range(lc.shape[1]):
            lm_id[i, k], lm_type[i, k] = lc[i, k, 1] - 1, lc[i, k, 2] - 1
    return (odo, head, b[0], b[1], b[2], r[0], r[1], r[2], team, ident, lm[0], lm[1], lm[2], lm_id, lm_type)
