"""Ball estimation for every robot at once (one 4-state EKF per robot in a bank).

State (x, y, vx, vy), field frame. Prediction uses the simulator's friction model
(constant deceleration, stopping at zero speed); below ``stop_speed`` the stopped model
(velocity held at zero) applies (:func:`~estimators.models.ball_roll`,
:func:`~estimators.models.ball_process_noise`). Each ball detection is moved into the
field frame with the robot's own pose uncertainty propagated into its covariance
(:func:`~estimators.models.batch_detection_to_field`). The detection nearest
the track in Mahalanobis distance updates it if it passes the gate.

False positives: a new ball (no track yet, or detections that keep failing the gate, as
after a kick) is only trusted after ``confirm_hits`` detections in a row, each consistent
with the previous one (a Mahalanobis gate on their difference, allowing ``confirm_speed``
of motion between them), at most ``confirm_time`` after it and precise enough
(``confirm_max_sigma``: a far detection alone cannot start a ball). Estimates stay on the
carpet, as the ball does. A track that lies well inside the view but is not seen
for ``max_misses`` frames is dropped ("should have seen it"). Tracks unseen for ``max_age`` seconds are
dropped; position uncertainty is capped meanwhile. While a ball is not seen its position
spreads at ``unseen_move_rate`` (m^2/s): robots out of view may have moved it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import ball_predict, ball_propagate, ball_update
from .models import ball_process_noise, batch_detection_to_field
from .params import check_params
from .stages import ball_camera, ball_motion

__all__ = ["BallTracker", "BallParams", "at_rest"]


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
    # m^2/s of position variance added while the ball is not seen: robots out of view may
    # have moved it. Calibrated with ``python -m benchmarks.estimation --ball-ages`` (4 v 4
    # random walkers): without it the median NEES of balls unseen for 0.05 s and more is 4.6
    # to 7.5 (a chi-square with 2 dof has 1.39); with it about 2, and the RMSE is no worse
    # at any age. 0 turns it off
    unseen_move_rate: float = 0.05

    def __post_init__(self) -> None:
        check_params(self, positive=("deceleration", "gate", "init_speed_sigma", "max_age", "confirm_gate", "confirm_hits",
                                     "confirm_max_sigma", "max_speed", "field_half_extent", "max_sigma", "max_misses"),
                     integer=("confirm_hits", "max_misses"))
        if len(self.field_half_extent) != 2:
            raise ValueError(f"invalid BallParams: field_half_extent={self.field_half_extent!r} (must be 2 numbers: x, y)")


def at_rest(xy: np.ndarray, var: np.ndarray, speed_var: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Ball states (k, 4) at rest at ``xy`` (k, 2) and their covariances (k, 4, 4): position
    variances ``var`` (k, 2), velocity variance ``speed_var`` (what the referee tells every
    robot: a kick-off on the centre spot, a ball put back on a line)."""
    x = np.zeros((len(xy), 4))
    x[:, :2] = xy
    P = np.zeros((len(xy), 4, 4))
    P[:, 0, 0], P[:, 1, 1] = var[:, 0], var[:, 1]
    P[:, 2, 2] = P[:, 3, 3] = speed_var
    return x, P


class BallTracker:
    """Batched ball EKF for N robots (see the module docstring)."""

    def __init__(self, n: int, params: BallParams | None = None) -> None:
        self.n = n
        self.params = params or BallParams()
        p = self.params
        self._cap = np.array([(2 * p.max_sigma) ** 2] * 2 + [4.0 ** 2] * 2)  # variance cap of x, y, vx, vy
        self._half_extent = np.asarray(p.field_half_extent, dtype=float)
        self._Q_dt = None
        self._no_kick = np.zeros((n, 2))
        self._no_contact = np.zeros(n, dtype=bool)
        # the constants of ball_camera; entries 1, 2 and 9 to 11 are set per frame
        self._camera_floats = np.array([p.gate, 0.0, 0.0, p.confirm_time + 1e-9, p.confirm_speed, p.confirm_gate,
                                        p.confirm_max_sigma ** 2, p.init_speed_sigma ** 2, p.max_speed, 0.0, 0.0, 0.0, 2.0])
        self._camera_ints = np.array([p.max_misses, p.confirm_hits], dtype=np.int64)
        # the constants of ball_motion; entry 0 (dt) and 8 to 12 (the kick model) are set per step
        self._motion_floats = np.array([0.0, p.deceleration, p.stop_speed, p.stop_speed ** 2, p.kick_speed_sigma ** 2,
                                        p.max_age, p.max_sigma ** 2, p.contact_distance, 0.0, 0.0, 0.0, 0.0, 0.0])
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
        self._frame_time: float | None = None  # time of the last camera frame

    def place(self, rows: np.ndarray, xy: np.ndarray, var: np.ndarray, speed_var: float = 1e-4) -> None:
        """Put the ball estimates of ``rows`` at rest (:func:`at_rest`); ages are kept."""
        self.x[rows], self.P[rows] = at_rest(xy, var, speed_var)
        self.exists[rows] = True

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
        if not np.count_nonzero(self.exists):
            return  # only estimates that exist are predicted
        use_kick = kick is not None and bool(kick.any())
        Q_free, Q_contact, Q_stopped = self._process_noise(dt)
        self.x, self.P = ball_predict(self.x, self.P, self.exists, self.age, kick if use_kick else self._no_kick,
                                      use_kick, self._no_contact if contact is None else contact, contact is not None,
                                      float(dt), p.deceleration, p.stop_speed, p.stop_speed ** 2, p.kick_speed_sigma ** 2,
                                      Q_free, Q_contact, Q_stopped, self._cap, self._half_extent, p.max_age,
                                      p.max_sigma ** 2)

    def predict_among(self, dt: float, poses: np.ndarray, mean: np.ndarray, cov: np.ndarray, alive: np.ndarray,
                      cmd: np.ndarray, kick_model: np.ndarray) -> None:
        """:meth:`predict` among robots, in one compiled call (:func:`~estimators.stages.ball_motion`):
        contact where the observer (at ``poses`` (N, 3)) or a robot it tracks (``mean``,
        ``cov``, ``alive`` (N, T, ...), within ``contact_distance`` plus two sigma) reaches
        the ball, and each observer's own kick: command ``cmd`` (N,) (0 without one) with
        ``kick_model`` (5,) robot radius, ball radius, kick reach (m), kick half angle (rad)
        and kick speed (m/s) (:func:`~estimators.stages.own_kicks`)."""
        if not np.count_nonzero(self.exists):
            return  # only estimates that exist are predicted
        ball_motion(*self.motion_args(dt, poses, mean, cov, alive, cmd, kick_model))

    def motion_args(self, dt: float, poses: np.ndarray, mean: np.ndarray, cov: np.ndarray, alive: np.ndarray,
                    cmd: np.ndarray, kick_model: np.ndarray) -> tuple:
        """The arguments of :func:`~estimators.stages.ball_motion` that :meth:`predict_among`
        calls it with (for :func:`~estimators.stages.predict_filters`, which predicts every
        filter in one call)."""
        f = self._motion_floats
        f[0] = dt
        f[8:] = kick_model
        Q_free, Q_contact, Q_stopped = self._process_noise(dt)
        return (self.x, self.P, self.exists, self.age, poses, mean, cov, alive, cmd, Q_free, Q_contact, Q_stopped,
                self._cap, self._half_extent, f)

    def propagate(self, x: np.ndarray, P: np.ndarray, dt: float,
                  contact: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Predict ball estimates that no camera of this tracker updates (teammates'
        reports) over ``dt``: the rolling/stopped model with free-rolling process noise,
        spread at ``unseen_move_rate`` (robots may move an unseen ball), capped and kept on
        the carpet like the tracker's own estimates.

        Args:
            x, P: (k, 4), (k, 4, 4) field-frame ball estimates (not modified).
            contact: (k,) estimates a robot is within reach of (contact noise, never stopped).

        Returns:
            (x', P'), the estimates ``dt`` later.
        """
        p = self.params
        Q_free, Q_contact, Q_stopped = self._process_noise(dt)
        c = np.ascontiguousarray
        touched = self._no_contact[:0] if contact is None else c(contact, dtype=bool)
        return ball_propagate(c(x, dtype=float), c(P, dtype=float), touched, contact is not None, float(dt),
                              p.deceleration, p.stop_speed, p.stop_speed ** 2, Q_free, Q_contact, Q_stopped,
                              p.unseen_move_rate * dt, self._cap, self._half_extent)

    def roll_constants(self, dt: float) -> tuple[np.ndarray, ...]:
        """What :meth:`propagate` hands its compiled model, for kernels that propagate
        estimates in place (:func:`~estimators.kernels.propagate_reports`): (5,) dt,
        deceleration, stop speed, its square and the unseen spread over ``dt`` (m^2); the
        (4, 4) process noise rolling freely, in contact and stopped; the (4,) covariance
        cap; the (2,) carpet half extent."""
        p = self.params
        return (np.array([dt, p.deceleration, p.stop_speed, p.stop_speed ** 2, p.unseen_move_rate * dt]),
                *self._process_noise(dt), self._cap, self._half_extent)

    def _process_noise(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(4, 4) process noise rolling freely, in contact and stopped
        (:func:`~estimators.models.ball_process_noise`, cached per dt)."""
        if self._Q_dt != dt:
            p = self.params
            self._Q = ball_process_noise(dt, p.accel_sigma, p.contact_accel_sigma, p.stopped_position_sigma,
                                         p.stopped_sigma)
            self._Q_dt = dt
        return self._Q

    def update_camera(self, seen: np.ndarray, z: np.ndarray, var: np.ndarray, poses: np.ndarray, pose_P: np.ndarray,
                      time: float, heads: np.ndarray, mean: np.ndarray, alive: np.ndarray,
                      view: tuple[float, float, float]) -> None:
        """:meth:`update` with one camera frame's range/bearing detections, and (when a ball
        exists) misses counted for the balls the camera should have seen: inside ``view``
        (max bearing off the camera axis, max and min range) and not behind a tracked robot
        (:func:`~estimators.kernels.ball_expected`). One compiled call
        (:func:`~estimators.stages.ball_camera`).

        Args:
            seen, z, var: (N, K) detections, (N, K, 2) range/bearing and their variances.
            poses, pose_P: (N, 3), (N, 3, 3) the robots' pose estimates.
            time: frame time (s).
            heads: (N,) head yaws (rad); mean, alive: (N, T, 2), (N, T) the robot tracks.
        """
        p = self.params
        span = 0.0 if self._frame_time is None else max(time - self._frame_time, 0.0)
        self._frame_time = time
        rate = p.unseen_move_rate
        f = self._camera_floats
        f[1] = rate * span if rate > 0 and span > 0 else 0.0
        f[2] = time
        f[9], f[10], f[11] = view
        ball_camera(self.x, self.P, self.exists, self.age, self.updated, self.misses, self._cand, self._cand_C,
                    self._cand_t, self._cand_hits, self.nis, poses, pose_P, seen, z, var, heads, mean, alive,
                    self._half_extent, f, self._camera_ints)

    def update(self, seen: np.ndarray, z: np.ndarray, R: np.ndarray, poses: np.ndarray, pose_P: np.ndarray,
               time: float, field_frame: bool = False, expected: np.ndarray | None = None) -> None:
        """Update with ball detections.

        Args:
            seen: (N, K) which slots hold a detection.
            z: (N, K, 2) range/bearing (or field x, y when ``field_frame``).
            R: (N, K, 2, 2) their covariances, or (N, K, 2) range and bearing variances
                (camera frame only).
            poses, pose_P: (N, 3), (N, 3, 3) the robots' pose estimates.
            time: frame time (s).
            field_frame: ``z`` and ``R`` are already field-frame positions.
            expected: (N,) whether each track lies where the camera should see it; a track
                missed ``max_misses`` frames in a row while expected is dropped.
        """
        p = self.params
        if field_frame:
            pts, C = np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(R, dtype=float)
            rng_key = np.zeros(seen.shape)
        else:
            pts, C = batch_detection_to_field(poses, pose_P, z, R)
            rng_key = np.ascontiguousarray(z[..., 0])
        span = 0.0 if self._frame_time is None else max(time - self._frame_time, 0.0)
        self._frame_time = time
        rate = p.unseen_move_rate
        nis = ball_update(self.x, self.P, self.exists, self.age, self.updated, self.misses, self._cand, self._cand_C,
                          self._cand_t, self._cand_hits, np.ascontiguousarray(seen), pts, C, rng_key, self._half_extent,
                          p.gate, rate * span if rate > 0 and span > 0 else 0.0, expected is not None,
                          self._no_contact if expected is None else np.ascontiguousarray(expected), p.max_misses,
                          float(time), p.confirm_time + 1e-9, p.confirm_speed, p.confirm_gate, p.confirm_max_sigma ** 2,
                          p.confirm_hits, p.init_speed_sigma ** 2, p.max_speed, 2.0)
        if seen.any():
            self.nis = nis
