"""Reference filters on filterpy, the yardstick the batched bank is tested against.

:class:`PoseEKF` is a filterpy ``ExtendedKalmanFilter`` for a robot pose driven by
odometry and updated with range/bearing detections of known landmarks. Measurements
are passed as column vectors and bearings are wrapped through filterpy's ``residual``
argument; ``predict_update`` (which stores the wrong prior) is never used.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from robocup_env.geometry import wrap_angle

from .models import odometry_jacobians, odometry_motion, range_bearing, range_bearing_jacobians

__all__ = ["PoseEKF"]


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

