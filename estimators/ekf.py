"""``EKFBelief``: every robot runs its own filters on its own percepts.

Per robot and step: self-localisation (:mod:`estimators.localization`), the ball
(:mod:`estimators.ball`) and tracks of the other robots (:mod:`estimators.tracks`).
Each of the three runs for all robots at once in array banks.

What a robot knows besides its percepts, and uses:

* its own walk command: a kick with the ball at its feet changes its ball estimate's
  velocity (``kick_speed`` along its heading, uncertain by ``kick_speed_sigma``);
* the referee's calls in ``infos``: after ``ball_out`` the ball lies at rest on the line
  it crossed; after ``kickoff`` everyone stands in the formation and the ball is on the
  centre spot;
* the field and the camera model (landmark map; range variance at a given range).

Starting knowledge: at ``reset`` each robot knows its kick-off pose (or the pose the
reset options gave it, unless ``trust_reset_poses=False``, which turns a placement into
a kidnapping) with sigma 5 cm / 3 cm / 0.03 rad; after a goal (``infos[a]["kickoff"]``)
robots know the formation again and that the ball is on the centre spot.

Teammates: with anonymous detections (``robot_identity="team"``) a newly confirmed
own-team track is given the name of the nearest free teammate (Hungarian assignment to
the teammates' last known positions, starting from the formation) and keeps it. With
``"full"`` identity the names come from the detections.

Between camera frames (``camera_period`` > 1) the filters only predict: an empty
observation is not evidence that anything has gone.

Observations: the belief vector of :class:`~estimators.belief.BeliefLayout`, encoded
straight from the filter arrays; ``belief(agent)`` builds the structured
:class:`~estimators.belief.Belief` on demand.
"""

from __future__ import annotations

import numpy as np

from .ball import BallParams, BallTracker
from .belief import BeliefArrays
from .localization import LocalizerParams, SelfLocalizer
from .percepts import Percepts
from .stages import own_kicks, picture_rows, predict_filters
from .tracks import TrackBank, TrackerParams
from .wrappers import BeliefWrapper

__all__ = ["EKFBelief", "ball_params_for"]


def ball_params_for(config, **changes) -> BallParams:
    """The ball tuning ``EKFBelief`` uses by default for an env ``config`` (with ``changes``).

    Friction and carpet from the config. The global_eye sensor has drop-outs but no false
    positives and sees the whole field, so no confirmation is needed there and no ball is
    moved out of view (``unseen_move_rate`` 0). Detections of consecutive camera frames
    must be able to chain (``confirm_time`` at least one camera interval).
    """
    eye = config.sensor_mode == "global_eye"
    kw = dict(deceleration=config.ball.deceleration, stop_speed=config.ball.stop_speed,
              field_half_extent=(config.field.carpet_half_length, config.field.carpet_half_width),
              confirm_hits=1 if eye else 3, unseen_move_rate=0.0 if eye else BallParams.unseen_move_rate,
              confirm_time=max(BallParams.confirm_time, config.camera_period * config.dt))
    kw.update(changes)
    return BallParams(**kw)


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
        self._ctor_kwargs = {"localizer": localizer, "ball": ball, "tracker": tracker,
                             "trust_reset_poses": trust_reset_poses, "opponent_slots": opponent_slots,
                             "overlay_agent": overlay_agent}
        super().__init__(env, opponent_slots=opponent_slots, overlay_agent=overlay_agent)
        cfg = self.config
        self.ball_params = ball or ball_params_for(cfg)
        self.tracker_params = tracker or TrackerParams()
        self.trust_reset_poses = trust_reset_poses
        n = len(self.possible_agents)
        self.localizer = SelfLocalizer.for_config(cfg, env.unwrapped.field, localizer)
        self.localizer_params = self.localizer.params
        self.balls = BallTracker(n, self.ball_params)
        self.tracks = TrackBank(n, cfg.max_robot_detections + 4, self.team_signs, self.tracker_params)
        rc = cfg.robot  # the kick model of robocup_env.rules.ball_at_feet
        self._kick_model = np.array([rc.radius, cfg.ball.radius, rc.kick_reach, rc.kick_half_angle, rc.kick_speed])
        self._no_kicks = np.zeros(len(self.possible_agents))  # the kick commands when no ball estimate exists (unread)

    # ------------------------------------------------------------------ lifecycle
    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        self._restart(self._initial_poses(options, "blue", self.trust_reset_poses), "ball" not in options)

    def _restart(self, poses: np.ndarray, ball_at_centre: bool) -> None:
        """Every robot at a known pose, no tracks, and (at a kick-off) the ball on the centre spot."""
        self.localizer.reset(poses)
        self.balls.reset()
        if ball_at_centre:
            n = len(self.possible_agents)
            self.balls.place(np.arange(n), np.zeros((n, 2)), np.full((n, 2), 0.01))
        self.tracks.reset(poses)

    def _estimate(self, obs: dict, infos: dict, actions: dict | None) -> BeliefArrays:
        """One estimation step in phases: predict (motion, referee restarts), correct (this
        robot's own percepts), exchange (nothing here; the fused wrapper talks to its
        teammates in it), then the snapshot of the beliefs."""
        pc = self._percepts(obs)
        self.clock.lap("percepts")
        self._predict(pc, infos[self.possible_agents[0]], actions)
        # between camera frames (camera_period > 1) only predict: an empty observation is
        # no evidence, so no misses are counted and the confirmation windows do not move on
        if self.config.camera_frame_at(pc.time):
            self._correct(pc)
        self._exchange(pc, infos)
        return self._picture(pc.time)

    def _predict(self, pc: Percepts, info: dict, actions: dict | None) -> bool:
        """Phase 1: a referee restart (kick-off formation) or the motion prediction of every
        filter; then a ball the referee put back on a line. Returns whether it restarted."""
        lap = self.clock.lap
        kickoff = self._kickoff_poses(info, pc.time)
        if kickoff is not None:
            self._restart(kickoff, ball_at_centre=True)
            return True
        if pc.time > 0:
            # every filter's prediction in one call: the poses, then the balls among them
            # (nothing to predict, touch or kick without a ball estimate), then the tracks
            dt, loc, balls, tb = self.config.dt, self.localizer, self.balls, self.tracks
            cmd = self._kick_commands(actions) if np.count_nonzero(balls.exists) else self._no_kicks
            predict_filters(*loc.prediction_args(pc.odometry, dt),
                            *balls.motion_args(dt, loc.x, tb.mean, tb.cov, tb.alive, cmd, self._kick_model),
                            *tb.prediction_args(dt))
            lap("predict")
        if info.get("ball_out"):
            self._ball_put_back(self.balls)
        return False

    def _correct(self, pc: Percepts) -> None:
        """Phase 2: every robot's filters updated with its own camera frame."""
        lap = self.clock.lap
        if pc.mode != "camera":
            self._update_global(pc)
            return
        self.localizer.update(pc)
        lap("self")
        loc, tb = self.localizer, self.tracks
        self.balls.update_camera(pc.ball_seen, pc.ball_z, pc.ball_var, loc.x, loc.P, pc.time, pc.head_yaw, tb.mean,
                                 tb.alive, self._expected_view())
        lap("ball")
        self._update_tracks_camera(pc)
        lap("robots")

    def _exchange(self, pc: Percepts, infos: dict) -> None:
        """Phase 3: information from teammates. A per-robot EKF has none."""

    def _picture(self, time: float) -> BeliefArrays:
        """The beliefs of this step from the filters (a snapshot): own pose, ball, and the
        confirmed tracks (named teammates and everything else as opponents)."""
        loc, balls, tb = self.localizer, self.balls, self.tracks
        return BeliefArrays.from_filters(time, (loc.x, loc.P, loc.age, balls.exists, balls.x, balls.P, balls.age),
                                   picture_rows(tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, tb.age))

    # ------------------------------------------------------------------ updates
    def _ball_put_back(self, b: BallTracker) -> None:
        """The referee put the ball back on the line it crossed, at rest (``infos["ball_out"]``):
        every estimate of tracker ``b`` moves onto the nearest outer line and stops."""
        rows = b.exists.nonzero()[0]
        on_line, var = self._put_back(b.x[rows], b.P[rows])
        b.place(rows, on_line, var)

    def _put_back(self, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k, 2) positions on the nearest outer line and (k, 2) position variances of ball
        estimates ``x`` (k, 4), ``P`` (k, 4, 4) that the referee put back."""
        fc = self.config.field
        hl, hw = fc.half_length, fc.half_width
        x = x[:, :2]
        side = hw - np.abs(x[:, 1]) < hl - np.abs(x[:, 0])  # nearer a touch line than a goal line
        on_line = np.where(side[:, None], np.column_stack([np.clip(x[:, 0], -hl, hl), np.sign(x[:, 1]) * hw]),
                           np.column_stack([np.sign(x[:, 0]) * hl, np.clip(x[:, 1], -hw, hw)]))
        return on_line, np.column_stack([P[:, 0, 0] + 0.01, P[:, 1, 1] + 0.01])

    def _kick_commands(self, actions: dict | None) -> np.ndarray:
        """(N,) each robot's kick command this step (0 without one)."""
        acts = actions or {}
        return np.array([0.0 if (act := acts.get(a)) is None else float(act[3]) for a in self.possible_agents])

    def _own_kicks(self, actions: dict | None, ball_xy: np.ndarray | None = None,
                   known: np.ndarray | None = None) -> np.ndarray:
        """(N, 2) ball velocity change each robot expects from its own kick this step, for
        the ball at ``ball_xy`` (N, 2) where ``known`` (N,) (default: its own estimate)
        (:func:`~estimators.stages.own_kicks`)."""
        ball_xy = self.balls.x[:, :2] if ball_xy is None else ball_xy
        known = self.balls.exists if known is None else known
        c = np.ascontiguousarray
        return own_kicks(self._kick_commands(actions), c(ball_xy, dtype=float), c(known, dtype=bool), self.localizer.x,
                         self._kick_model)

    def _expected_view(self) -> tuple[float, float, float]:
        """The part of the camera's view in which a ball "should have been seen": largest
        bearing off the camera axis (rad), largest and smallest range (m)."""
        cam = self.config.camera
        return 0.9 * cam.fov / 2, 0.8 * cam.ball_range, cam.min_ground_range + 0.2

    def _update_tracks_camera(self, pc: Percepts) -> None:
        cam, loc = self.config.camera, self.localizer
        self.tracks.update_camera(loc.x, loc.P, pc.rb_seen, pc.rb_z, pc.rb_var, pc.rb_team, pc.rb_ident, pc.head_yaw, cam.fov,
                                  cam.robot_range)

    def _update_global(self, pc: Percepts) -> None:
        n = len(self.possible_agents)
        idx = np.arange(n)
        own = pc.ge_robots[idx, idx]  # (N, 4) seen, x, y, theta of oneself
        loc = self.localizer
        loc.update_field(own[:, 1:4], pc.ge_robots_R[idx, idx], own[:, 0] > 0.5)
        self.balls.update(pc.ge_ball[:, :1] > 0.5, pc.ge_ball[:, None, 1:3], pc.ge_ball_R[:, None],
                          loc.x, loc.P, pc.time, field_frame=True)
        seen_r = (pc.ge_robots[:, :, 0] > 0.5) & ~np.eye(n, dtype=bool)
        teams = self.team_signs[None, :] * self.team_signs[:, None]
        idents = np.broadcast_to(idx[None, :], (n, n))
        vis = self.tracks.alive.copy()  # every robot is measured each frame (up to drop-outs)
        self.tracks.update(seen_r, pc.ge_robots[:, :, 1:3], pc.ge_robots_R[:, :, :2, :2], teams, idents, vis)
