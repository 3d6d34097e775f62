"""Ball estimation for every robot at once (one 4-state EKF per robot in a bank).

State (x, y, vx, vy), field frame. Prediction uses the simulator's friction model
(constant deceleration, stopping at zero speed); below ``stop_speed`` the stopped model
(velocity held at zero) applies. Each ball detection is moved into the field frame with
the robot's own pose uncertainty propagated into its covariance
(:func:`~estimators.models.detection_to_field`, vectorised here). The detection nearest
the track in Mahalanobis distance updates it if it passes the gate.

False positives: a new ball (no track yet, or detections that keep failing the gate, as
after a kick) is only trusted after ``confirm_hits`` detections in a row, each consistent
with the previous one (a Mahalanobis gate on their difference, allowing ``confirm_speed``
of motion between them), at most ``confirm_time`` after it and precise enough
(``confirm_max_sigma``: a far detection alone cannot start a ball). Estimates stay on the
carpet, as the ball does. A track that lies well inside the view but is not seen
for ``max_misses`` frames is dropped ("should have seen it"). Tracks unseen for ``max_age`` seconds are
dropped; position uncertainty is capped meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bank import bank_predict, bank_update, cap_covariance, mahalanobis2, symmetrize

__all__ = ["BallTracker", "BallParams", "batch_ball_predict", "batch_detection_to_field"]


@dataclass(frozen=True)
class BallParams:
    """Tuning of :class:`BallTracker` (SI units)."""

    deceleration: float = 0.3
    stop_speed: float = 0.08
    accel_sigma: float = 0.1  # m/s^2 white acceleration noise while rolling freely
    contact_accel_sigma: float = 3.0  # m/s^2 while a robot is within reach of the ball
    contact_distance: float = 0.45  # m between robot and ball centres that counts as reach
    kick_speed_sigma: float = 0.5  # m/s uncertainty added to the observer's own kick
    stopped_sigma: float = 0.02  # m/s velocity noise per step of a stopped ball
    stopped_position_sigma: float = 0.01  # m per step: a resting ball may be nudged
    gate: float = 13.8
    confirm_speed: float = 4.0  # m/s a ball may move between two confirming detections (a kick: 3)
    confirm_time: float = 0.3  # s between the two confirming detections
    init_speed_sigma: float = 1.0
    max_age: float = 2.0  # s unseen before the track is dropped (an unseen ball is soon moved)
    confirm_gate: float = 9.21  # chi-square 2 dof, 99 %
    confirm_hits: int = 3  # consistent detections in a row before a new ball is trusted
    confirm_max_sigma: float = 0.6  # m; vaguer (far) detections cannot start a ball on their own
    max_speed: float = 4.0  # m/s; faster velocity estimates from two detections are not believed
    field_half_extent: tuple[float, float] = (5.2, 3.7)  # m, detections beyond the carpet are false
    max_sigma: float = 1.0  # m; a track whose position sigma grows beyond this is dropped
    max_misses: int = 4  # frames in view without a detection before the track is dropped


def batch_ball_predict(x: np.ndarray, dt: float, decel: float, stop_speed: float,
                       vel_var: np.ndarray | None = None):
    """Vectorised rolling/stopped prediction: x (N, 4) -> (x', F (N, 4, 4), stopped (N,)).

    The stopped model applies where the speed is below ``stop_speed`` and, if the largest
    velocity variance ``vel_var`` (N,) is given, the velocity is known that well.
    """
    n = len(x)
    vel = x[:, 2:4]
    v = np.hypot(vel[:, 0], vel[:, 1])
    stopped = v < stop_speed if vel_var is None else (v < stop_speed) & (vel_var < stop_speed ** 2)
    safe = np.maximum(v, 1e-12)
    t = np.minimum(dt, safe / decel)
    dist = safe * t - 0.5 * decel * t * t
    u = vel / safe[:, None]
    v1 = np.maximum(safe - decel * t, 0.0)
    x_new = np.concatenate([x[:, :2] + u * dist[:, None], u * v1[:, None]], axis=1)
    F = np.tile(np.eye(4), (n, 1, 1))
    U = vel[:, :, None] * u[:, None, :]  # v_vec d|v|/dv'
    I2 = np.eye(2)
    rolls = safe > decel * dt
    Dp_roll = (dt - 0.5 * decel * dt * dt / safe)[:, None, None] * I2 + (0.5 * decel * dt * dt / safe ** 2)[:, None, None] * U
    Dv_roll = (1.0 - decel * dt / safe)[:, None, None] * I2 + (decel * dt / safe ** 2)[:, None, None] * U
    Dp_stop = (safe[:, None, None] * I2 + U) / (2 * decel)
    F[:, 0:2, 2:4] = np.where(rolls[:, None, None], Dp_roll, Dp_stop)
    F[:, 2:4, 2:4] = np.where(rolls[:, None, None], Dv_roll, 0.0)
    # stopped model: keep position, velocity zero
    if stopped.any():
        x_new[stopped, :2] = x[stopped, :2]
        x_new[stopped, 2:] = 0.0
        F[stopped, :, 2:4] = 0.0
    return x_new, F, stopped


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
    C = JzR @ np.swapaxes(Jz, -1, -2) + pose_P[:, None, :2, :2] + jm + np.swapaxes(jm, -1, -2)
    C += pose_P[:, None, 2, 2, None, None] * (j[..., :, None] * j[..., None, :])
    return p, C


class BallTracker:
    """Batched ball EKF for N robots (see the module docstring)."""

    def __init__(self, n: int, params: BallParams | None = None) -> None:
        self.n = n
        self.params = params or BallParams()
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.x = np.zeros((n, 4))
        self.P = np.tile(np.eye(4), (n, 1, 1))
        self.exists = np.zeros(n, dtype=bool)
        self.age = np.zeros(n)
        self.nis = np.zeros(n)
        self.updated = np.zeros(n, dtype=bool)
        self._cand = np.zeros((n, 2))
        self._cand_C = np.tile(np.eye(2), (n, 1, 1))
        self._cand_t = np.full(n, -np.inf)
        self._cand_hits = np.zeros(n, dtype=int)
        self.misses = np.zeros(n, dtype=int)

    def predict(self, dt: float, contact: np.ndarray | None = None,
                kick: np.ndarray | None = None) -> None:
        """Predict every track over ``dt``.

        Args:
            dt: seconds.
            contact: (N,) tracks whose ball lies within reach of a robot (the observer or
                one it tracks): they get ``contact_accel_sigma`` and no stopped model, as a
                touching robot may push the ball at any time.
            kick: (N, 2) velocity change the observer gave the ball itself this step (it
                knows its own kick command), added before predicting.
        """
        p = self.params
        if kick is not None and kick.any():
            self.x[:, 2:4] += kick
            kicked = np.any(kick != 0, axis=1)
            self.P[kicked, 2, 2] += (p.kick_speed_sigma) ** 2
            self.P[kicked, 3, 3] += (p.kick_speed_sigma) ** 2
        vel_var = np.maximum(self.P[:, 2, 2], self.P[:, 3, 3])
        if contact is not None:
            vel_var = np.where(contact, np.inf, vel_var)  # a touched ball is never "stopped"
        x_new, F, stopped = batch_ball_predict(self.x, dt, p.deceleration, p.stop_speed, vel_var)
        G = np.array([[0.5 * dt * dt, 0.0], [0.0, 0.5 * dt * dt], [dt, 0.0], [0.0, dt]])
        sa = np.full(self.n, p.accel_sigma)
        if contact is not None:
            sa = np.where(contact, p.contact_accel_sigma, sa)
        Q = (sa ** 2)[:, None, None] * (G @ G.T)  # Q = sigma_a^2 G G'
        Q[stopped] = np.diag([p.stopped_position_sigma ** 2] * 2 + [p.stopped_sigma ** 2] * 2)
        x, P = bank_predict(x_new, self.P, F, Q, self.exists, self.x)
        cap = np.array([(2 * p.max_sigma) ** 2] * 2 + [4.0 ** 2] * 2)
        self.x, self.P = x, cap_covariance(symmetrize(P), cap)
        self.age[self.exists] += dt
        # the ball cannot leave the carpet (walls): stop an estimate at its edge
        hx, hy = p.field_half_extent
        out_x, out_y = np.abs(self.x[:, 0]) > hx, np.abs(self.x[:, 1]) > hy
        self.x[:, 0] = np.clip(self.x[:, 0], -hx, hx)
        self.x[:, 1] = np.clip(self.x[:, 1], -hy, hy)
        self.x[out_x, 2] = 0.0
        self.x[out_y, 3] = 0.0
        too_vague = np.maximum(self.P[:, 0, 0], self.P[:, 1, 1]) > p.max_sigma ** 2
        drop = self.exists & ((self.age > p.max_age) | too_vague)
        self.exists[drop] = False

    def update(self, seen: np.ndarray, z: np.ndarray, R: np.ndarray, poses: np.ndarray, pose_P: np.ndarray,
               time: float, field_frame: bool = False, expected: np.ndarray | None = None) -> None:
        """Update with ball detections.

        Args:
            seen: (N, K) which slots hold a detection.
            z: (N, K, 2) range/bearing (or field x, y when ``field_frame``).
            R: (N, K, 2, 2) their covariances.
            poses, pose_P: (N, 3), (N, 3, 3) the robots' pose estimates.
            time: frame time (s).
            field_frame: ``z`` and ``R`` are already field-frame positions.
            expected: (N,) whether each track lies where the camera should see it; a track
                missed ``max_misses`` frames in a row while expected is dropped.
        """
        p = self.params
        self.updated[:] = False
        if seen.shape[1] == 0 or not seen.any():
            self._count_misses(expected)
            return
        if field_frame:
            pts, C = z, R
        else:
            pts, C = batch_detection_to_field(poses, pose_P, z, R)
        hx, hy = p.field_half_extent
        seen = seen & (np.abs(pts[..., 0]) <= hx) & (np.abs(pts[..., 1]) <= hy)
        y = pts - self.x[:, None, :2]
        S = self.P[:, None, :2, :2] + C
        d2 = np.where(seen, mahalanobis2(y, S), np.inf)
        k = np.argmin(d2, axis=1)
        rows = np.arange(self.n)
        best_d2 = d2[rows, k]
        accept = self.exists & (best_d2 < p.gate)
        if accept.any():
            H = np.zeros((self.n, 2, 4))
            H[:, 0, 0] = H[:, 1, 1] = 1.0
            x, P, nis = bank_update(self.x, self.P, y[rows, k], H, C[rows, k], accept)
            self.x, self.P, self.nis = x, symmetrize(P), nis
            self.age[accept] = 0.0
            self.updated |= accept
        self._count_misses(expected)
        # detections not explaining the track: candidates for a new (or kicked) ball
        any_seen = seen.any(axis=1)
        if not any_seen.any():
            return
        free = any_seen & ~accept
        if not free.any():
            return
        # the nearest-range detection is the most reliable one
        rng_key = np.where(seen, z[..., 0] if not field_frame else 0.0, np.inf)
        j = np.where(self.exists, k, np.argmin(rng_key, axis=1))
        self._candidates(free, pts[rows, j], C[rows, j], time)

    def _candidates(self, free: np.ndarray, cand: np.ndarray, candC: np.ndarray, time: float) -> None:
        """Chain the unexplained detections (N, 2) / (N, 2, 2) of the ``free`` robots into
        candidates; a chain of ``confirm_hits`` starts (or restarts) the ball track."""
        p = self.params
        span = np.clip(time - self._cand_t, 0.0, 1e3)
        fresh = (time - self._cand_t) <= p.confirm_time + 1e-9
        Sc = candC + self._cand_C + ((p.confirm_speed * np.where(fresh, span, 0.0)) ** 2)[:, None, None] * np.eye(2)
        near = mahalanobis2(cand - self._cand, Sc) < p.confirm_gate
        precise = np.maximum(candC[:, 0, 0], candC[:, 1, 1]) <= p.confirm_max_sigma ** 2
        chain = free & near & fresh & precise  # consistent with the candidate: one more hit
        self._cand_hits = np.where(chain, self._cand_hits + 1, np.where(free, precise.astype(int), self._cand_hits))
        confirm = free & precise & (self._cand_hits >= p.confirm_hits)
        for i in np.flatnonzero(confirm):
            # the two detections give position and velocity: v = (p2 - p1) / dt with
            # Cov(v) = (C1 + C2) / dt^2 and Cov(p2, v) = C2 / dt; when that velocity is
            # vaguer than init_speed_sigma the ball starts at rest with that sigma instead
            span = max(time - self._cand_t[i], 1e-3)
            Cv = (candC[i] + self._cand_C[i]) / span ** 2
            self.P[i] = np.zeros((4, 4))
            self.P[i, :2, :2] = candC[i]
            v = (cand[i] - self._cand[i]) / span
            if chain[i] and np.max(np.diag(Cv)) <= p.init_speed_sigma ** 2 and np.hypot(*v) <= p.max_speed:
                self.x[i] = (cand[i, 0], cand[i, 1], v[0], v[1])
                self.P[i, :2, 2:] = self.P[i, 2:, :2] = candC[i] / span
                self.P[i, 2:, 2:] = Cv
            else:
                self.x[i] = (cand[i, 0], cand[i, 1], 0.0, 0.0)
                self.P[i, 2:, 2:] = np.eye(2) * p.init_speed_sigma ** 2
            self.exists[i] = True
            self.age[i] = 0.0
            self.updated[i] = True
        self._cand_hits[confirm] = 0
        follow = free & ~confirm  # the newest detection becomes (or extends) the candidate
        self._cand[follow] = cand[follow]
        self._cand_C[follow] = candC[follow]
        self._cand_t[follow] = time
        self._cand_t[confirm] = -np.inf

    def _count_misses(self, expected: np.ndarray | None) -> None:
        if expected is None:
            return
        missed = self.exists & expected & ~self.updated
        self.misses = np.where(self.updated, 0, self.misses + missed)
        drop = self.misses >= self.params.max_misses
        self.exists[drop] = False
        self.misses[drop] = 0
