"""Compiled kernels of the env's step: the camera model, the walk commands, the kicks,
the odometry, the body records and the clips of actions and observations (numba,
``@njit(cache=True)``).

The camera of every robot in two calls per frame, around the generator draws that stay
in :class:`~robocup_env.camera.Sensors` (so the random stream is the one of the numpy
code): :func:`camera_candidates_into` (cone, range and occlusion of every observer/target
pair, into buffers the sensors keep) and :func:`camera_fill` (measured ranges and bearings, ghosts, the range-ordered
slot filling of each section). Bit for bit the numpy code they replaced: the same
element-wise operations in the same order, no fastmath. Inputs are C-contiguous, so
nothing recompiles after the first frame; compiled code is cached in ``__pycache__``
(``NUMBA_CACHE_DIR`` moves it). ``NUMBA_DISABLE_JIT=1`` runs the same code as Python,
with C's :func:`hypot` (Python's ``math.hypot`` rounds differently now and then).
"""

from __future__ import annotations

import math

import numpy as np
from numba import config, njit

from .spaces import SLOT_WIDTH
from .spaces import CameraSlot as C
from .spaces import GlobalSlot as G

__all__ = ["hypot", "camera_candidates_into", "camera_fill", "odometry", "walk_commands", "control_rows",
           "body_state", "kick_impulse",
           "clip_cast", "clip_actions",
           "gilbert_elliott", "ball_distances",
           "camera_frame_idents", "global_eye_fill"]

#: sqrt(x^2 + y^2) as C's ``hypot`` computes it, for the kernels of this package and of
#: :mod:`estimators`: compiled, ``math.hypot`` is C's; interpreted (``NUMBA_DISABLE_JIT=1``)
#: numpy's ``hypot`` is, whereas Python's own ``math.hypot`` differs from it in the last
#: bit for about 0.6 % of inputs.
hypot = np.hypot if config.DISABLE_JIT else math.hypot

_TWO_PI = 2 * np.pi


@njit(cache=True)
def _wrap(a):
    """An angle wrapped to (-pi, pi], exactly as :func:`robocup_env.geometry.wrap_angle`."""
    return np.pi - (np.pi - a) % _TWO_PI


@njit(cache=True)
def _range_sigma(d, height, angle_sigma, far):
    """:func:`robocup_env.camera.range_sigma` of one distance (``far`` precomputed)."""
    d = min(max(d, 1e-3), far)
    return height / math.tan(math.atan(height / d) - angle_sigma) - d


@njit(cache=True)
def camera_candidates_into(poses, targets, heads, max_range, min_range, not_self, occ_ok, half_fov, radius,
                           p_near, p_far_minus_near, biased, biased_pose, oi, tj, dist, bear, visible, p_det):
    """Every (observer, target) pair in the camera cone and range, with its occlusion.

    Args:
        poses: (n, 3) true robot poses.
        targets: (T, 2) ball, robots, landmarks.
        heads: (n,) head yaws.
        max_range, min_range: (T,) per target.
        not_self: (n, n) robot i is not robot k; occ_ok: (T, n) occluder k may hide target j.
        half_fov, radius: half the cone (rad), robot footprint radius (m).
        p_near, p_far_minus_near: detection probability model.
        biased, biased_pose: the misled robot (or -1) sees landmarks from ``biased_pose`` (3,).

        oi, tj, dist, bear, visible, p_det: (n T,) int64, int64, float, float, bool, float
            buffers written in place: their first m entries are the (observer, target,
            distance, bearing, visible, p_det) of the candidate pairs in (observer, target)
            order: ``visible`` is not occluded, ``p_det`` the detection probability (the
            caller draws one uniform per candidate). The Sensors keep the buffers between
            frames, so no array is allocated or returned.

    Returns:
        m, the number of candidate pairs.
    """
    n, T = poses.shape[0], targets.shape[0]
    m = 0
    # a cheap test before the exact one: a target whose direction is more than the half
    # cone (plus a margin far above rounding) off the camera axis cannot pass it
    cos_cone = math.cos(half_fov) - 1e-9 if half_fov < math.pi else -2.0
    for i in range(n):
        axis = poses[i, 2] + heads[i]
        ax, ay = math.cos(axis), math.sin(axis)
        for j in range(T):
            if 1 <= j <= n and not not_self[i, j - 1]:
                continue
            if biased == i and j >= 1 + n:
                ox, oy, oth = biased_pose[0], biased_pose[1], biased_pose[2]
                cx, cy = math.cos(oth + heads[i]), math.sin(oth + heads[i])
            else:
                ox, oy, oth = poses[i, 0], poses[i, 1], poses[i, 2]
                cx, cy = ax, ay
            r0, r1 = targets[j, 0] - ox, targets[j, 1] - oy
            d = hypot(r0, r1)
            if d > max_range[j] or d < min_range[j] or r0 * cx + r1 * cy < cos_cone * d:
                continue  # outside the range or clearly outside the cone (the exact test below agrees)
            b = math.atan2(r1, r0) - oth
            if not (abs(_wrap(b - heads[i])) <= half_fov and d <= max_range[j] and d >= min_range[j]):
                continue
            # occlusion: robot k's footprint crosses the segment from the observer to target j
            dd = max(d, 1e-9)
            u0, u1 = r0 / dd, r1 / dd
            hidden = False
            for k in range(n):
                if not (occ_ok[j, k] and not_self[i, k]):
                    continue
                v0, v1 = poses[k, 0] - ox, poses[k, 1] - oy
                along = u0 * v0 + u1 * v1
                perp = abs(u0 * v1 - u1 * v0)
                if along > 0 and along < d and perp < radius:
                    hidden = True
                    break
            oi[m], tj[m], dist[m], bear[m], visible[m] = i, j, d, b, not hidden
            p_det[m] = p_near + p_far_minus_near * (d / max_range[j])
            m += 1
    return m


@njit(cache=True)
def camera_fill(obs, header, width, oi, tj, dist, bear, keep, z, walking, sigmas, section_t, team_t, ident_t, type_t,
                g, ghost_rate, ghost_min, ghost_max, heads, fov, team_factor, n_ghost_kinds,
                f_i, f_r, f_b, section_start, section_slots, height, angle_sigma, far):
    """Measured detections, ghosts and the slot filling of every robot's observation.

    Args:
        obs: (n, size) observations, slots written in place (header columns untouched).
        header, width: header length and slot width of the layout.
        oi, tj, dist, bear, keep: candidate pairs and which were detected (in order; the
            first ``len(keep)`` entries of the others are read).
        z: (kept, 2) standard normal draws (range, bearing) of the detections, in order.
        walking, sigmas: (n,) whether each observer walks; (2,) the bearing sigma walking
            and standing (each observer's, as ``np.where(walking, *sigmas)``).
        section_t, team_t, ident_t, type_t: per target section (0 ball, 1 robot, 2
            landmark) and slot codes (team relative to the observer: (n, T)).
        g: (n, 2 G, 4) the ghost uniforms; ghost_rate, ghost_min, ghost_max: (2 G,).
        n_ghost_kinds: G (ghost balls, then ghost robots, per observer).
        f_i, f_r, f_b: the ghost-seeing camera's false balls (observer, range, bearing).
        section_start, section_slots: (3,) first slot and slot count of each section.
        height, angle_sigma, far: the range noise model (:func:`_range_sigma`).
    """
    n = obs.shape[0]
    sb = np.empty(n)
    for i in range(n):
        sb[i] = sigmas[0] if walking[i] else sigmas[1]
    G2 = g.shape[1]
    nk = 0
    for m in range(len(keep)):
        if keep[m]:
            nk += 1
    ng = 0
    for i in range(n):
        for k in range(G2):
            if g[i, k, 0] < ghost_rate[k]:
                ng += 1
    total = nk + ng + len(f_i)
    who = np.empty(total, dtype=np.int64)
    sec = np.empty(total, dtype=np.int64)
    rows = np.empty((total, SLOT_WIDTH))
    q = 0
    for m in range(len(keep)):
        if not keep[m]:
            continue
        i, j, d = oi[m], tj[m], dist[m]
        r = abs(d + _range_sigma(d, height, angle_sigma, far) * z[q, 0])
        who[q], sec[q] = i, section_t[j]
        rows[q, C.RANGE], rows[q, C.BEARING] = r, _wrap(bear[m] + sb[i] * z[q, 1])
        rows[q, C.TEAM], rows[q, C.IDENT], rows[q, C.TYPE] = team_t[i, j], ident_t[j], type_t[j]
        q += 1
    for i in range(n):
        for k in range(G2):
            if not g[i, k, 0] < ghost_rate[k]:
                continue
            robot = k >= n_ghost_kinds
            who[q], sec[q] = i, 1 if robot else 0
            rows[q, C.RANGE] = ghost_min[k] + (ghost_max[k] - ghost_min[k]) * g[i, k, 1]
            rows[q, C.BEARING] = _wrap(heads[i] + (g[i, k, 2] - 0.5) * fov)
            rows[q, C.TEAM] = (1.0 if g[i, k, 3] < 0.5 else -1.0) * team_factor * (1.0 if robot else 0.0)
            rows[q, C.IDENT] = rows[q, C.TYPE] = 0.0
            q += 1
    for f in range(len(f_i)):
        who[q], sec[q] = f_i[f], 0
        rows[q, C.RANGE], rows[q, C.BEARING] = f_r[f], f_b[f]
        rows[q, C.TEAM] = rows[q, C.IDENT] = rows[q, C.TYPE] = 0.0
        q += 1
    for q in range(total):
        rows[q, C.SEEN] = 1.0
        s = _range_sigma(rows[q, C.RANGE], height, angle_sigma, far)
        rows[q, C.VAR_RANGE] = s * s
        rows[q, C.VAR_BEARING] = sb[who[q]] * sb[who[q]]
    # each (observer, section) group in range order (stable: ties keep this order), the
    # nearest ones in the section's slots
    order = np.empty(total, dtype=np.int64)
    for i in range(n):
        for s in range(3):
            cnt = 0
            for q in range(total):
                if who[q] == i and sec[q] == s:
                    # insertion into the range-sorted list (after equal ranges)
                    p = cnt
                    while p > 0 and rows[order[p - 1], C.RANGE] > rows[q, C.RANGE]:
                        order[p] = order[p - 1]
                        p -= 1
                    order[p] = q
                    cnt += 1
            for rank in range(min(cnt, section_slots[s])):
                col = header + (section_start[s] + rank) * width
                for c in range(SLOT_WIDTH):
                    obs[i, col + c] = rows[order[rank], c]


@njit(cache=True)
def odometry(prev, now, noise, forward_factor, trans_frac, rot_frac):
    """Noisy odometry (n, 3) between pose arrays ``prev`` and ``now`` (n, 3), in each
    previous robot frame (:func:`robocup_env.camera.measure_odometry`): the forward
    component times ``forward_factor``, noise sigma ``trans_frac`` |translation| per axis
    and ``rot_frac`` |rotation|, ``noise`` (n, 3) the standard normal draws."""
    n = prev.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        d0, d1 = now[i, 0] - prev[i, 0], now[i, 1] - prev[i, 1]
        c, s = math.cos(prev[i, 2]), math.sin(prev[i, 2])
        dx = c * d0 + s * d1
        dy = -s * d0 + c * d1
        dth = _wrap(now[i, 2] - prev[i, 2])
        t = hypot(dx, dy)
        out[i, 0] = dx * forward_factor + trans_frac * t * noise[i, 0]
        out[i, 1] = dy + trans_frac * t * noise[i, 1]
        out[i, 2] = dth + rot_frac * abs(dth) * noise[i, 2]
    return out


@njit(cache=True)
def walk_commands(act, z, scale, sigma, low, high):
    """Executed walk commands (n, 3) and walking flags (n,) of clipped actions ``act``
    (n, >= 3) (:meth:`robocup_env.RoboCupEnv.step`): forward scaled by ``scale[0]`` (>= 0)
    or ``scale[1]`` (< 0), leftward by ``scale[2]``, turn by ``scale[3]``; a robot with a
    non-zero command gets the process noise ``sigma`` (3,) times the normal draws in the
    first three columns of ``z`` (n, >= 3); then limited to ``low`` .. ``high`` (3,);
    walking = any executed component != 0."""
    n = act.shape[0]
    cmd = np.empty((n, 3))
    walking = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        a0 = act[i, 0]
        c0 = a0 * scale[0] if a0 >= 0 else a0 * scale[1]
        c1 = act[i, 1] * scale[2]
        c2 = act[i, 2] * scale[3]
        m = 1.0 if (c0 != 0.0 or c1 != 0.0 or c2 != 0.0) else 0.0
        c0 = c0 + m * sigma[0] * z[i, 0]
        c1 = c1 + m * sigma[1] * z[i, 1]
        c2 = c2 + m * sigma[2] * z[i, 2]
        c0 = min(max(c0, low[0]), high[0])
        c1 = min(max(c1, low[1]), high[1])
        c2 = min(max(c2, low[2]), high[2])
        cmd[i, 0], cmd[i, 1], cmd[i, 2] = c0, c1, c2
        walking[i] = c0 != 0.0 or c1 != 0.0 or c2 != 0.0
    return cmd, walking


@njit(cache=True)
def control_rows(rows, write, robot_rows, control_rows, walk, dt):
    """Fill ``write`` with the body records (bodies, 6: angle, x, y, vx, vy, omega) of one
    step: ``rows`` as read, with each control body on its robot's pose, moving with its
    walk command ``walk`` (n, 3) rotated to the field frame at the heading expected
    mid-period (:meth:`robocup_env.physics.World.step`)."""
    write[:, :] = rows
    for i in range(robot_rows.shape[0]):
        r, k = robot_rows[i], control_rows[i]
        th = rows[r, 0] + 0.5 * walk[i, 2] * dt
        c, s = math.cos(th), math.sin(th)
        write[k, 0] = rows[r, 0]
        write[k, 1] = rows[r, 1]
        write[k, 2] = rows[r, 2]
        write[k, 3] = c * walk[i, 0] - s * walk[i, 1]
        write[k, 4] = s * walk[i, 0] + c * walk[i, 1]
        write[k, 5] = walk[i, 2]


@njit(cache=True)
def body_state(rows, robot_rows, ball_row):
    """(poses (n, 3) x, y, wrapped theta; velocities (n, 3) vx, vy, omega; ball (4,) x, y,
    vx, vy) from body records ``rows`` (bodies, 6: angle, x, y, vx, vy, omega)."""
    n = robot_rows.shape[0]
    poses, vel = np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        r = robot_rows[i]
        poses[i, 0], poses[i, 1], poses[i, 2] = rows[r, 1], rows[r, 2], _wrap(rows[r, 0])
        vel[i, 0], vel[i, 1], vel[i, 2] = rows[r, 3], rows[r, 4], rows[r, 5]
    ball = np.empty(4)
    for j in range(4):
        ball[j] = rows[ball_row, 1 + j]
    return poses, vel, ball


@njit(cache=True)
def kick_impulse(poses, ball, act, z, reach, robot_radius, ball_radius, half_angle, direction_sigma, speed):
    """This step's kicks (:meth:`robocup_env.RoboCupEnv.step`): which robots with a
    positive kick command ``act[:, 3]`` ((n, >= 4) clipped actions) reach the ball
    (:func:`robocup_env.rules.ball_at_feet`: within ``reach`` of the footprint and
    ``half_angle`` of the heading), and the sum of their velocity changes ``kick * speed``
    along the heading noised by ``direction_sigma * z[:, 3]`` ((n, >= 4) normal draws).
    Whole arrays rather than column views, so that one signature serves every team size.
    The distance is C's ``hypot`` (``ball_at_feet`` uses Python's ``math.hypot``, which may
    differ in the last bit: a decision within 1e-16 m of the reach could differ).

    Returns:
        (the (2,) velocity change, the indices (k,) of the robots whose kick reached it).
    """
    n = poses.shape[0]
    total = np.zeros(2)
    hit = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if not act[i, 3] > 0:
            continue
        dx, dy = ball[0] - poses[i, 0], ball[1] - poses[i, 1]
        gap = hypot(dx, dy) - robot_radius - ball_radius
        if not (gap <= reach and abs(_wrap(math.atan2(dy, dx) - poses[i, 2])) <= half_angle):
            continue
        direction = poses[i, 2] + direction_sigma * z[i, 3]
        k = act[i, 3] * speed
        total[0] += k * math.cos(direction)
        total[1] += k * math.sin(direction)
        hit[m] = i
        m += 1
    return total, hit[:m].copy()


@njit(cache=True)
def clip_cast(obs, low, high):
    """Clip ``obs`` (n, size) to ``low`` .. ``high`` (size,) in place, bit for bit as
    ``np.clip`` does (NaN stays NaN, a value equal to a bound becomes the bound, so -0.0
    clipped at 0.0 is 0.0), and return it as float32 (n, size)."""
    n, size = obs.shape
    out = np.empty((n, size), dtype=np.float32)
    for i in range(n):
        for j in range(size):
            v = obs[i, j]
            if not math.isnan(v):  # numpy's clip: max(v, low) then min(., high), ties to the bound
                v = v if v > low[j] else low[j]
                v = v if v < high[j] else high[j]
            obs[i, j] = v
            out[i, j] = v
    return out


@njit(cache=True)
def clip_actions(act):
    """Clip the actions ``act`` (n, k) to [-1, 1] in place if every entry is finite.

    Returns:
        -1, or the first row with a NaN or an infinite entry (then nothing is clipped).
    """
    n, k = act.shape
    for i in range(n):
        for j in range(k):
            if not math.isfinite(act[i, j]):
                return i
    for i in range(n):
        for j in range(k):
            act[i, j] = min(max(act[i, j], -1.0), 1.0)
    return -1


@njit(cache=True)
def gilbert_elliott(bad, u, p_bad_to_good, p_good_to_bad):
    """One period of every receiver's Gilbert-Elliott chain, in place: a receiver in the
    bad state (``bad`` (n,) bool) turns good when its uniform ``u`` (n,) is below
    ``p_bad_to_good``, a good one turns bad when it is below ``p_good_to_bad``."""
    for i in range(bad.shape[0]):
        if u[i] < (p_bad_to_good if bad[i] else p_good_to_bad):
            bad[i] = not bad[i]


@njit(cache=True)
def ball_distances(poses, ball):
    """Centre distances (n,) (m) of the robots at ``poses`` (n, 3) to the ball at
    ``ball[:2]``, as ``np.sqrt(dx * dx + dy * dy)``, and the index of the nearest (the
    first of equals, as ``np.argmin``; -1 when n is 0)."""
    n = poses.shape[0]
    d = np.empty(n)
    nearest = -1
    for i in range(n):
        dx, dy = poses[i, 0] - ball[0], poses[i, 1] - ball[1]
        d[i] = math.sqrt(dx * dx + dy * dy)
        if nearest < 0 or d[i] < d[nearest] or (math.isnan(d[i]) and not math.isnan(d[nearest])):
            nearest = i
    return d, nearest


@njit(cache=True)
def camera_frame_idents(out, idx, flip, table, landmark_mirror, robot_col, n_robot, landmark_col, n_landmark, width):
    """Camera observations (k, size) from one frame to another, in place
    (:meth:`robocup_env.spaces.ObservationLayout.to_frame` / ``to_field``): each named robot
    slot's identity ``a + 1`` (``a`` >= 0) becomes ``table[idx[row], a] + 1`` (0 stays 0),
    and, in the rows whose observer is ``flip``-ped (red in a team-relative frame), each
    identified landmark ``l + 1`` becomes ``landmark_mirror[l] + 1``. Identities are read
    rounded half to even, as ``np.rint``.

    Args:
        out: (k, size) float64 rows, changed in place.
        idx: (k,) observer agent index of each row; flip: (N,) bool per agent.
        table: (N, N) int rank (to the frame) or order (back to the field).
        landmark_mirror: (L,) int.
        robot_col, landmark_col: first column of each section's slots; n_robot,
            n_landmark: slot counts; width: slot width (identity in column
            ``CameraSlot.IDENT`` of a slot).

    Raises:
        ValueError: for an identity beyond the robots (or the landmarks of a flipped row).
    """
    for k in range(out.shape[0]):
        a = idx[k]
        for s in range(n_robot):
            c = robot_col + s * width + C.IDENT
            ident = np.int64(np.rint(out[k, c])) - 1
            if ident >= table.shape[1]:
                raise ValueError("a robot slot's identity is larger than the number of robots")
            out[k, c] = float(table[a, ident] + 1) if ident >= 0 else 0.0
        if flip[a]:
            for s in range(n_landmark):
                c = landmark_col + s * width + C.IDENT
                lid = np.int64(np.rint(out[k, c])) - 1
                if lid >= landmark_mirror.shape[0]:
                    raise ValueError("a landmark slot's identity is larger than the number of landmarks")
                if lid >= 0:
                    out[k, c] = float(landmark_mirror[lid] + 1)


@njit(cache=True)
def global_eye_fill(obs, header, ball_slot, robot_slot, keep, z, ball, poses, ps, hs, biased, biased_pose, ghost,
                    ghost_spot):
    """Every robot's ``global_eye`` slots, in place (:class:`robocup_env.camera.Sensors`):
    the ball and every robot (itself included) in the field frame with Gaussian noise
    ``ps`` (m) and ``hs`` (rad), each present with its ``keep`` flag; then the faults (the
    misled robot ``biased`` measures itself at ``biased_pose``, the ghost-seeing robot
    ``ghost`` sees the ball at ``ghost_spot``; -1 for none); then every slot times its
    ``seen`` flag (unseen slots all zero, as a product: -0.0 stays -0.0).

    Args:
        obs: (n, size) observations (header written, slots zero).
        header: header length; ball_slot, robot_slot: first slot of each section.
        keep: (n, 1 + n) bool; z: (n, 1 + n, 3) standard normal draws (ball, then robots).
        ball: (>= 2,) true ball; poses: (n, 3) true poses.
    """
    n = obs.shape[0]
    n_slots = (obs.shape[1] - header) // SLOT_WIDTH
    ps2, hs2 = ps ** 2, hs ** 2
    for i in range(n):
        c = header + ball_slot * SLOT_WIDTH
        obs[i, c + G.SEEN] = 1.0 if keep[i, 0] else 0.0
        obs[i, c + G.X] = ball[0] + ps * z[i, 0, 0]
        obs[i, c + G.Y] = ball[1] + ps * z[i, 0, 1]
        obs[i, c + G.VAR_X] = ps2
        obs[i, c + G.VAR_Y] = ps2
        for j in range(n):
            c = header + (robot_slot + j) * SLOT_WIDTH
            obs[i, c + G.SEEN] = 1.0 if keep[i, 1 + j] else 0.0
            obs[i, c + G.X] = poses[j, 0] + ps * z[i, 1 + j, 0]
            obs[i, c + G.Y] = poses[j, 1] + ps * z[i, 1 + j, 1]
            obs[i, c + G.THETA] = _wrap(poses[j, 2] + hs * z[i, 1 + j, 2])
            obs[i, c + G.VAR_X] = ps2
            obs[i, c + G.VAR_Y] = ps2
            obs[i, c + G.VAR_THETA] = hs2
            obs[i, c + G.IDENT] = j + 1.0
    if biased >= 0:
        k = biased
        c = header + (robot_slot + k) * SLOT_WIDTH
        obs[k, c + G.X] = biased_pose[0] + ps * z[k, 1 + k, 0]
        obs[k, c + G.Y] = biased_pose[1] + ps * z[k, 1 + k, 1]
        obs[k, c + G.THETA] = _wrap(biased_pose[2] + hs * z[k, 1 + k, 2])
    if ghost >= 0:
        k = ghost
        c = header + ball_slot * SLOT_WIDTH
        obs[k, c + G.SEEN] = 1.0
        obs[k, c + G.X] = ghost_spot[0] + ps * z[k, 0, 0]
        obs[k, c + G.Y] = ghost_spot[1] + ps * z[k, 0, 1]
    for i in range(n):
        for s in range(n_slots):
            c = header + s * SLOT_WIDTH
            seen = obs[i, c + G.SEEN]
            for f in range(SLOT_WIDTH):
                obs[i, c + f] = obs[i, c + f] * seen
