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

from .ball import batch_detection_to_field
from .belief import Belief, Estimate
from .localization import SelfLocalizer
from .tracks import assign_identities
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
        self._mates: list[dict[str, np.ndarray]] = [{} for _ in range(n)]

    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        poses = self._initial_poses(options)
        self.localizer.reset(poses)
        self._remember_formation(poses)

    def _remember_formation(self, poses: np.ndarray) -> None:
        for i in range(len(self.possible_agents)):
            self._mates[i] = {a: poses[j, :2].copy() for j, a in enumerate(self.possible_agents)
                              if self.team_signs[j] == self.team_signs[i] and j != i}

    def _estimate(self, obs: dict, infos: dict, actions: dict | None) -> dict[str, Belief]:
        agents = self.possible_agents
        pc = self._percepts(obs)
        loc = self.localizer
        kickoff = self._kickoff_poses(infos[agents[0]], pc.time)
        if kickoff is not None:
            loc.reset(kickoff)
            self._remember_formation(kickoff)
        elif pc.time > 0:
            loc.predict(pc.odometry, self.config.dt)
        ball_obs, robot_obs = self._pool(pc)
        out = {}
        for team in (1, -1):
            ball = self._team_ball([(p, C) for (i, p, C) in ball_obs if self.team_signs[i] == team])
            # robots: field points with their absolute team (+1 blue, -1 red) and identity
            pool = [(p, C, rel * self.team_signs[i], ident) for (i, p, C, rel, ident) in robot_obs if self.team_signs[i] == team]
            clusters = _cluster(pool, self.cluster_radius)
            for me in np.flatnonzero(self.team_signs == team):
                mates, opps = self._robots_for(int(me), team, clusters)
                self_pose = Estimate(np.array([loc.x[me, 0], loc.x[me, 1], wrap_angle(loc.x[me, 2])]),
                                     loc.P[me].copy(), float(loc.age[me]))
                out[agents[me]] = Belief(agents[me], pc.time, self_pose, ball, mates, opps)
        return out

    def _pool(self, pc):
        """This step's detections of every robot in the field frame: ball (observer, point,
        cov) and robot (observer, point, cov, team relative to the observer, identity) lists;
        also localises every robot."""
        loc, n = self.localizer, len(self.possible_agents)
        if pc.mode == "camera":
            loc.update(pc)
            bp, bC = batch_detection_to_field(loc.x, loc.P, pc.ball_z, pc.ball_var)
            rp, rC = batch_detection_to_field(loc.x, loc.P, pc.rb_z, pc.rb_var)
            ball_obs = [(i, bp[i, k], bC[i, k]) for i in range(n) for k in np.flatnonzero(pc.ball_seen[i])]
            robot_obs = [(i, rp[i, k], rC[i, k], int(pc.rb_team[i, k]), int(pc.rb_ident[i, k]))
                         for i in range(n) for k in np.flatnonzero(pc.rb_seen[i])]
            return ball_obs, robot_obs
        ge = pc.ge_robots
        for i in range(n):  # own pose: the mean of the team's measurements of it
            mates = [j for j in range(n) if self.team_signs[j] == self.team_signs[i] and ge[j, i, 0] > 0.5]
            if mates:
                m = ge[mates, i, 1:4]
                th = np.arctan2(np.sin(m[:, 2]).mean(), np.cos(m[:, 2]).mean())
                loc.x[i] = (m[:, 0].mean(), m[:, 1].mean(), th)
                loc.P[i] = pc.ge_robots_R[mates, i].mean(axis=0) / len(mates)
                loc.age[i] = 0.0
        ball_obs = [(i, pc.ge_ball[i, 1:3], pc.ge_ball_R[i]) for i in range(n) if pc.ge_ball[i, 0] > 0.5]
        robot_obs = [(i, ge[i, j, 1:3], pc.ge_robots_R[i, j, :2, :2], int(self.team_signs[i] * self.team_signs[j]), j)
                     for i in range(n) for j in range(n) if j != i and ge[i, j, 0] > 0.5]
        return ball_obs, robot_obs

    @staticmethod
    def _team_ball(balls) -> Estimate | None:
        """The mean of a team's ball detections (covariance: their mean / their number);
        the velocity is unknown (mean 0, infinite variance, ``velocity_known`` 0 in the
        belief vector)."""
        if not balls:
            return None
        pts = np.array([p for p, _ in balls])
        cov = np.zeros((4, 4))
        cov[:2, :2] = np.mean([c for _, c in balls], axis=0) / len(balls)
        cov[2, 2] = cov[3, 3] = np.inf  # velocity is not estimated: unknown, no information
        return Estimate(np.array([*pts.mean(axis=0), 0.0, 0.0]), cov, 0.0)

    def _robots_for(self, me: int, team: int, clusters):
        """(teammates, opponents) of robot ``me`` from its team's clusters of robot detections.

        Clusters on the robot itself (a teammate's view of it: named, or anonymous within
        ``cluster_radius`` of its own pose estimate) are left out."""
        agents = self.possible_agents
        own = self.localizer.x[me, :2]
        mates, opps, anon = {}, [], []
        for pts, covs, teams, idents in clusters:
            mean = np.mean(pts, axis=0)
            named = [x for x in idents if x >= 0]
            if named and all(x == me for x in named):
                continue
            side = np.sign(np.sum(teams))
            mine = side == team or (side == 0 and named and self.team_signs[named[0]] == team)
            if mine and not named and np.hypot(*(mean - own)) < self.cluster_radius:
                continue
            est = Estimate(mean, np.mean(covs, axis=0) / len(pts), 0.0)
            if not mine:
                opps.append(est)
            elif named:
                mates[agents[max(set(named), key=named.count)]] = est
            else:
                anon.append(est)
        if anon:
            prev = {k: v for k, v in self._mates[me].items() if k not in mates}
            for name, c in assign_identities(prev, [e.mean for e in anon]).items():
                mates[name] = anon[c]
        mates.pop(agents[me], None)
        for name, e in mates.items():
            self._mates[me][name] = e.mean.copy()
        return mates, opps


def _cluster(pool, radius: float):
    """Greedy clustering of (point, cov, team, ident) tuples; a named robot is its own group."""
    groups: list[tuple[list, list, list, list]] = []
    for p, C, team, ident in pool:
        for g in groups:
            if ident >= 0 and ident in g[3]:
                break
            if (ident < 0 or all(x < 0 for x in g[3])) and np.hypot(*(np.mean(g[0], axis=0) - p)) < radius:
                break
        else:
            groups.append(([], [], [], []))
            g = groups[-1]
        g[0].append(p)
        g[1].append(C)
        g[2].append(team)
        g[3].append(ident)
    return groups
