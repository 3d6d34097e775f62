"""Stateless motion and measurement models with their Jacobians (pure functions).

Conventions (see :mod:`robocup_env.geometry`): a pose is (x, y, theta) in the field
frame; odometry (dx, dy, dtheta) is expressed in the robot frame at the start of the
step; a range/bearing measurement is (r, b) with b counter-clockwise from the robot's
heading. Functions accept single vectors; the ``batch_`` forms take leading axes.
"""

from __future__ import annotations

import math

import numpy as np

from robocup_env.geometry import wrap_angle

__all__ = [
    "odometry_motion", "odometry_jacobians", "odometry_noise", "unicycle_to_odometry",
    "range_bearing", "range_bearing_jacobians", "detection_to_field", "residual_rb",
    "ball_rolling", "ball_rolling_jacobian", "ball_stopped",
]


# ---------------------------------------------------------------------- robot motion
def odometry_motion(pose: np.ndarray, odo: np.ndarray) -> np.ndarray:
    """Pose (3,) after odometry (3,): p' = p + R(theta) [dx, dy], theta' = theta + dtheta."""
    x, y, th = pose
    dx, dy, dth = odo
    c, s = math.cos(th), math.sin(th)
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, wrap_angle(th + dth)])


def odometry_jacobians(pose: np.ndarray, odo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F (3, 3) = d f / d pose, G (3, 3) = d f / d odometry) of :func:`odometry_motion`."""
    th = pose[2]
    dx, dy = odo[0], odo[1]
    c, s = math.cos(th), math.sin(th)
    F = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
    G = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return F, G


def odometry_noise(odo: np.ndarray, trans_frac: float, rot_frac: float, floor: float = 1e-6) -> np.ndarray:
    """Odometry covariance (3, 3), robot frame: sigma = frac * |motion| per axis, plus ``floor``^2."""
    t = math.hypot(odo[0], odo[1])
    return np.diag([(trans_frac * t) ** 2 + floor ** 2, (trans_frac * t) ** 2 + floor ** 2,
                    (rot_frac * abs(odo[2])) ** 2 + floor ** 2])


def unicycle_to_odometry(v: float, omega: float, dt: float) -> np.ndarray:
    """The source study's unicycle input (v, omega) over dt as odometry (v dt, 0, omega dt)."""
    return np.array([v * dt, 0.0, omega * dt])


# ---------------------------------------------------------------------- measurements
def range_bearing(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(r, b) of a field point (2,) seen from pose (3,)."""
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    return np.array([math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - pose[2])])


def range_bearing_jacobians(pose: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H_pose (2, 3), H_point (2, 2)) of :func:`range_bearing`."""
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    q = max(dx * dx + dy * dy, 1e-12)
    r = math.sqrt(q)
    Hp = np.array([[dx / r, dy / r], [-dy / q, dx / q]])
    Hx = np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])
    return Hx, Hp


def residual_rb(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b for (r, b) vectors with the bearing wrapped (filterpy ``residual`` form)."""
    d = np.array(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    d[1] = wrap_angle(np.asarray(d[1], dtype=float))
    return d


def detection_to_field(pose: np.ndarray, pose_cov: np.ndarray, z: np.ndarray, R: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Field position (2,) of a range/bearing detection and its covariance (2, 2).

    The covariance propagates both the measurement noise R (2, 2) and the robot's pose
    uncertainty pose_cov (3, 3): C = J_z R J_z' + J_p P J_p'.
    """
    r, b = z
    a = pose[2] + b
    c, s = math.cos(a), math.sin(a)
    p = np.array([pose[0] + r * c, pose[1] + r * s])
    Jz = np.array([[c, -r * s], [s, r * c]])
    Jp = np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]])
    return p, Jz @ R @ Jz.T + Jp @ pose_cov @ Jp.T


# ---------------------------------------------------------------------- ball
def ball_rolling(state: np.ndarray, dt: float, decel: float) -> np.ndarray:
    """Ball (x, y, vx, vy) after dt with constant deceleration ``decel`` along its velocity.

    Matches the simulator: speed falls by decel * dt and stops at zero (no reversal).
    """
    x, y, vx, vy = state
    v = math.hypot(vx, vy)
    if v <= 1e-12:
        return np.array([x, y, 0.0, 0.0])
    t = min(dt, v / decel)  # time until it stops
    ux, uy = vx / v, vy / v
    dist = v * t - 0.5 * decel * t * t
    v1 = v - decel * t
    return np.array([x + ux * dist, y + uy * dist, ux * v1, uy * v1])


def ball_rolling_jacobian(state: np.ndarray, dt: float, decel: float, eps: float = 1e-6) -> np.ndarray:
    """Jacobian (4, 4) of :func:`ball_rolling` (analytic while rolling, linear CV form at rest)."""
    vx, vy = state[2], state[3]
    v = math.hypot(vx, vy)
    F = np.eye(4)
    if v <= eps:  # at rest: position kept, velocity stays zero
        F[2, 2] = F[3, 3] = 0.0
        return F
    vel = np.array([vx, vy])
    U = np.outer(vel, vel / v)  # v_vec d|v|/dv_vec'
    if v <= decel * dt:  # stops within the step: p' = p + v_vec |v| / (2a), v' = 0
        F[0:2, 2:4] = (v * np.eye(2) + U) / (2 * decel)
        F[2, 2] = F[3, 3] = 0.0
        return F
    # rolls the whole step: p' = p + (dt - a dt^2 / (2|v|)) v_vec, v' = (1 - a dt / |v|) v_vec
    F[0:2, 2:4] = (dt - 0.5 * decel * dt * dt / v) * np.eye(2) + (0.5 * decel * dt * dt / v ** 2) * U
    F[2:4, 2:4] = (1.0 - decel * dt / v) * np.eye(2) + (decel * dt / v ** 2) * U
    return F


def ball_stopped(state: np.ndarray) -> np.ndarray:
    """The stopped-ball model: position kept, velocity zero."""
    return np.array([state[0], state[1], 0.0, 0.0])
