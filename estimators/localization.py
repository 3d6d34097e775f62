"""Self-localisation of every robot at once: an EKF per robot in one filter bank.

Each step: predict with odometry (noise proportional to the motion, the simulator's
odometry model: :func:`~estimators.models.odometry_step`), then one joint update with all
landmark detections of the frame that pass a Mahalanobis gate
(:func:`~estimators.models.range_bearing`). With landmarks reported by type only, each detection is
associated with the map landmark of its type that has the smallest Mahalanobis distance.

Kidnap recovery: when, over the last ``lost_window`` frames, at least ``lost_min_seen``
landmark detections were made and more than ``lost_fraction`` of them failed the gate,
the robot is declared lost and re-initialised from the landmarks in view by a RANSAC
search over pairs of detections and candidate landmarks (:func:`pose_from_landmarks`).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from robocup_env.field import Field
from robocup_env.geometry import wrap_angle

from .bank import bank_update, symmetrize
from .kernels import localizer_associate, localizer_predict, localizer_update
from .params import check_params
from .percepts import Percepts, diagonal_covariance
from .stages import localize

__all__ = ["SelfLocalizer", "LocalizerParams", "pose_from_landmarks"]


@dataclass(frozen=True)
class LocalizerParams:
    """Tuning of :class:`SelfLocalizer`.

    Attributes:
        odometry_translation, odometry_rotation: odometry noise as fractions of the motion.
        process_floor: std floor added to each odometry axis per step (m, m, rad).
        gate: Mahalanobis gate (chi-square, 2 dof; 13.8 = 99.9 %).
        lost_window, lost_min_seen, lost_fraction: kidnap detection (see module doc).
        reinit_sigma: (m, m, rad) standard deviations after a re-initialisation.
        max_sigma: (m, m, rad) cap of the standard deviations.
    """

    odometry_translation: float = 0.2
    odometry_rotation: float = 0.3
    process_floor: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)
    gate: float = 13.8
    lost_window: int = 10
    lost_min_seen: int = 4
    lost_fraction: float = 0.6
    reinit_sigma: tuple[float, float, float] = (0.3, 0.3, 0.15)
    max_sigma: tuple[float, float, float] = (6.0, 6.0, math.pi)

    def __post_init__(self) -> None:
        check_params(self, positive=("gate", "lost_window", "lost_min_seen", "reinit_sigma", "max_sigma"),
                     integer=("lost_window", "lost_min_seen"), unit=("lost_fraction",))
        for name in ("process_floor", "reinit_sigma", "max_sigma"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"invalid LocalizerParams: {name}={getattr(self, name)!r} (must be 3 numbers: x, y, theta)")


@functools.lru_cache(maxsize=16)
def _eye3(n: int) -> np.ndarray:
    """(n, 3, 3) identities (read-only, shared)."""
    e = np.tile(np.eye(3), (n, 1, 1))
    e.setflags(write=False)
    return e


class SelfLocalizer:
    """Batched self-localisation EKF for N robots (see the module docstring).

    Args:
        field: the landmark map.
        n: number of robots.
        params: tuning.
    """

    def __init__(self, field: Field, n: int, params: LocalizerParams | None = None,
                 camera_range: tuple[float, float] | None = None) -> None:
        self.field = field
        #: optional (camera height m, radial angle sigma rad): with it the range variance of a
        #: landmark detection is the camera model's (:func:`robocup_env.camera.range_sigma`)
        #: at the predicted range instead of the measured one
        self.camera_range = camera_range
        self.n = n
        self.params = params or LocalizerParams()
        self.lm_xy = field.landmark_xy
        self.lm_type = field.landmark_type_codes
        self._max_var = np.square(self.params.max_sigma)
        self._floor_var = np.square(self.params.process_floor)
        self.x = np.zeros((n, 3))
        self.P = np.tile(np.eye(3), (n, 1, 1))
        self.age = np.zeros(n)
        self.nis = np.zeros(n)
        self.used = np.zeros(n, dtype=int)
        self._hist_seen = np.zeros((n, self.params.lost_window), dtype=int)
        self._hist_bad = np.zeros((n, self.params.lost_window), dtype=int)
        self._sum_seen = np.zeros(n, dtype=int)  # row sums of the two history rings
        self._sum_bad = np.zeros(n, dtype=int)
        self._k = -1  # column of the newest frame in the history ring
        self.reinitialised = np.zeros(n, dtype=bool)
        height, angle_sigma = camera_range if camera_range is not None else (0.0, -1.0)
        self._floats = np.array([height, angle_sigma, self.params.gate, self.params.lost_fraction], dtype=float)

    @classmethod
    def for_config(cls, config, field: Field, params: LocalizerParams | None = None) -> "SelfLocalizer":
        """A localiser for every robot of a match: odometry noise from ``config.noise`` and
        landmark range variance from the camera model at the predicted range."""
        cam = config.camera
        params = params or LocalizerParams(odometry_translation=max(config.noise.odometry_translation, 0.01),
                                           odometry_rotation=max(config.noise.odometry_rotation, 0.01))
        return cls(field, config.n_agents, params, camera_range=(float(cam.height), float(cam.radial_angle_sigma)))

    def reset(self, poses: np.ndarray, sigma: tuple[float, float, float] = (0.05, 0.05, 0.03),
              mask: np.ndarray | None = None) -> None:
        """Set the estimates of the masked robots (default all) to ``poses`` (N, 3)."""
        mask = np.ones(self.n, dtype=bool) if mask is None else mask
        self.x[mask] = poses[mask]
        self.P[mask] = np.diag(np.square(sigma))
        self.age[mask] = 0.0
        self._hist_seen[mask] = 0
        self._hist_bad[mask] = 0
        self._sum_seen[mask] = 0
        self._sum_bad[mask] = 0

    def update_field(self, z: np.ndarray, R: np.ndarray, seen: np.ndarray) -> None:
        """Update with direct field-frame pose measurements (the ``global_eye`` sensor).

        Args:
            z: (N, 3) measured x, y (m), theta (rad).
            R: (N, 3, 3) their covariances.
            seen: (N,) which robots have a measurement (the others are unchanged).
        """
        y = z - self.x
        y[:, 2] = wrap_angle(y[:, 2])  # y = z - H x, H = I
        x, P, nis = bank_update(self.x, self.P, y, _eye3(self.n), R, seen)
        x[:, 2] = wrap_angle(x[:, 2])
        self.x, self.P, self.nis = x, symmetrize(P), nis
        self.age[seen] = 0.0

    # ------------------------------------------------------------------ predict
    def predict(self, odo: np.ndarray, dt: float) -> None:
        """Odometry prediction for all robots; ``odo`` (N, 3) robot-frame motion.

        x' = x + R(theta) (dx, dy), theta' = theta + dtheta; P' = F P F' + G Q_odo G' with
        F the identity plus the heading column (-gy, gx) of the field-frame displacement
        (gx, gy), and G Q_odo G' the odometry noise rotated into the field frame.
        """
        localizer_predict(*self.prediction_args(odo, dt))

    def prediction_args(self, odo: np.ndarray, dt: float) -> tuple:
        """The arguments of :func:`~estimators.kernels.localizer_predict` that :meth:`predict`
        calls it with (for kernels that predict several filters in one call,
        :func:`~estimators.stages.predict_filters`); ``odo`` (N, 3) C-contiguous."""
        p = self.params
        return (self.x, self.P, odo, p.odometry_translation ** 2, p.odometry_rotation, self._floor_var, self._max_var,
                self.age, float(dt))

    # ------------------------------------------------------------------ update
    def associate(self, pc: Percepts):
        """Flat association of this frame's landmark detections (one kernel call).

        Returns (owner, landmark, y, H, r, d2, ok, seen_n, bad_n): per detection the
        observing robot, the map landmark (by id, or by Mahalanobis gating among landmarks
        of its type), residual (2,), Jacobian (2, 3), range/bearing variances (2,),
        Mahalanobis distance^2 and whether it passes the gate; per robot the number of
        detections and of gated-out ones.
        """
        height, angle_sigma = self.camera_range if self.camera_range is not None else (0.0, -1.0)
        return localizer_associate(self.x, self.P, pc.lm_seen, pc.lm_z, pc.lm_var, pc.lm_id, pc.lm_type, self.lm_xy,
                                   self.lm_type, height, angle_sigma, self.params.gate)

    def update(self, pc: Percepts) -> None:
        """Joint update with the gated landmark detections of this frame; kidnap check
        (one compiled call, :func:`~estimators.stages.localize`, unless a robot is lost)."""
        p = self.params
        if pc.lm_seen.shape[1]:
            self._k = (self._k + 1) % p.lost_window  # the history rings' column of this frame
        if localize(self.x, self.P, self.age, self.nis, self.used, self.reinitialised, self._hist_seen, self._hist_bad,
                    self._sum_seen, self._sum_bad, self._k, pc.lm_seen, pc.lm_z, pc.lm_var, pc.lm_id, pc.lm_type,
                    self.lm_xy, self.lm_type, self._floats, p.lost_min_seen):
            return
        self._relocalise(pc)

    def _relocalise(self, pc: Percepts) -> None:
        """The update of a frame in which a robot is lost (its history recorded): every lost
        robot with two detections or more re-initialised from the landmarks in view
        (:func:`pose_from_landmarks`) where that finds a pose, then the joint update."""
        p = self.params
        oi, ids, y, H, r, d2, ok, seen_n, bad_n = self.associate(pc)
        for i in (self._lost() & (seen_n >= 2)).nonzero()[0]:
            s = pc.lm_seen[i]
            pose = pose_from_landmarks(pc.lm_z[i][s], diagonal_covariance(pc.lm_var[i][s]), pc.lm_id[i][s], pc.lm_type[i][s], self.field,
                                       self.x[i])
            if pose is not None:
                self.x[i] = pose
                self.P[i] = np.diag(np.square(p.reinit_sigma))
                self._hist_seen[i] = 0
                self._hist_bad[i] = 0
                self._sum_seen[i] = self._sum_bad[i] = 0
                self.reinitialised[i] = True
        if self.reinitialised.any():
            oi, ids, y, H, r, d2, ok, _, _ = self.associate(pc)
        self.x, self.P, self.nis, self.used = localizer_update(self.x, self.P, oi, y, H, r, ok)
        self.age[self.used > 0] = 0.0

    def _lost(self) -> np.ndarray:
        """(N,) robots whose recent landmark detections mostly failed the gate."""
        p = self.params
        ns, nb = self._sum_seen, self._sum_bad
        return (ns >= p.lost_min_seen) & (nb > p.lost_fraction * np.maximum(ns, 1))


def pose_from_landmarks(z: np.ndarray, R: np.ndarray, ids: np.ndarray, types: np.ndarray, field: Field,
                        prior: np.ndarray | None = None) -> np.ndarray | None:
    """Robot pose (3,) from k >= 2 landmark detections by RANSAC over pairs, or None.

    Args:
        z: (k, 2) range/bearing detections.
        R: (k, 2, 2) their covariances.
        ids: (k,) landmark ids or -1 where only the type is known.
        types: (k,) landmark type codes.
        field: the map.
        prior: (3,) tie-breaker: among equally good hypotheses (the symmetric field seen
            by type only) the one nearest the prior wins.
    """
    k = len(z)
    if k < 2:
        return None
    q = np.stack([z[:, 0] * np.cos(z[:, 1]), z[:, 0] * np.sin(z[:, 1])], axis=1)  # robot frame
    sig = np.sqrt(R[:, 0, 0]) + z[:, 0] * np.sqrt(R[:, 1, 1])  # rough field-frame sigma
    xy, tc = field.landmark_xy, field.landmark_type_codes
    cands = [np.array([ids[i]]) if ids[i] >= 0 else np.flatnonzero(tc == types[i]) for i in range(k)]
    best, best_key = None, None
    for i, j in itertools.combinations(range(k), 2):
        dq = q[j] - q[i]
        lq = math.hypot(*dq)
        if lq < 0.3:
            continue
        tol = 3.0 * math.hypot(sig[i], sig[j]) + 0.1
        for li in cands[i]:
            for lj in cands[j]:
                if li == lj:
                    continue
                dp = xy[lj] - xy[li]
                if abs(math.hypot(*dp) - lq) > tol:
                    continue
                th = math.atan2(dp[1], dp[0]) - math.atan2(dq[1], dq[0])
                c, s = math.cos(th), math.sin(th)
                t = xy[li] - np.array([c * q[i, 0] - s * q[i, 1], s * q[i, 0] + c * q[i, 1]])
                f = np.stack([t[0] + c * q[:, 0] - s * q[:, 1], t[1] + s * q[:, 0] + c * q[:, 1]], axis=1)
                err = np.full(k, np.inf)
                for m in range(k):
                    err[m] = np.min(np.hypot(*(xy[cands[m]] - f[m]).T))
                inl = err < 3.0 * sig + 0.1
                pose = np.array([t[0], t[1], wrap_angle(th)])
                spread = float(np.sum(np.minimum(err, 3.0 * sig + 0.1) / (sig + 0.05)))
                dprior = 0.0 if prior is None else float(np.hypot(*(pose[:2] - prior[:2])))
                key = (-int(inl.sum()), round(spread, 1), dprior)
                if best_key is None or key < best_key:
                    best, best_key = pose, key
    if best is None or -best_key[0] < 2:
        return None
    return best
