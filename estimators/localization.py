"""Self-localisation of every robot at once: an EKF per robot in one filter bank.

Each step: predict with odometry (noise proportional to the motion, the simulator's
odometry model), then one joint update with all landmark detections of the frame that
pass a Mahalanobis gate. With landmarks reported by type only, each detection is
associated with the map landmark of its type that has the smallest Mahalanobis distance.

Kidnap recovery: when, over the last ``lost_window`` frames, at least ``lost_min_seen``
landmark detections were made and more than ``lost_fraction`` of them failed the gate,
the robot is declared lost and re-initialised from the landmarks in view by a RANSAC
search over pairs of detections and candidate landmarks (:func:`pose_from_landmarks`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from robocup_env.field import Field
from robocup_env.geometry import wrap_angle

from .bank import bank_predict, bank_update, cap_covariance, symmetrize
from .percepts import Percepts

__all__ = ["SelfLocalizer", "LocalizerParams", "pose_from_landmarks", "batch_range_bearing"]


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
    process_floor: tuple[float, float, float] = (0.002, 0.002, 0.002)
    gate: float = 13.8
    lost_window: int = 10
    lost_min_seen: int = 4
    lost_fraction: float = 0.6
    reinit_sigma: tuple[float, float, float] = (0.3, 0.3, 0.15)
    max_sigma: tuple[float, float, float] = (6.0, 6.0, math.pi)


def batch_range_bearing(poses: np.ndarray, points: np.ndarray):
    """Predicted (r, b) and Jacobian wrt pose for points of each robot.

    Args:
        poses: (N, 3).
        points: (N, K, 2) field points per robot.

    Returns:
        zhat (N, K, 2), H (N, K, 2, 3).
    """
    dx = points[..., 0] - poses[:, None, 0]
    dy = points[..., 1] - poses[:, None, 1]
    q = np.maximum(dx * dx + dy * dy, 1e-12)
    r = np.sqrt(q)
    zhat = np.stack([r, wrap_angle(np.arctan2(dy, dx) - poses[:, None, 2])], axis=-1)
    H = np.zeros(points.shape[:-1] + (2, 3))
    H[..., 0, 0], H[..., 0, 1] = -dx / r, -dy / r
    H[..., 1, 0], H[..., 1, 1], H[..., 1, 2] = dy / q, -dx / q, -1.0
    return zhat, H


def _mahalanobis2(y: np.ndarray, S: np.ndarray) -> np.ndarray:
    """y' S^-1 y for (..., 2) residuals and (..., 2, 2) covariances (closed form)."""
    a, b, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
    det = np.maximum(a * d - b * b, 1e-300)
    return (d * y[..., 0] ** 2 - 2 * b * y[..., 0] * y[..., 1] + a * y[..., 1] ** 2) / det


class SelfLocalizer:
    """Batched self-localisation EKF for N robots (see the module docstring).

    Args:
        field: the landmark map.
        n: number of robots.
        params: tuning.
    """

    def __init__(self, field: Field, n: int, params: LocalizerParams | None = None) -> None:
        self.field = field
        self.n = n
        self.params = params or LocalizerParams()
        self.lm_xy = field.landmark_xy
        self.lm_type = field.landmark_type_codes
        self._max_var = np.square(self.params.max_sigma)
        self.x = np.zeros((n, 3))
        self.P = np.tile(np.eye(3), (n, 1, 1))
        self.age = np.zeros(n)
        self.nis = np.zeros(n)
        self.used = np.zeros(n, dtype=int)
        self._hist_seen = np.zeros((n, self.params.lost_window), dtype=int)
        self._hist_bad = np.zeros((n, self.params.lost_window), dtype=int)
        self.reinitialised = np.zeros(n, dtype=bool)

    def reset(self, poses: np.ndarray, sigma: tuple[float, float, float] = (0.05, 0.05, 0.03),
              mask: np.ndarray | None = None) -> None:
        """Set the estimates of the masked robots (default all) to ``poses`` (N, 3)."""
        mask = np.ones(self.n, dtype=bool) if mask is None else mask
        self.x[mask] = poses[mask]
        self.P[mask] = np.diag(np.square(sigma))
        self.age[mask] = 0.0
        self._hist_seen[mask] = 0
        self._hist_bad[mask] = 0

    # ------------------------------------------------------------------ predict
    def predict(self, odo: np.ndarray, dt: float) -> None:
        """Odometry prediction for all robots; ``odo`` (N, 3) robot-frame motion."""
        p = self.params
        th = self.x[:, 2]
        c, s = np.cos(th), np.sin(th)
        dx, dy, dth = odo[:, 0], odo[:, 1], odo[:, 2]
        x_new = np.stack([self.x[:, 0] + c * dx - s * dy, self.x[:, 1] + s * dx + c * dy,
                          wrap_angle(th + dth)], axis=1)
        F = np.tile(np.eye(3), (self.n, 1, 1))
        F[:, 0, 2] = -s * dx - c * dy
        F[:, 1, 2] = c * dx - s * dy
        G = np.zeros((self.n, 3, 3))
        G[:, 0, 0], G[:, 0, 1], G[:, 1, 0], G[:, 1, 1], G[:, 2, 2] = c, -s, s, c, 1.0
        t = np.hypot(dx, dy)
        fl = np.asarray(p.process_floor)
        qd = np.stack([(p.odometry_translation * t) ** 2 + fl[0] ** 2, (p.odometry_translation * t) ** 2 + fl[1] ** 2,
                       (p.odometry_rotation * np.abs(dth)) ** 2 + fl[2] ** 2], axis=1)
        Q = G @ (qd[:, :, None] * np.eye(3)) @ np.swapaxes(G, 1, 2)  # Q = G Q_odo G'
        self.x, P = bank_predict(x_new, self.P, F, Q)
        self.P = cap_covariance(symmetrize(P), self._max_var)
        self.age += dt

    # ------------------------------------------------------------------ update
    def associate(self, pc: Percepts):
        """Map landmark per detection (N, S) (-1 where none), residuals, H, R and d^2."""
        seen, z, R = pc.lm_seen, pc.lm_z, pc.lm_R
        ids = pc.lm_id.copy()
        need = seen & (ids < 0)
        if need.any():
            L = len(self.lm_xy)
            pts = np.broadcast_to(self.lm_xy, (self.n, L, 2))
            zh, Hl = batch_range_bearing(self.x, pts)  # (N, L, 2), (N, L, 2, 3)
            Sl = Hl @ self.P[:, None] @ np.swapaxes(Hl, -1, -2)  # (N, L, 2, 2)
            y = z[:, :, None, :] - zh[:, None, :, :]  # (N, S, L, 2)
            y[..., 1] = wrap_angle(y[..., 1])
            d2 = _mahalanobis2(y, Sl[:, None] + R[:, :, None])
            d2 = np.where(pc.lm_type[:, :, None] == self.lm_type[None, None, :], d2, np.inf)
            best = np.argmin(d2, axis=2)
            ids = np.where(need, best, ids)
        ids_c = np.where(seen, ids, 0)
        zh, H = batch_range_bearing(self.x, self.lm_xy[ids_c])
        y = z - zh
        y[..., 1] = wrap_angle(y[..., 1])
        S = H @ self.P[:, None] @ np.swapaxes(H, -1, -2) + R
        d2 = np.where(seen, _mahalanobis2(y, S), np.inf)
        return ids, y, H, R, d2

    def update(self, pc: Percepts) -> None:
        """Joint update with the gated landmark detections of this frame; kidnap check."""
        p = self.params
        seen = pc.lm_seen
        self.reinitialised[:] = False
        if seen.shape[1] == 0:
            return
        ids, y, H, R, d2 = self.associate(pc)
        ok = seen & (d2 < p.gate)
        self._track_consistency(seen, ok)
        lost = self._lost()
        for i in np.flatnonzero(lost & (seen.sum(axis=1) >= 2)):
            pose = pose_from_landmarks(pc.lm_z[i][seen[i]], pc.lm_R[i][seen[i]], pc.lm_id[i][seen[i]],
                                       pc.lm_type[i][seen[i]], self.field, self.x[i])
            if pose is not None:
                self.x[i] = pose
                self.P[i] = np.diag(np.square(p.reinit_sigma))
                self._hist_seen[i] = 0
                self._hist_bad[i] = 0
                self.reinitialised[i] = True
        if self.reinitialised.any():
            ids, y, H, R, d2 = self.associate(pc)
            ok = seen & (d2 < p.gate)
        self.used = ok.sum(axis=1)
        M = int(self.used.max())
        self.nis = np.zeros(self.n)
        if M == 0:
            return
        order = np.argsort(~ok, axis=1, kind="stable")[:, :M]  # accepted first
        take = np.take_along_axis(ok, order, axis=1)  # (N, M)
        yy = np.take_along_axis(y, order[..., None], axis=1) * take[..., None]
        HH = np.take_along_axis(H, order[..., None, None], axis=1) * take[..., None, None]
        RR = np.take_along_axis(R, order[..., None, None], axis=1)
        RR = np.where(take[..., None, None], RR, np.eye(2))
        Ystack = yy.reshape(self.n, 2 * M)
        Hstack = HH.reshape(self.n, 2 * M, 3)
        Rstack = np.zeros((self.n, 2 * M, 2 * M))
        for k in range(M):
            Rstack[:, 2 * k:2 * k + 2, 2 * k:2 * k + 2] = RR[:, k]
        has = self.used > 0
        x, P, nis = bank_update(self.x, self.P, Ystack, Hstack, Rstack, has)
        x[:, 2] = wrap_angle(x[:, 2])
        self.x, self.P, self.nis = x, symmetrize(P), nis
        self.age[has] = 0.0

    def _track_consistency(self, seen: np.ndarray, ok: np.ndarray) -> None:
        self._hist_seen = np.roll(self._hist_seen, 1, axis=1)
        self._hist_bad = np.roll(self._hist_bad, 1, axis=1)
        self._hist_seen[:, 0] = seen.sum(axis=1)
        self._hist_bad[:, 0] = (seen & ~ok).sum(axis=1)

    def _lost(self) -> np.ndarray:
        p = self.params
        ns, nb = self._hist_seen.sum(axis=1), self._hist_bad.sum(axis=1)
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
