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

from robocup_env.geometry import wrap_angle
from robocup_env.rules import ball_at_feet

from .ball import BallParams, BallTracker, batch_detection_to_field
from .bank import bank_update, symmetrize
from .belief import Belief, Estimate
from .localization import LocalizerParams, SelfLocalizer
from .percepts import Percepts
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
        self._rows = np.arange(n)
        #: index of each robot's first teammate in possible_agents (teammate slots count from it)
        self._mate_offset = np.where(self.team_signs > 0, 0, cfg.team_size)

    # ------------------------------------------------------------------ lifecycle
    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        self._restart(self._initial_poses(options, "blue", self.trust_reset_poses), "ball" not in options)

    def _restart(self, poses: np.ndarray, ball_at_centre: bool) -> None:
        """Every robot at a known pose, no tracks, and (at a kick-off) the ball on the centre spot."""
        self.localizer.reset(poses)
        self.balls.reset()
        if ball_at_centre:
            self.balls.x[:] = 0.0
            self.balls.P[:] = np.diag([0.01, 0.01, 1e-4, 1e-4])
            self.balls.exists[:] = True
        self.tracks.reset(poses)

    def _estimate(self, obs: dict, infos: dict) -> dict[str, Belief]:
        lap = self.clock.lap
        pc = self._percepts(obs)
        lap("percepts")
        first = infos[self.possible_agents[0]]
        dt = self.config.dt
        kickoff = self._kickoff_poses(first, pc.time)
        restarted = kickoff is not None
        if restarted:
            self._restart(kickoff, ball_at_centre=True)
        elif pc.time > 0:
            self.localizer.predict(pc.odometry, dt)
            lap("self")
            if self.balls.exists.any():  # nothing to predict (or to touch or kick) without a ball estimate
                self.balls.predict(dt, contact=self._ball_contact(), kick=self._own_kicks())
            lap("ball")
            self.tracks.predict(dt)
            lap("robots")
        if first.get("ball_out") and not restarted:
            self._ball_put_back()
        # between camera frames (camera_period > 1) only predict: an empty observation is
        # no evidence, so no misses are counted and the confirmation windows do not move on
        frame = self.config.camera_frame_at(pc.time)
        if frame and pc.mode == "camera":
            self.localizer.update(pc)
            lap("self")
            self.balls.update(pc.ball_seen, pc.ball_z, pc.ball_var, self.localizer.x, self.localizer.P, pc.time,
                              expected=self._ball_expected(pc) if self.balls.exists.any() else None)
            lap("ball")
            self._update_tracks_camera(pc)
            lap("robots")
        elif frame:
            self._update_global(pc)
        return self._beliefs(pc.time)

    # ------------------------------------------------------------------ updates
    def _ball_put_back(self) -> None:
        """The referee put the ball back on the line it crossed, at rest (``infos["ball_out"]``):
        every robot moves its estimate onto the nearest outer line and stops it."""
        fc = self.config.field
        hl, hw = fc.half_length, fc.half_width
        b = self.balls
        for i in b.exists.nonzero()[0]:
            x, y = b.x[i, :2]
            if hw - abs(y) < hl - abs(x):
                x, y = np.clip(x, -hl, hl), np.sign(y) * hw
            else:
                x, y = np.sign(x) * hl, np.clip(y, -hw, hw)
            b.x[i] = (x, y, 0.0, 0.0)
            b.P[i] = np.diag([b.P[i, 0, 0] + 0.01, b.P[i, 1, 1] + 0.01, 1e-4, 1e-4])

    def step(self, actions):
        self._last_actions = actions
        return super().step(actions)

    def _own_kicks(self) -> np.ndarray:
        """(N, 2) ball velocity change each robot expects from its own kick this step."""
        out = np.zeros((len(self.possible_agents), 2))
        acts = getattr(self, "_last_actions", None) or {}
        rc, bc = self.config.robot, self.config.ball
        for i, a in enumerate(self.possible_agents):
            act = acts.get(a)
            if act is None or not self.balls.exists[i] or float(act[3]) <= 0:
                continue
            pose = self.localizer.x[i]
            if ball_at_feet(pose, self.balls.x[i, :2], rc, bc):
                out[i] = min(float(act[3]), 1.0) * rc.kick_speed * np.array([np.cos(pose[2]), np.sin(pose[2])])
        return out

    def _ball_contact(self) -> np.ndarray:
        """(N,) whether a robot (the observer or a tracked one) is within reach of the ball."""
        reach = self.ball_params.contact_distance
        b = self.balls.x[:, :2]
        near = np.hypot(*(b - self.localizer.x[:, :2]).T) < reach
        tb = self.tracks
        d = np.hypot(*(tb.mean - b[:, None, :]).transpose(2, 0, 1))
        sig = np.sqrt(np.maximum(tb.cov[..., 0, 0], tb.cov[..., 1, 1]))
        return near | (tb.alive & (d < reach + 2 * sig)).any(axis=1)

    def _ball_expected(self, pc: Percepts) -> np.ndarray:
        """(N,) whether each robot's ball estimate lies well inside its current view and
        no robot it tracks stands in front of it ("should have seen it")."""
        cam = self.config.camera
        loc, b = self.localizer.x, self.balls.x
        d = b[:, :2] - loc[:, :2]
        r = np.hypot(d[:, 0], d[:, 1])
        off = np.abs(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - loc[:, 2] - pc.head_yaw))
        sig = np.sqrt(np.maximum(self.balls.P[:, 0, 0], self.balls.P[:, 1, 1]))
        inside = (off < 0.9 * cam.fov / 2) & (r < 0.8 * cam.ball_range) & (r > cam.min_ground_range + 0.2)
        inside &= sig < 0.5
        # a tracked robot in front of the ball may hide it
        v = self.tracks.mean - loc[:, None, :2]
        rr = np.maximum(r, 1e-9)[:, None]
        along = (v[..., 0] * d[:, None, 0] + v[..., 1] * d[:, None, 1]) / rr
        perp = np.abs(v[..., 0] * d[:, None, 1] - v[..., 1] * d[:, None, 0]) / rr
        hidden = (self.tracks.alive & (along > 0) & (along < rr) & (perp < 0.35)).any(axis=1)
        return inside & ~hidden

    def _update_tracks_camera(self, pc: Percepts) -> None:
        cam = self.config.camera
        pts, C = batch_detection_to_field(self.localizer.x, self.localizer.P, pc.rb_z, pc.rb_var)
        vis = self.tracks.visible(self.localizer.x, pc.head_yaw, cam.fov, cam.robot_range)
        self.tracks.update(pc.rb_seen, pts, C, pc.rb_team, pc.rb_ident, vis)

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
        seen_r = (pc.ge_robots[:, :, 0] > 0.5) & ~np.eye(n, dtype=bool)
        teams = self.team_signs[None, :] * self.team_signs[:, None]
        idents = np.broadcast_to(idx[None, :], (n, n))
        vis = self.tracks.alive.copy()  # every robot is measured each frame (up to drop-outs)
        self.tracks.update(seen_r, pc.ge_robots[:, :, 1:3], pc.ge_robots_R[:, :, :2, :2], teams, idents, vis)

    # ------------------------------------------------------------------ beliefs
    def _beliefs(self, time: float):
        return _LazyBeliefs(self, time)

    def _belief_of(self, i: int, time: float) -> Belief:
        loc, balls, tb = self.localizer, self.balls, self.tracks
        agents = self.possible_agents
        self_pose = Estimate(loc.x[i].copy(), loc.P[i].copy(), float(loc.age[i]))
        ball = Estimate(balls.x[i].copy(), balls.P[i].copy(), float(balls.age[i])) if balls.exists[i] else None
        good = tb.alive[i] & tb.confirmed[i]
        mates, opps = {}, []
        for k in good.nonzero()[0]:
            e = Estimate(tb.mean[i, k].copy(), tb.cov[i, k].copy(), float(tb.age[i, k]))
            if tb.team[i, k] > 0 and tb.ident[i, k] >= 0:
                mates[agents[tb.ident[i, k]]] = e
            elif tb.team[i, k] <= 0:
                opps.append(e)
        return Belief(agents[i], time, self_pose, ball, mates, opps)

    def _encode(self, obs: dict) -> dict[str, np.ndarray]:
        """All belief vectors at once, from the filter arrays (BeliefLayout.encode_arrays)."""
        loc, balls, tb, m = self.localizer, self.balls, self.tracks, self.config.team_size
        good = tb.alive & tb.confirmed
        # teammates: slot s of observer i is its s-th teammate in agent order
        mate = good & (tb.team > 0) & (tb.ident >= 0)
        j = tb.ident
        mate_slot = j - self._mate_offset[:, None] - (j > self._rows[:, None])
        # opponents: nearest first, after the teammate slots
        opp = good & (tb.team <= 0)
        d = tb.mean - loc.x[:, None, :2]
        order = np.argsort(np.where(opp, d[..., 0] ** 2 + d[..., 1] ** 2, np.inf), axis=1,
                           kind="stable")[:, :self.layout.opponent_slots]
        slot = np.full(tb.alive.shape, -1)
        slot[self._rows[:, None], order] = m - 1 + np.arange(order.shape[1])
        slot = np.where(mate, mate_slot, np.where(opp, slot, -1))
        owner, k = np.nonzero(slot >= 0)
        vec = self.layout.encode_arrays(
            loc.x, loc.P, loc.age, balls.exists, balls.x, balls.P, balls.age,
            owner, slot[owner, k], tb.mean[owner, k], tb.cov[owner, k], tb.age[owner, k])
        if len(obs) == len(self.possible_agents):
            return dict(zip(self.possible_agents, vec))
        return {a: vec[self.possible_agents.index(a)] for a in obs}


class _LazyBeliefs(dict):
    """agent -> Belief, built on first access from the filter arrays of this step."""

    def __init__(self, owner: EKFBelief, time: float) -> None:
        super().__init__()
        self._owner, self._time = owner, time

    def __missing__(self, agent: str) -> Belief:
        b = self._owner._belief_of(self._owner.possible_agents.index(agent), self._time)
        self[agent] = b
        return b

    def __contains__(self, agent) -> bool:
        return agent in self._owner.possible_agents
