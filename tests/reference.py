"""Scalar references: the motion and measurement models for one pose and one point,
written independently of :mod:`estimators.models`, and a filterpy EKF built on them.

``tests/estimators/test_models.py`` holds the production models to these (and both to
finite differences); ``tests/estimators/test_bank.py`` holds the batched filter bank to
:class:`PoseEKF`. Conventions as in :mod:`estimators.models`.

:class:`PoseEKF` is a filterpy ``ExtendedKalmanFilter`` for a robot pose driven by
odometry and updated with range/bearing detections of known landmarks. Measurements
are passed as column vectors and bearings are wrapped through filterpy's ``residual``
argument; ``predict_update`` (which stores the wrong prior) is never used.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from robocup_env.geometry import wrap_angle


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


# ---------------------------------------------------------------------- filterpy EKF
def _stacked_residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.array(a, dtype=float) - np.array(b, dtype=float)
    d[1::2] = wrap_angle(np.asarray(d[1::2], dtype=float))
    return d


class PoseEKF(ExtendedKalmanFilter):
    """filterpy EKF of (x, y, theta) with odometry prediction and landmark updates.

    Args:
        pose: (3,) initial mean.
        cov: (3, 3) initial covariance.
    """

    def __init__(self, pose: np.ndarray, cov: np.ndarray) -> None:
        super().__init__(dim_x=3, dim_z=2)
        self.x = np.asarray(pose, dtype=float).reshape(3, 1)
        self.P = np.asarray(cov, dtype=float).copy()
        self._odo = np.zeros(3)

    def predict_x(self, u=0) -> None:  # noqa: D401 - filterpy hook
        self.x = odometry_motion(self.x[:, 0], self._odo).reshape(3, 1)

    def predict_odometry(self, odo: np.ndarray, odo_cov: np.ndarray) -> None:
        """Predict with odometry (3,) of covariance odo_cov (3, 3), robot frame."""
        self._odo = np.asarray(odo, dtype=float)
        F, G = odometry_jacobians(self.x[:, 0], self._odo)
        self.F = F
        self.Q = G @ odo_cov @ G.T  # Q = G Q_odo G'
        self.predict()

    def update_landmarks(self, z: np.ndarray, R: np.ndarray, points: np.ndarray) -> None:
        """One joint update with k range/bearing detections.

        Args:
            z: (k, 2) measurements.
            R: (k, 2, 2) their covariances.
            points: (k, 2) the landmarks' field positions.
        """
        k = len(z)
        Rb = np.zeros((2 * k, 2 * k))
        for i in range(k):
            Rb[2 * i:2 * i + 2, 2 * i:2 * i + 2] = R[i]
        self.dim_z = 2 * k

        def hx(x):
            return np.concatenate([range_bearing(x[:, 0], p) for p in points]).reshape(-1, 1)

        def H(x):
            return np.vstack([range_bearing_jacobians(x[:, 0], p)[0] for p in points])

        self.update(np.asarray(z, dtype=float).reshape(-1, 1), H, hx, R=Rb, residual=_stacked_residual)
        self.x[2, 0] = wrap_angle(float(self.x[2, 0]))

