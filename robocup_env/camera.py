"""Sensor models: the Nao camera cone, the ``global_eye`` sensor and odometry.

All robots are sensed in one vectorised pass over (observer, target, occluder) arrays,
so the cost of a frame does not grow with Python loops over robots. The output is the
flat observation of every robot (see :mod:`robocup_env.spaces` for the layout); the
structured :class:`~robocup_env.types.CameraFrame` is decoded from the same numbers.

Camera model (defaults from ``CameraConfig``, numbers from the SPL and B-Human):

* A target is visible when its centre lies inside the horizontal cone of ``fov`` around
  the head direction (heading + head yaw), within its kind's maximum range, farther
  than ``min_ground_range`` for ground objects (ball, landmarks), and no other robot's
  footprint circle crosses the line of sight (analytic ray-circle test).
* A visible target is detected with probability falling linearly from
  ``detection_prob_near`` at zero range to ``detection_prob_far`` at maximum range.
* Range noise sigma = h / tan(atan(h / d) - radial_angle_sigma) - d, bearing noise sigma =
  ``bearing_sigma_walking`` (``..._standing`` when the robot stands); noise is drawn at
  the true distance, and the reported covariance is the same model evaluated at the
  measured range (the robot does not know the true one).
* False positives: up to two ghost balls and two ghost robots per frame, each present
  with probability ``rate / 2``, uniform in the cone and range.
* Injected faults (:mod:`robocup_env.faults`, off by default): the misled robot's
  landmarks are seen from T(pose) (cone, range, occlusion by the other robots' true
  footprints, noise), and the ghost-seeing camera detects a persistent false ball at the
  ghost spot like a real one. With no fault the sensor stream is exactly as without them.
"""

from __future__ import annotations

import math

import numpy as np

from .config import RoboCupConfig
from .faults import SensorFaults
from .field import Field
from .geometry import wrap_angle
from .kernels import camera_candidates_into, camera_fill, global_eye_fill, odometry
from .spaces import HEADER, SLOT_WIDTH, ObservationLayout

__all__ = ["Sensors", "range_sigma", "measure_odometry", "head_yaws"]

_GHOSTS = 2  # candidate ghost balls / robots per frame


def range_sigma(distance: np.ndarray | float, height: float, angle_sigma: float) -> np.ndarray:
    """Radial standard deviation (m) of a ground point at ``distance`` (m).

    B-Human's camera-geometry model: h / tan(atan(h / d) - angle_sigma) - d.
    """
    far = 0.95 * height / math.tan(angle_sigma) if angle_sigma > 0 else np.inf
    d = np.minimum(np.maximum(distance, 1e-3), far)
    return height / np.tan(np.arctan(height / d) - angle_sigma) - d


#: no false ball of a ghost-seeing camera: (observer, range, bearing), empty (writable, as
#: the fault's arrays, so that camera_fill keeps one signature)
_NO_FALSE_BALL = tuple(np.zeros(0, dtype=t) for t in (np.int64, np.float64, np.float64))
_ORIGIN = np.zeros(3)  # a placeholder pose or spot when no fault is on


def head_yaws(config: RoboCupConfig, time: float, n: int) -> np.ndarray:
    """(n,) head yaw of every robot at ``time``: 0, or a sine scan with staggered phases."""
    cam = config.camera
    if cam.head_mode == "fixed":
        return np.zeros(n)
    phase = 2 * np.pi * (time / cam.scan_period + np.arange(n) / max(n, 1))
    return cam.scan_amplitude * np.sin(phase)


def measure_odometry(config: RoboCupConfig, prev: np.ndarray, now: np.ndarray,
                     noise: np.ndarray) -> np.ndarray:
    """Noisy odometry (n, 3) between two pose arrays (n, 3), in each previous robot frame.

    The forward component is shortened by ``noise.odometry_forward_bias``; noise has
    standard deviation ``odometry_translation * |translation|`` per axis and
    ``odometry_rotation * |rotation|``; ``noise`` (n, 3) are the standard normal draws.
    """
    nc = config.noise
    c = np.ascontiguousarray
    return odometry(c(prev, dtype=float), c(now, dtype=float), c(noise, dtype=float), 1.0 - nc.odometry_forward_bias,
                    nc.odometry_translation, nc.odometry_rotation)


class Sensors:
    """Computes every robot's flat observation from the world state.

    Args:
        config: the match configuration.
        field: the field geometry.
        layout: the observation layout to fill.
    """

    def __init__(self, config: RoboCupConfig, field: Field, layout: ObservationLayout) -> None:
        self.config = config
        self.field = field
        self.layout = layout
        n = config.n_agents
        self.n = n
        cam = config.camera
        L = field.n_landmarks
        self.n_targets = 1 + n + L
        # per-target constants: ball, robots, landmarks
        self._max_range = np.concatenate([[cam.ball_range], np.full(n, cam.robot_range), np.full(L, cam.landmark_range)])
        self._min_range = np.concatenate([[cam.min_ground_range], np.zeros(n), np.full(L, cam.min_ground_range)])
        team = config.team_signs.astype(np.float64)
        # team of target robot relative to observer: +1 same team, -1 other
        self._team_rel = team[:, None] * team[None, :]
        self._not_self = ~np.eye(n, dtype=bool)
        # occluder k may not be the target robot itself
        occ_ok = np.ones((self.n_targets, n), dtype=bool)
        occ_ok[1 + np.arange(n), np.arange(n)] = False
        self._occ_ok = occ_ok
        self._landmarks = field.landmark_xy
        #: the camera's targets (1 + n + L, 2): ball, robots (rewritten every frame), landmarks
        self._targets = np.ascontiguousarray(np.concatenate([np.zeros((1 + self.n, 2)), self._landmarks]), dtype=float)
        self._lm_ident = np.arange(L) + 1.0 if cam.landmark_identity == "id" else np.zeros(L)
        self._lm_type = field.landmark_type_codes + 1.0
        self._robot_ident = (np.arange(n) + 1.0) if cam.robot_identity == "full" else np.zeros(n)
        self._team_factor = 0.0 if cam.robot_identity == "none" else 1.0
        # per (observer, target) / per target slot fields: team, ident, type, section
        T = self.n_targets
        self._team_rel_t = np.zeros((n, T))
        self._team_rel_t[:, 1:1 + n] = self._team_rel * self._team_factor
        self._ident_t = np.concatenate([[0.0], self._robot_ident, self._lm_ident])
        self._type_t = np.concatenate([[0.0], np.zeros(n), self._lm_type])
        self._section = np.concatenate([[0], np.ones(n, dtype=np.int64), np.full(L, 2)]).astype(np.int64)
        if config.sensor_mode == "camera":
            names = ("ball", "robot", "landmark")
            self._section_start = np.array([layout.section_start[k] for k in names])
            self._section_slots = np.array([layout.section_slots[k] for k in names])
        self._ghost_rate = np.repeat([cam.ghost_ball_rate, cam.ghost_robot_rate], _GHOSTS) / _GHOSTS
        self._ghost_max = np.repeat([cam.ball_range, cam.robot_range], _GHOSTS)
        self._ghost_min = np.repeat([cam.min_ground_range, 0.3], _GHOSTS)
        self._far = 0.95 * cam.height / math.tan(cam.radial_angle_sigma) if cam.radial_angle_sigma > 0 else np.inf
        self._bearing_sigmas = np.array([cam.bearing_sigma_walking, cam.bearing_sigma_standing], dtype=float)
        pairs = n * self.n_targets  # (observer, target) candidate buffers of camera_candidates_into
        self._candidates = (np.empty(pairs, dtype=np.int64), np.empty(pairs, dtype=np.int64), np.empty(pairs),
                            np.empty(pairs), np.empty(pairs, dtype=bool), np.empty(pairs))

    # ------------------------------------------------------------------ public
    def observe(self, poses: np.ndarray, ball: np.ndarray, heads: np.ndarray, walking: np.ndarray,
                time: float, odometry: np.ndarray, rng: np.random.Generator,
                camera_on: bool = True, faults: SensorFaults | None = None) -> np.ndarray:
        """Every robot's observation, float64 (n, layout.size).

        Args:
            poses: (n, 3) true robot poses.
            ball: (4,) true ball state.
            heads: (n,) head yaws.
            walking: (n,) bool, whether each robot is walking (selects the bearing noise).
            time: seconds since reset.
            odometry: (n, 3) measured odometry of this step.
            rng: the sensor generator.
            camera_on: False on periods without a camera frame (header only, no slots).
            faults: the injected sensor faults of this frame (see :mod:`robocup_env.faults`),
                or None; their draws come from their own generator, never from ``rng``.
        """
        obs = np.zeros((self.n, self.layout.size))
        obs[:, 0] = time
        obs[:, 1:4] = odometry
        obs[:, 4] = heads
        if camera_on:
            if self.config.sensor_mode == "camera":
                self._camera(obs, poses, ball, heads, walking, rng, faults)
            else:
                self._global_eye(obs, poses, ball, rng, faults)
        return obs

    # ------------------------------------------------------------------ camera
    def _camera(self, obs, poses, ball, heads, walking, rng, faults=None) -> None:
        """Every robot's camera frame into the slots of ``obs`` (two kernel calls around
        the generator draws: one uniform per candidate in the cone and range, two normals
        per detection, then the ghosts' uniforms; the ghost-seeing fault draws from its own
        generator)."""
        cfg, cam, n = self.config, self.config.camera, self.n
        c = np.ascontiguousarray
        poses, heads, walking = c(poses, dtype=float), c(heads, dtype=float), c(walking, dtype=bool)
        targets = self._targets  # (T, 2)
        targets[0] = ball[:2]
        targets[1:1 + n] = poses[:, :2]
        biased = faults is not None and faults.biased >= 0
        oi, tj, d, b, visible, p_det = self._candidates  # buffers: the first m entries are this frame's
        m = camera_candidates_into(
            poses, targets, heads, self._max_range, self._min_range, self._not_self, self._occ_ok, cam.fov / 2,
            cfg.robot.radius, cam.detection_prob_near, cam.detection_prob_far - cam.detection_prob_near,
            faults.biased if biased else -1, c(faults.biased_pose, dtype=float) if biased else _ORIGIN,
            oi, tj, d, b, visible, p_det)
        keep = rng.random(m) < p_det[:m]
        keep &= visible[:m]
        z = rng.standard_normal((np.count_nonzero(keep), 2))
        g = rng.random((n, 2 * _GHOSTS, 4))  # drawn every frame: the stream does not depend on what was seen
        if faults is not None and faults.ghost >= 0:  # the ghost-seeing camera's false ball
            sb = np.where(walking, cam.bearing_sigma_walking, cam.bearing_sigma_standing)
            fi, f_r, f_b = self._fault_ghost(poses, heads, sb, faults)
        else:
            fi, f_r, f_b = _NO_FALSE_BALL
        camera_fill(obs, len(HEADER), SLOT_WIDTH, oi, tj, d, b, keep, z, walking, self._bearing_sigmas, self._section,
                    self._team_rel_t,
                    self._ident_t, self._type_t, g, self._ghost_rate, self._ghost_min, self._ghost_max, heads, cam.fov,
                    self._team_factor, _GHOSTS, fi, f_r, f_b, self._section_start, self._section_slots, cam.height,
                    cam.radial_angle_sigma, self._far)
        # every value lies inside the layout's bounds by construction (bearings wrapped,
        # ranges and variances unbounded above), so no clipping is needed

    def _fault_ghost(self, poses, heads, sb, faults: SensorFaults):
        """The ghost-seeing camera's false ball at ``faults.ghost_spot``, seen like a real ball
        (cone, range, occlusion, the noise model) with probability ``faults.ghost_prob``.
        Draws three variates from ``faults.rng`` per frame whether or not it is seen.
        Returns (observer, range, bearing) arrays of length 0 or 1."""
        cam, i = self.config.camera, faults.ghost
        u = faults.rng.random()
        z = faults.rng.standard_normal(2)
        rel = faults.ghost_spot - poses[i, :2]
        d = math.hypot(rel[0], rel[1])
        bearing = math.atan2(rel[1], rel[0]) - poses[i, 2]
        seen = abs(wrap_angle(bearing - heads[i])) <= cam.fov / 2 and cam.min_ground_range <= d <= cam.ball_range
        if seen and d > 0:
            v = np.delete(poses[:, :2], i, axis=0) - poses[i, :2]  # other robots, relative
            along = (rel[0] * v[:, 0] + rel[1] * v[:, 1]) / d
            perp = np.abs(rel[0] * v[:, 1] - rel[1] * v[:, 0]) / d
            seen = not ((along > 0) & (along < d) & (perp < self.config.robot.radius)).any()
        if not (seen and u < faults.ghost_prob):
            return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
        r = abs(d + float(range_sigma(d, cam.height, cam.radial_angle_sigma)) * z[0])
        return np.array([i]), np.array([r]), np.array([wrap_angle(bearing + sb[i] * z[1])])

    # ------------------------------------------------------------------ global eye
    def _global_eye(self, obs, poses, ball, rng, faults=None) -> None:
        """Every robot's global-eye slots (one kernel call after the generator draws: the
        dropout uniforms and the noise normals; the ghost-seeing fault's one uniform per
        frame from its own generator)."""
        ge, n = self.config.global_eye, self.n
        keep = rng.random((n, 1 + n)) >= ge.dropout
        z = rng.standard_normal((n, 1 + n, 3))
        biased, ghost = -1, -1
        biased_pose, spot = _ORIGIN, _ORIGIN
        if faults is not None:
            if faults.biased >= 0:  # the misled robot measures itself at T(pose)
                biased, biased_pose = faults.biased, np.ascontiguousarray(faults.biased_pose, dtype=float)
            if faults.ghost >= 0 and faults.rng.random() < faults.ghost_prob:  # one variate per frame
                ghost, spot = faults.ghost, np.ascontiguousarray(faults.ghost_spot, dtype=float)
        layout = self.layout
        global_eye_fill(obs, len(HEADER), layout.section_start["ball"], layout.section_start["robot"], keep, z,
                        np.ascontiguousarray(ball, dtype=float), np.ascontiguousarray(poses, dtype=float),
                        float(ge.position_sigma), float(ge.heading_sigma), biased, biased_pose, ghost, spot)
