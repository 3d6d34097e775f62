"""The numpy implementations the compiled kernels replaced, kept as the kernels' oracles.

``tests/estimators/test_kernels.py`` holds the kernels to these (and to the numpy bank
functions of :mod:`estimators.bank`) bit for bit on random inputs.
"""

from __future__ import annotations

import numpy as np

from estimators.bank import mahalanobis2
from robocup_env.camera import range_sigma
from robocup_env.geometry import wrap_angle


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
