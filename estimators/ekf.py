"""``EKFBelief``: every robot runs its own filters on its own percepts.

Per robot and step: self-localisation (:mod:`estimators.localization`), the ball
(:mod:`estimators.ball`) and tracks of the other robots (:mod:`estimators.tracks`).
Self-localisation and ball run for all robots in one filter bank; robot tracks are kept
per observer.

Starting knowledge: at ``reset`` each robot knows its kick-off pose (or the pose the
reset options gave it, unless ``trust_reset_poses=False``, which turns a placement into
a kidnapping) with sigma 5 cm / 3 cm / 0.03 rad; after a goal (``infos[a]["kickoff"]``)
robots know the formation again and that the ball is on the centre spot.

Teammates: with anonymous detections (``robot_identity="team"``) confirmed own-team
tracks are given teammate names by continuity (Hungarian assignment to the named
teammates' last positions, starting from the formation). With ``"full"`` identity the
names come from the detections.
"""

from __future__ import annotations

import numpy as np

from robocup_env.geometry import wrap_angle

from .ball import BallParams, BallTracker, batch_detection_to_field
from .bank import bank_update, symmetrize
from .belief import Belief, Estimate
from .localization import LocalizerParams, SelfLocalizer
from .percepts import Percepts, read_percepts
from .tracks import RobotTracker, TrackerParams, assign_identities, cone_visibility
from .wrappers import BeliefWrapper

__all__ = ["EKFBelief"]


class EKFBelief(BeliefWrapper):
    """Per-robot EKF belief states (see the module docstring).

    Args:
        env: a ``robocup_env`` parallel env.
        localizer: self-localisation tuning (default: the env's odometry noise).
        ball: ball tuning (default: the env's ball friction).
        tracker: robot-track tuning.
        trust_reset_poses: whether robots are told where reset options placed them.
        opponent_slots, overlay_agent: see :class:`BeliefWrapper`.
    """

    def __init__(self, env, localizer: LocalizerParams | None = None, ball: BallParams | None = None,
                 tracker: TrackerParams | None = None, trust_reset_poses: bool = True,
                 opponent_slots: int | None = None, overlay_agent: str | None = None) -> None:
        super().__init__(env, opponent_slots=opponent_slots, overlay_agent=overlay_agent)
        cfg = self.config
        self.localizer_params = localizer or LocalizerParams(
            odometry_translation=max(cfg.noise.odometry_translation, 0.01),
            odometry_rotation=max(cfg.noise.odometry_rotation, 0.01))
        self.ball_params = ball or BallParams(
            deceleration=cfg.ball.deceleration, stop_speed=cfg.ball.stop_speed,
            field_half_extent=(cfg.field.carpet_half_length, cfg.field.carpet_half_width))
        self.tracker_params = tracker or TrackerParams()
        self.trust_reset_poses = trust_reset_poses
        base = env.unwrapped
        self._layout = base.layout
        self._field = base.field
        n = len(self.possible_agents)
        self.localizer = SelfLocalizer(self._field, n, self.localizer_params)
        self.balls = BallTracker(n, self.ball_params)
        self.trackers = [RobotTracker(self.tracker_params) for _ in range(n)]
        self._mates: list[dict[str, np.ndarray]] = [{} for _ in range(n)]
        self._team = np.array([1] * cfg.team_size + [-1] * cfg.team_size)

    # ------------------------------------------------------------------ lifecycle
    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        poses = self._initial_poses(options, "blue", self.trust_reset_poses)
        self.localizer.reset(poses)
        self.balls.reset()
        if "ball" not in options:
            self._know_ball_at_centre()
        for t in self.trackers:
            t.reset()
        self._reset_mates(poses)

    def _know_ball_at_centre(self) -> None:
        self.balls.x[:] = 0.0
        self.balls.P[:] = np.diag([0.01, 0.01, 1e-4, 1e-4])
        self.balls.exists[:] = True
        self.balls.age[:] = 0.0

    def _reset_mates(self, poses: np.ndarray) -> None:
        n = len(self.possible_agents)
        for i in range(n):
            self._mates[i] = {a: poses[j, :2].copy() for j, a in enumerate(self.possible_agents)
                              if self._team[j] == self._team[i] and j != i}

    def _estimate(self, obs: dict, infos: dict) -> dict[str, Belief]:
        agents = self.possible_agents
        stacked = np.stack([obs[a] for a in agents]).astype(np.float64)
        pc = read_percepts(stacked, self._layout)
        first = infos[agents[0]]
        dt = self.config.dt
        restarted = bool(first.get("kickoff")) and pc.time > 0
        if restarted:
            kicking = "red" if first.get("goal") == "blue" else "blue"
            poses = self._initial_poses({}, kicking)
            self.localizer.reset(poses)
            self.balls.reset()
            self._know_ball_at_centre()
            for t in self.trackers:
                t.reset()
            self._reset_mates(poses)
        elif pc.time > 0:
            self.localizer.predict(pc.odometry, dt)
            self.balls.predict(dt)
            for t in self.trackers:
                t.predict(dt)
        if pc.mode == "camera":
            self.localizer.update(pc)
            self.balls.update(pc.ball_seen, pc.ball_z, pc.ball_R, self.localizer.x, self.localizer.P, pc.time,
                              expected=self._ball_expected(pc))
            self._update_tracks_camera(pc)
        else:
            self._update_global(pc)
        return self._beliefs(pc.time)

    # ------------------------------------------------------------------ updates
    def _ball_expected(self, pc: Percepts) -> np.ndarray:
        """(N,) whether each robot's ball estimate lies well inside its current view and
        no robot it tracks stands in front of it ("should have seen it")."""
        cam = self.config.camera
        loc, b = self.localizer.x, self.balls.x
        d = b[:, :2] - loc[:, :2]
        r = np.hypot(d[:, 0], d[:, 1])
        off = np.abs(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - loc[:, 2] - pc.head_yaw))
        sig = np.sqrt(np.maximum(self.balls.P[:, 0, 0], self.balls.P[:, 1, 1]))
        inside = (off < 0.7 * cam.fov / 2) & (r < 0.7 * cam.ball_range) & (r > cam.min_ground_range + 0.2)
        inside &= sig < 0.5
        for i in np.flatnonzero(inside):
            for t in self.trackers[i].tracks:
                v = t.mean - loc[i, :2]
                along = v @ d[i] / max(r[i], 1e-9)
                if 0 < along < r[i] and abs(v[0] * d[i, 1] - v[1] * d[i, 0]) / max(r[i], 1e-9) < 0.35:
                    inside[i] = False
                    break
        return inside

    def _update_tracks_camera(self, pc: Percepts) -> None:
        cam = self.config.camera
        pts, C = batch_detection_to_field(self.localizer.x, self.localizer.P, pc.rb_z, pc.rb_R)
        for i, tracker in enumerate(self.trackers):
            s = pc.rb_seen[i]
            vis = cone_visibility(self.localizer.x[i], pc.head_yaw[i], cam.fov, cam.robot_range)
            tracker.update(pts[i][s], C[i][s], pc.rb_team[i][s].astype(int), pc.rb_ident[i][s], vis)

    def _update_global(self, pc: Percepts) -> None:
        n = len(self.possible_agents)
        idx = np.arange(n)
        own = pc.ge_robots[idx, idx]  # (N, 4) seen, x, y, theta of oneself
        seen = own[:, 0] > 0.5
        loc = self.localizer
        y = own[:, 1:4] - loc.x
        y[:, 2] = wrap_angle(y[:, 2])
        H = np.tile(np.eye(3), (n, 1, 1))
        x, P, nis = bank_update(loc.x, loc.P, y, H, pc.ge_robots_R[idx, idx], seen)
        x[:, 2] = wrap_angle(x[:, 2])
        loc.x, loc.P, loc.nis = x, symmetrize(P), nis
        loc.age[seen] = 0.0
        self.balls.update(pc.ge_ball[:, :1] > 0.5, pc.ge_ball[:, None, 1:3], pc.ge_ball_R[:, None],
                          loc.x, loc.P, pc.time, field_frame=True)
        always = lambda pts: np.ones(len(pts), dtype=bool)  # noqa: E731 - every robot is measured
        for i, tracker in enumerate(self.trackers):
            others = np.flatnonzero((pc.ge_robots[i, :, 0] > 0.5) & (idx != i))
            tracker.update(pc.ge_robots[i, others, 1:3], pc.ge_robots_R[i, others, :2, :2],
                           self._team[others] * self._team[i], others, always)

    # ------------------------------------------------------------------ beliefs
    def _beliefs(self, time: float) -> dict[str, Belief]:
        out = {}
        loc, balls = self.localizer, self.balls
        for i, a in enumerate(self.possible_agents):
            self_pose = Estimate(loc.x[i].copy(), loc.P[i].copy(), float(loc.age[i]))
            ball = Estimate(balls.x[i].copy(), balls.P[i].copy(), float(balls.age[i])) if balls.exists[i] else None
            confirmed = self.trackers[i].confirmed()
            mates: dict[str, Estimate] = {}
            own = [t for t in confirmed if t.team > 0]
            named = {self.possible_agents[t.ident]: t for t in own if t.ident >= 0}
            anon = [t for t in own if t.ident < 0]
            if anon:
                prev = {k: v for k, v in self._mates[i].items() if k not in named}
                for name, c in assign_identities(prev, [t.mean for t in anon]).items():
                    named[name] = anon[c]
            for name, t in named.items():
                mates[name] = Estimate(t.mean.copy(), t.cov.copy(), t.age)
                self._mates[i][name] = t.mean.copy()
            opps = [Estimate(t.mean.copy(), t.cov.copy(), t.age) for t in confirmed if t.team <= 0]
            out[a] = Belief(a, time, self_pose, ball, mates, opps)
        return out
