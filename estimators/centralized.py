"""``CentralizedBelief``: the bound that team fusion can approach.

One filter per team is fed every teammate's raw detections at once, over a perfect and
instant channel: each step, the team's ball EKF (:class:`~estimators.ball.BallTracker`
with one row per team) and its bank of opponent tracks
(:class:`~estimators.tracks.TrackBank`, one observer per team) are updated with the
detections of each teammate in turn, every detection moved into the field frame with
its observer's own pose estimate and uncertainty. Teammates are known exactly as well as
they know themselves (their self-localisation, shared instantly). Self-localisation is
each robot's own EKF, as in :class:`~estimators.ekf.EKFBelief`.

No radio could carry this (every detection of every robot every 0.1 s, where the SPL
allows about one message a second per team), which is what makes it the bound:
``FusedEKFBelief`` is measured against it.
"""

from __future__ import annotations

import numpy as np

from .ball import BallTracker
from .belief import BeliefArrays
from .ekf import EKFBelief
from .models import batch_detection_to_field
from .percepts import Percepts
from .tracks import TrackBank

__all__ = ["CentralizedBelief"]


class CentralizedBelief(EKFBelief):
    """One filter per team over a perfect channel (see the module docstring).

    Args: as :class:`~estimators.ekf.EKFBelief`.
    """

    def __init__(self, env, **kwargs) -> None:
        super().__init__(env, **kwargs)
        self._ctor_kwargs = dict(kwargs)
        sizes, n = self.config.team_sizes, self.config.n_agents
        self.team_balls = BallTracker(2, self.ball_params)
        self.team_tracks = TrackBank(2, self.config.max_robot_detections + 4, np.array([1, -1]), self.tracker_params,
                                     n_agents=n)
        #: (N,) row of each robot's team in the team filters (0 blue, 1 red)
        self.team_row = np.repeat([0, 1], sizes)
        #: (max team size, 2) agent index of the k-th robot of each team, -1 past a team's size
        self._members = np.full((max(sizes), 2), -1)
        self._members[:sizes[0], 0] = np.arange(sizes[0])
        self._members[:sizes[1], 1] = sizes[0] + np.arange(sizes[1])

    def _restart(self, poses: np.ndarray, ball_at_centre: bool) -> None:
        super()._restart(poses, ball_at_centre)
        self.team_balls.reset()
        if ball_at_centre:
            self.team_balls.place(np.arange(2), np.zeros((2, 2)), np.full((2, 2), 0.01))
        self.team_tracks.reset()

    # ------------------------------------------------------------------ phases
    def _predict(self, pc: Percepts, info: dict, actions: dict | None) -> bool:
        restarted = super()._predict(pc, info, actions)
        if restarted:
            return True
        tb = self.team_balls
        if pc.time > 0:
            if tb.exists.any():
                ball = tb.x[self.team_row, :2]
                kicks = self._own_kicks(actions, ball, tb.exists[self.team_row])
                kick = np.stack([kicks[self._team(t)].sum(axis=0) for t in (0, 1)])
                tb.predict(self.config.dt, contact=self._team_contact(), kick=kick)
            self.team_tracks.predict(self.config.dt)
        if info.get("ball_out"):
            self._ball_put_back(tb)
        return False

    def _team(self, t: int) -> np.ndarray:
        """Agent indices of team ``t`` (0 blue, 1 red)."""
        col = self._members[:, t]
        return col[col >= 0]

    def _team_contact(self) -> np.ndarray:
        """(2,) whether a robot of the team or one it tracks is within reach of its ball."""
        reach = self.ball_params.contact_distance
        b = self.team_balls.x[:, :2]
        own = np.hypot(*(self.localizer.x[:, :2] - b[self.team_row]).T) < reach
        near = np.array([own[self._team(t)].any() for t in (0, 1)])
        tt = self.team_tracks
        d = np.hypot(*(tt.mean - b[:, None, :]).transpose(2, 0, 1))
        return near | (tt.alive & (d < reach)).any(axis=1)

    def _correct(self, pc: Percepts) -> None:
        super()._correct(pc)
        loc = self.localizer
        if pc.mode == "camera":
            bp, bC = batch_detection_to_field(loc.x, loc.P, pc.ball_z, pc.ball_var)
            rp, rC = batch_detection_to_field(loc.x, loc.P, pc.rb_z, pc.rb_var)
            ball_seen, rb_seen, rb_team, rb_ident = pc.ball_seen, pc.rb_seen, pc.rb_team, pc.rb_ident
        else:
            n = len(self.possible_agents)
            ball_seen, bp, bC = pc.ge_ball[:, None, 0] > 0.5, pc.ge_ball[:, None, 1:3], pc.ge_ball_R[:, None]
            rb_seen = (pc.ge_robots[:, :, 0] > 0.5) & ~np.eye(n, dtype=bool)
            rp, rC = pc.ge_robots[:, :, 1:3], pc.ge_robots_R[:, :, :2, :2]
            rb_team = self.team_signs[None, :] * self.team_signs[:, None]
            rb_ident = np.broadcast_to(np.arange(n)[None, :], (n, n))
        rb_seen = rb_seen & (rb_team <= 0) & ~self._near_teammate(rp)
        cam = self.config.camera
        heads = pc.head_yaw if pc.mode == "camera" else np.zeros(len(self.possible_agents))
        for k in range(self._members.shape[0]):  # the k-th robot of each team, then the next
            present = self._members[k] >= 0  # a smaller team has no k-th robot: row 0 stands in, unseen
            rows = np.where(present, self._members[k], 0)
            self.team_balls.update(ball_seen[rows] & present[:, None], bp[rows], bC[rows], None, None, pc.time,
                                   field_frame=True)
            vis = self.team_tracks.visible(loc.x[rows], heads[rows], cam.fov, cam.robot_range) & present[:, None]
            if pc.mode != "camera":
                vis = self.team_tracks.alive & present[:, None]
            self.team_tracks.update(rb_seen[rows] & present[:, None], rp[rows], rC[rows], rb_team[rows],
                                    rb_ident[rows], vis, frame_end=k == self._members.shape[0] - 1)

    def _near_teammate(self, pts: np.ndarray, radius: float = 0.5) -> np.ndarray:
        """(N, S) whether each detection lies within ``radius`` of one of its observer's
        teammates (their poses are shared, so such a robot needs no track)."""
        loc = self.localizer.x[:, :2]
        d = np.hypot(*(pts[:, :, None, :] - loc[None, None, :, :]).transpose(3, 0, 1, 2))  # (N, S, N)
        mate = (self.team_signs[:, None] == self.team_signs[None, :]) & ~np.eye(len(loc), dtype=bool)
        return ((d < radius) & mate[:, None, :]).any(axis=2)

    # ------------------------------------------------------------------ beliefs
    def _picture(self, time: float) -> BeliefArrays:
        loc, tb, tt = self.localizer, self.team_balls, self.team_tracks
        n = len(self.possible_agents)
        t = self.team_row
        # teammates: every other robot of the team, as well as it knows itself
        mi, mj = np.nonzero((t[:, None] == t[None, :]) & ~np.eye(n, dtype=bool))
        good = tt.alive & tt.confirmed & (tt.team <= 0)
        owners, tracks = [], []
        for i in range(n):
            k = np.flatnonzero(good[t[i]])
            owners.append(np.full(len(k), i))
            tracks.append(k)
        oi, ok = np.concatenate(owners), np.concatenate(tracks)
        owner = np.concatenate([mi, oi])
        order = np.argsort(owner, kind="stable")
        ot = t[oi]
        return BeliefArrays(
            time, loc.x, loc.P, loc.age, tb.exists[t], tb.x[t], tb.P[t], tb.age[t], owner[order],
            np.concatenate([np.ones(len(mi), dtype=int), tt.team[ot, ok]])[order],
            np.concatenate([mj, tt.ident[ot, ok]])[order],
            np.concatenate([loc.x[mj, :2], tt.mean[ot, ok]])[order],
            np.concatenate([loc.P[mj, :2, :2], tt.cov[ot, ok]])[order],
            np.concatenate([loc.age[mj], tt.age[ot, ok]])[order])
