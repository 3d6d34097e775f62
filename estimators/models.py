"""The motion and measurement models the filters use, with their Jacobians.

These are the production models: the filter stages of :mod:`estimators.kernels` call the
compiled ones (``@njit(cache=True)``, one estimate at a time, results written into the
arrays passed in) for every robot, and the wrappers call the batched forms. Conventions
(see :mod:`robocup_env.geometry`): a pose is (x, y, theta) in the field frame; odometry
(dx, dy, dtheta) is expressed in the robot frame at the start of the step; a
range/bearing measurement is (r, b) with b counter-clockwise from the robot's heading;
SI units.

- Robot motion: :func:`odometry_step` (a pose driven by odometry, its Jacobian and the
  odometry noise in the field frame).
- Landmark measurement: :func:`range_bearing` (predicted range/bearing of a field point
  and its Jacobian wrt the pose), :func:`landmark_range_sigma` (the camera's range noise at
  a distance).
- Detections into the field frame: :func:`detection_to_field` (one),
  :func:`detections_to_field` / :func:`batch_detection_to_field` (every robot's).
- Ball motion: :func:`ball_roll` (rolling with constant deceleration, or stopped) and
  :func:`ball_process_noise`.

The robot tracks' motion model is a random walk (a variance added per axis and step,
:func:`estimators.kernels.tracks_predict`). Scalar forms of these models written
independently of them (and a filterpy EKF on them) are the tests' references
(``tests/reference.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import fma, hypot, wrap

__all__ = ["odometry_step", "range_bearing", "landmark_range_sigma", "detection_to_field", "detections_to_field",
           "batch_detection_to_field", "ball_roll", "ball_process_noise"]


# ---------------------------------------------------------------------- robot motion
@njit(cache=True)
def odometry_step(x, y, th, dx, dy, dth, trans2, rot, floor_var, xo, F, Q):
    """A pose (x, y, th) moved by robot-frame odometry (dx, dy, dth).

    x' = x + R(th) (dx, dy), th' = th + dth (wrapped) into ``xo`` (3,). The Jacobian wrt
    the pose is the identity plus the heading column (-gy, gx) of the field-frame
    displacement (gx, gy): that column is written into ``F`` (3, 3), whose other entries
    the caller keeps at the identity. ``Q`` (3, 3) gets the odometry noise in the field
    frame, G Q_odo G' with G = R(th): robot-frame variances ``trans2`` |(dx, dy)|^2 per
    axis and (``rot`` dth)^2, plus the floor variances ``floor_var`` (3,).
    """
    c, s = math.cos(th), math.sin(th)
    gx, gy = c * dx - s * dy, s * dx + c * dy
    xo[0], xo[1], xo[2] = x + gx, y + gy, wrap(th + dth)
    F[0, 2], F[1, 2] = -gy, gx
    tq = trans2 * (dx * dx + dy * dy)
    q0, q1 = tq + floor_var[0], tq + floor_var[1]
    Q[0, 0], Q[1, 1] = c * c * q0 + s * s * q1, s * s * q0 + c * c * q1
    Q[0, 1] = Q[1, 0] = c * s * (q0 - q1)
    t = rot * dth
    Q[2, 2] = t * t + floor_var[2]


# ---------------------------------------------------------------------- landmark measurement
@njit(cache=True)
def range_bearing(px, py, th, lx, ly, zh, H):
    """Predicted range/bearing ``zh`` (2,) of the field point (lx, ly) seen from the pose
    (px, py, th), and its Jacobian ``H`` (2, 3) wrt the pose.

    r = |l - p|, b = atan2(l - p) - th (wrapped); with d = l - p and q = |d|^2,
    H = [[-dx / r, -dy / r, 0], [dy / q, -dx / q, -1]].
    """
    dx = lx - px
    dy = ly - py
    q = max(dx * dx + dy * dy, 1e-12)
    r = math.sqrt(q)
    zh[0] = r
    zh[1] = wrap(math.atan2(dy, dx) - th)
    H[0, 0], H[0, 1], H[0, 2] = -dx / r, -dy / r, 0.0
    H[1, 0], H[1, 1], H[1, 2] = dy / q, -dx / q, -1.0


@njit(cache=True)
def landmark_range_sigma(distance, height, angle_sigma):
    """Range standard deviation (m) of a ground point at ``distance`` (m) for a camera at
    ``height`` (m) with radial angle noise ``angle_sigma`` (rad, >= 0): the camera model of
    :func:`robocup_env.camera.range_sigma`, h / tan(atan(h / d) - angle_sigma) - d, with
    d kept below 0.95 h / tan(angle_sigma)."""
    far = 0.95 * height / math.tan(angle_sigma) if angle_sigma > 0 else np.inf
    d = min(max(distance, 1e-3), far)
    return height / math.tan(math.atan(height / d) - angle_sigma) - d


# ---------------------------------------------------------------------- detections into the field frame
@njit(cache=True)
def detection_to_field(px, py, th, P, r, b, R00, R01, R10, R11, diag, out_p, out_C):
    """Field position ``out_p`` (2,) and covariance ``out_C`` (2, 2) of one range/bearing
    detection (r, b) made from the pose estimate (px, py, th) with covariance ``P`` (3, 3).

    C = J_z R J_z' + J_p P J_p' (the measurement noise R = [[R00, R01], [R10, R11]] plus
    the robot's pose uncertainty); ``diag`` means R is given as the variances (R00, R11)
    only. The heading column of J_p equals the bearing column j of J_z, so
    J_p P J_p' = P_xy + j m' + m j' + P_tt j j' with m = P[:2, 2].
    """
    a = th + b
    c, s = math.cos(a), math.sin(a)
    rc, rs = r * c, r * s
    out_p[0], out_p[1] = px + rc, py + rs
    J00, J01, J10, J11 = c, -rs, s, rc
    if diag:
        A00, A01, A10, A11 = J00 * R00, J01 * R11, J10 * R00, J11 * R11  # Jz * R[None, :]
    else:  # Jz @ R
        A00, A01 = fma(J01, R10, J00 * R00), fma(J01, R11, J00 * R01)
        A10, A11 = fma(J11, R10, J10 * R00), fma(J11, R11, J10 * R01)
    j0, j1 = J01, J11
    m0, m1 = P[0, 2], P[1, 2]
    p22 = P[2, 2]
    # (Jz R) Jz' + P_xy + j m' + m j' + P_tt j j'
    out_C[0, 0] = fma(A01, J01, A00 * J00) + P[0, 0] + j0 * m0 + j0 * m0 + p22 * (j0 * j0)
    out_C[0, 1] = fma(A01, J11, A00 * J10) + P[0, 1] + j0 * m1 + j1 * m0 + p22 * (j0 * j1)
    out_C[1, 0] = fma(A11, J01, A10 * J00) + P[1, 0] + j1 * m0 + j0 * m1 + p22 * (j1 * j0)
    out_C[1, 1] = fma(A11, J11, A10 * J10) + P[1, 1] + j1 * m1 + j1 * m1 + p22 * (j1 * j1)


@njit(cache=True)
def detections_to_field(poses, pose_P, z, R):
    """Field positions (N, K, 2) and covariances (N, K, 2, 2) of range/bearing detections
    ``z`` (N, K, 2) (:func:`detection_to_field` of each): ``R`` (N, K, 2) independent range
    and bearing variances, or (N, K, 4) full covariances (row-major 2 x 2)."""
    N, K = z.shape[0], z.shape[1]
    diag = R.shape[2] == 2
    p = np.empty((N, K, 2))
    C = np.empty((N, K, 2, 2))
    for i in range(N):
        for k in range(K):
            r = R[i, k]
            if diag:
                R00, R01, R10, R11 = r[0], 0.0, 0.0, r[1]
            else:
                R00, R01, R10, R11 = r[0], r[1], r[2], r[3]
            detection_to_field(poses[i, 0], poses[i, 1], poses[i, 2], pose_P[i], z[i, k, 0], z[i, k, 1],
                               R00, R01, R10, R11, diag, p[i, k], C[i, k])
    return p, C


def batch_detection_to_field(poses: np.ndarray, pose_P: np.ndarray, z: np.ndarray, R: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Field positions (N, K, 2) and covariances (N, K, 2, 2) of range/bearing detections.

    Args:
        poses: (N, 3) the observers' pose estimates, field frame.
        pose_P: (N, 3, 3) their covariances.
        z: (N, K, 2) range (m) and bearing (rad) of each detection.
        R: (N, K, 2, 2) their covariances, or (N, K, 2) range and bearing variances
            (independent).
    """
    c = np.ascontiguousarray
    R = R if R.shape == z.shape else R.reshape(z.shape[:-1] + (4,))
    return detections_to_field(c(poses, dtype=float), c(pose_P, dtype=float), c(z, dtype=float), c(R, dtype=float))


# ---------------------------------------------------------------------- ball motion
@njit(cache=True)
def ball_roll(x, P, touched, dt, decel, stop_speed, stop2, F, xo):
    """The ball's motion over ``dt``: the estimate ``x`` (4,) = (x, y, vx, vy) with
    covariance ``P`` (4, 4) predicted into ``xo`` (4,), the Jacobian into ``F`` (4, 4).

    The simulator's friction: the speed |v| falls by ``decel`` (m/s^2) and stops at zero
    (no reversal). While the ball rolls through the step, with k = decel dt^2 / 2 and
    U = v v' / |v|, d(pos)/dv = (dt - k / |v|) I + (k / |v|^2) U and
    d(vel)/dv = (1 - decel dt / |v|) I + (decel dt / |v|^2) U; when it stops within the
    step, d(pos)/dv = (|v| I + U) / (2 decel) and d(vel)/dv = 0. The stopped model
    (position kept, velocity zero, F = [I 0; 0 0]) applies to a slow ball (|v| below
    ``stop_speed``) whose velocity is well known (variances below ``stop2``) and that no
    robot is within reach of (``touched``: a robot may push it at any time).

    Returns:
        Whether the stopped model applied.
    """
    k = 0.5 * decel * dt * dt
    vel_var = np.inf if touched else max(P[2, 2], P[3, 3])
    vx, vy = x[2], x[3]
    v = hypot(vx, vy)
    stopped = (v < stop_speed) and (vel_var < stop2)
    safe = max(v, 1e-12)
    t = min(dt, safe / decel)
    dist = safe * t - 0.5 * decel * t * t
    ux, uy = vx / safe, vy / safe
    sp = max(safe - decel * t, 0.0)
    if safe > decel * dt:  # rolls through the step
        ap, bp, av, bv = dt - k / safe, k / (safe * safe), 1.0 - decel * dt / safe, decel * dt / (safe * safe)
    else:
        ap, bp, av, bv = safe / (2 * decel), 1.0 / (2 * decel), 0.0, 0.0
    F[:] = 0.0
    F[0, 0] = F[1, 1] = 1.0
    if stopped:
        xo[0], xo[1], xo[2], xo[3] = x[0], x[1], 0.0, 0.0
    else:
        xo[0], xo[1], xo[2], xo[3] = x[0] + ux * dist, x[1] + uy * dist, ux * sp, uy * sp
        F[0, 2], F[0, 3], F[1, 2], F[1, 3] = bp * (vx * ux) + ap, bp * (vx * uy), bp * (vy * ux), bp * (vy * uy) + ap
        F[2, 2], F[2, 3], F[3, 2], F[3, 3] = bv * (vx * ux) + av, bv * (vx * uy), bv * (vy * ux), bv * (vy * uy) + av
    return stopped


def ball_process_noise(dt: float, accel_sigma: float, contact_accel_sigma: float, stopped_position_sigma: float,
                       stopped_sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4, 4) process noise of the ball over ``dt`` (s): rolling freely, in contact with a
    robot, and stopped.

    White acceleration: sigma_a^2 G G' with G = (dt^2 / 2 I, dt I), for ``accel_sigma``
    and ``contact_accel_sigma`` (m/s^2); the stopped model's diagonal noise has
    ``stopped_position_sigma`` (m) and ``stopped_sigma`` (m/s) per step.
    """
    G = np.array([[0.5 * dt * dt, 0.0], [0.0, 0.5 * dt * dt], [dt, 0.0], [0.0, dt]])
    return (accel_sigma ** 2 * (G @ G.T), contact_accel_sigma ** 2 * (G @ G.T),
            np.diag([stopped_position_sigma ** 2] * 2 + [stopped_sigma ** 2] * 2))
