"""``MeanFusionBelief``: the source study's baseline, averaging without a filter.

Each step, every team pools the current detections of all its robots, moved into the
field frame with each observer's own pose estimate (and its uncertainty). All ball
detections of the team are averaged into one ball estimate (covariance: the mean of
the detections' covariances divided by their number; the velocity is unknown, with
infinite variance, so the belief vector says ``velocity_known`` 0); robots are grouped by greedy
clustering within ``cluster_radius`` and each group is averaged. Nothing is
remembered: an object seen by no teammate this step has no estimate. There is no gating
and no false-positive rejection, which is what the filters are measured against.

Self-localisation is not the subject of this baseline: robots localise with the same
EKF as :class:`~estimators.ekf.EKFBelief` (in ``global_eye`` mode, each robot's pose is
the average of its teammates' measurements of it).
"""

from __future__ import annotations

import numpy as np

from robocup_env.geometry import wrap_angle

from .belief import BeliefArrays
from .kernels import mean_fusion
from .localization import SelfLocalizer
from .mean_stages import mean_pool, mean_rows, mean_rows_python
from .wrappers import BeliefWrapper

__all__ = ["MeanFusionBelief"]


class MeanFusionBelief(BeliefWrapper):
    """Team-wide averaging of simultaneous measurements (see the module docstring).

    Args:
        env: a ``robocup_env`` parallel env.
        cluster_radius: detections of robots closer than this (m) are one robot.
    """

    def __init__(self, env, cluster_radius: float = 0.5, opponent_slots: int | None = None,
                 overlay_agent: str | None = None) -> None:
        self._ctor_kwargs = {"cluster_radius": cluster_radius, "opponent_slots": opponent_slots,
                             "overlay_agent": overlay_agent}
        super().__init__(env, opponent_slots=opponent_slots, overlay_agent=overlay_agent)
        cfg = self.config
        self.cluster_radius = cluster_radius
        n = len(self.possible_agents)
        self.localizer = SelfLocalizer.for_config(cfg, env.unwrapped.field)
        self._remember_formation(np.zeros((n, 3)))

    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        poses = self._initial_poses(options)
        self.localizer.reset(poses)
        self._remember_formation(poses)

    def _remember_formation(self, poses: np.ndarray) -> None:
        """Every robot knows where its teammates stand (in agent order): its memory of them
        (:mod:`estimators.mean_stages`) starts from ``poses`` (N, 3)."""
        n = len(self.possible_agents)
        self._last = np.zeros((n, n, 2))
        self._order = np.zeros((n, n), dtype=np.int64)
        self._count = np.zeros(n, dtype=np.int64)
        for i in range(n):
            mates = [j for j in range(n) if self.team_signs[j] == self.team_signs[i] and j != i]
            self._last[i, mates] = poses[mates, :2]
            self._order[i, :len(mates)] = mates
            self._count[i] = len(mates)

    def _estimate(self, obs: dict, infos: dict, actions: dict | None) -> BeliefArrays:
        agents = self.possible_agents
        pc = self._percepts(obs)
        loc = self.localizer
        kickoff = self._kickoff_poses(infos[agents[0]], pc.time)
        if kickoff is not None:
            loc.reset(kickoff)
            self._remember_formation(kickoff)
        elif pc.time > 0:
            loc.predict(pc.odometry, self.config.dt)
        if pc.mode == "camera":
            own_xy = loc.x[:, :2].copy()  # the predicted positions (the landmark update is in place)
            loc.update(pc)
            ball_ok, ball_mean, ball_cov, g_mean, g_cov, *rows = mean_pool(
                self.team_signs, own_xy, loc.x, loc.P, pc.ball_seen, pc.ball_z, pc.ball_var, pc.rb_seen, pc.rb_z, pc.rb_var,
                pc.rb_team, pc.rb_ident, self.cluster_radius)
        else:
            ball_ok, ball_mean, ball_cov, g_mean, g_cov, *rows = mean_fusion(
                self.team_signs, np.ascontiguousarray(loc.x[:, :2]), *map(np.ascontiguousarray, self._pool(pc)),
                self.cluster_radius)
        args = (*rows, g_mean, g_cov, self._last, self._order, self._count, 1.5)
        done, owner, team, ident, mean, cov = mean_rows(*args)
        if not done:  # an assignment larger than the compiled one takes
            done, owner, team, ident, mean, cov = mean_rows_python(*args)
        self_mean = loc.x.copy()
        self_mean[:, 2] = wrap_angle(self_mean[:, 2])
        return BeliefArrays(pc.time, self_mean, loc.P, loc.age, ball_ok, ball_mean, ball_cov, np.zeros(len(agents)),
                            owner, team, ident, mean, cov, np.zeros(len(owner)))

    def _pool(self, pc):
        """This step's ``global_eye`` detections of every robot, as flat arrays in observer
        order: ball (observer, point, cov) and robot (observer, point, cov, absolute team,
        identity) (not necessarily contiguous); also localises every robot (a camera frame
        is pooled by :func:`~estimators.mean_stages.mean_pool`)."""
        loc, n = self.localizer, len(self.possible_agents)
        signs = self.team_signs
        ge = pc.ge_robots
        for i in range(n):  # own pose: the mean of the team's measurements of it
            mates = [j for j in range(n) if signs[j] == signs[i] and ge[j, i, 0] > 0.5]
            if mates:
                m = ge[mates, i, 1:4]
                th = np.arctan2(np.sin(m[:, 2]).mean(), np.cos(m[:, 2]).mean())
                loc.x[i] = (m[:, 0].mean(), m[:, 1].mean(), th)
                loc.P[i] = pc.ge_robots_R[mates, i].mean(axis=0) / len(mates)
                loc.age[i] = 0.0
        bi = (pc.ge_ball[:, 0] > 0.5).nonzero()[0]
        ri, rj = ((ge[:, :, 0] > 0.5) & ~np.eye(n, dtype=bool)).nonzero()
        return bi, pc.ge_ball[bi, 1:3], pc.ge_ball_R[bi], ri, ge[ri, rj, 1:3], pc.ge_robots_R[ri, rj, :2, :2], signs[rj], rj
