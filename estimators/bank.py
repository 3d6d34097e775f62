"""A batched Kalman filter bank: many filters predicted and updated in one array operation.

States are ``x`` (N, n) and covariances ``P`` (N, n, n). Every operation takes a boolean
``mask`` (N,) selecting the filters it applies to; the others are left bit-for-bit
unchanged. Updates use the Joseph form, so covariances stay symmetric positive definite.
The functions are pure (they return new arrays) and are held to the filterpy reference
filters within 1e-9 by the tests.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["bank_predict", "bank_update", "bank_update_position", "bank_update_grouped", "symmetrize", "cap_covariance",
           "mahalanobis2", "inverse2"]


@functools.lru_cache(maxsize=None)
def _eye(n: int) -> np.ndarray:
    """A shared, read-only n x n identity."""
    out = np.eye(n)
    out.setflags(write=False)
    return out


def mahalanobis2(y: np.ndarray, S: np.ndarray) -> np.ndarray:
    """y' S^-1 y for (..., 2) residuals and (..., 2, 2) covariances (closed form)."""
    a, b, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
    det = np.maximum(a * d - b * b, 1e-300)
    return (d * y[..., 0] ** 2 - 2 * b * y[..., 0] * y[..., 1] + a * y[..., 1] ** 2) / det


def inverse2(S: np.ndarray) -> np.ndarray:
    """Inverses of (..., 2, 2) matrices (closed form)."""
    out = np.empty_like(S)
    det = S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] * S[..., 1, 0]
    out[..., 0, 0], out[..., 1, 1] = S[..., 1, 1] / det, S[..., 0, 0] / det
    out[..., 0, 1], out[..., 1, 0] = -S[..., 0, 1] / det, -S[..., 1, 0] / det
    return out


def symmetrize(P: np.ndarray) -> np.ndarray:
    """(P + P') / 2 over the last two axes."""
    return 0.5 * (P + P.swapaxes(-1, -2))


def bank_predict(x_new: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray,
                 mask: np.ndarray | None = None, x_old: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Prediction step.

    Args:
        x_new: (N, n) predicted means f(x) (computed by the caller's motion model).
        P: (N, n, n) covariances.
        F: (N, n, n) motion Jacobians.
        Q: (N, n, n) process noise.
        mask: (N,) filters to predict (default all); others keep ``x_old`` and ``P``.
        x_old: (N, n) current means, required with a mask.

    Returns:
        (x, P) with P = F P F' + Q for the masked filters.
    """
    P_new = F @ P @ F.swapaxes(-1, -2) + Q  # P = F P F' + Q
    if mask is None:
        return x_new, P_new
    m = mask[:, None]
    return np.where(m, x_new, x_old), np.where(m[:, :, None], P_new, P)


def bank_update(x: np.ndarray, P: np.ndarray, y: np.ndarray, H: np.ndarray, R: np.ndarray,
                mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joseph-form update with precomputed residuals.

    Args:
        x: (N, n) means.
        P: (N, n, n) covariances.
        y: (N, m) residuals z - h(x) (angles already wrapped by the caller).
        H: (N, m, n) measurement Jacobians.
        R: (N, m, m) measurement noise.
        mask: (N,) filters with a measurement (default all).

    Returns:
        (x, P, nis): updated means and covariances, and the normalised innovation squared
        y' S^-1 y (N,) (0 where masked out).
    """
    Ht = H.swapaxes(-1, -2)
    S = H @ P @ Ht + R  # S = H P H' + R
    PHt = P @ Ht
    K = np.swapaxes(np.linalg.solve(S, PHt.swapaxes(-1, -2)), -1, -2)  # K = P H' S^-1
    x_new = x + (K @ y[..., None])[..., 0]  # x = x + K y
    n = x.shape[-1]
    I_KH = _eye(n) - K @ H
    P_new = I_KH @ P @ I_KH.swapaxes(-1, -2) + K @ R @ K.swapaxes(-1, -2)  # Joseph form
    nis = (y[..., None, :] @ np.linalg.solve(S, y[..., None]))[..., 0, 0]  # y' S^-1 y
    if mask is None:
        return x_new, P_new, nis
    m = mask[:, None]
    return np.where(m, x_new, x), np.where(m[:, :, None], P_new, P), np.where(mask, nis, 0.0)


def bank_update_position(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joseph-form update of filters whose first two states (a position) are measured directly.

    The same as :func:`bank_update` with H = [I 0] and y = z - x[:, :2], with the 2 x 2
    innovation covariance inverted in closed form (one call instead of two solves).

    Args:
        x: (M, n) means, n >= 2.
        P: (M, n, n) covariances.
        z: (M, 2) measured positions.
        R: (M, 2, 2) their covariances.

    Returns:
        (x, P, nis) of every filter (all are updated).
    """
    y = z - x[:, :2]
    Si = inverse2(P[:, :2, :2] + R)  # S^-1, S = H P H' + R
    K = P[:, :, :2] @ Si  # K = P H' S^-1
    x_new = x + (K @ y[..., None])[..., 0]
    n = x.shape[-1]
    I_KH = np.zeros(P.shape)
    I_KH[:, :, :2] = K
    I_KH = _eye(n) - I_KH
    P_new = I_KH @ P @ I_KH.swapaxes(-1, -2) + K @ R @ K.swapaxes(-1, -2)  # Joseph form
    nis = (y[..., None, :] @ Si @ y[..., None])[..., 0, 0]
    return x_new, P_new, nis


def cap_covariance(P: np.ndarray, max_var: np.ndarray) -> np.ndarray:
    """Scale each covariance so no diagonal entry exceeds ``max_var`` (n,) (correlations kept)."""
    d = P.diagonal(axis1=-2, axis2=-1)
    if (d <= max_var).all():
        return P  # nothing to cap (the scale would be exactly 1)
    scale = np.sqrt(np.minimum(1.0, max_var / np.maximum(d, 1e-300)))
    return P * scale[..., :, None] * scale[..., None, :]


def bank_update_grouped(x: np.ndarray, P: np.ndarray, owner: np.ndarray, y: np.ndarray, H: np.ndarray,
                        r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint update of each filter with its own variable number of measurements.

    Measurements come as one flat list: measurement j (a vector of d independent scalar
    components, e.g. range and bearing) belongs to filter ``owner[j]``. The result equals
    :func:`bank_update` with each filter's measurements stacked and R block-diagonal, but
    only n x n matrices are formed: the gain comes from the information form
    (K = (P^-1 + H' R^-1 H)^-1 H' R^-1) and the covariance from the Joseph form with that
    gain, (I - K H) P (I - K H)' + K R K'.

    Args:
        x: (N, n) means.
        P: (N, n, n) covariances.
        owner: (m,) filter index of each measurement.
        y: (m, d) residuals (angles wrapped).
        H: (m, d, n) Jacobians.
        r: (m, d) variances of the independent components (> 0).

    Returns:
        (x, P, nis): filters without measurements are returned unchanged (nis 0).
    """
    N, n = x.shape
    if len(owner) == 0:
        return x, P, np.zeros(N)
    # one pass gives all three sums: with Ha = [H | y], sum Ha' R^-1 Ha = [[Lam, b], [b', c]]
    # with Lam = sum H' R^-1 H, b = sum H' R^-1 y and c = sum y' R^-1 y
    Ha = np.concatenate([H, y[..., None]], axis=2)  # (m, d, n + 1)
    onehot = (owner[None, :] == np.arange(N)[:, None]).astype(float)  # (N, m) segment sums
    A = (onehot @ ((Ha.swapaxes(-1, -2) / r[:, None, :]) @ Ha).reshape(len(owner), -1)).reshape(N, n + 1, n + 1)
    Lam, b, c = A[:, :n, :n], A[:, :n, n], A[:, n, n]
    Pi = np.linalg.solve(_eye(n) + P @ Lam, P)  # (P^-1 + Lam)^-1 = (I + P Lam)^-1 P, no inverse of P
    Pib = (Pi @ b[..., None])[..., 0]
    KH = Pi @ Lam  # K H = Pi H' R^-1 H
    I_KH = _eye(n) - KH
    P_new = I_KH @ P @ I_KH.swapaxes(-1, -2) + KH @ Pi  # Joseph; K R K' = Pi Lam Pi (Pi symmetric)
    # a filter without measurements has Lam = 0 and b = 0, so it comes out bit for bit
    # unchanged (Pi = P, x + 0, P + 0) and with nis = c = 0
    return x + Pib, P_new, c - (b * Pib).sum(axis=1)  # x + K y; y' S^-1 y by Woodbury
