"""Team rewards, ball touches and kicks on target (the rules' scoring side).

Every robot receives its team's reward (the team is the unit of play): ``rewards[a]`` is
the same number for every robot of a team, so a sum over all agents counts each team's
reward once per robot and, for the zero-sum terms, cancels between equal teams (the
reason self-play logs read 0). ``infos[a]["team_episode"]["return"]`` is the team's
reward summed over the episode's steps (once, not per robot): log that. A team of zero
robots has no reward. Per step, with ``s`` the world before the step and ``s'`` the
world after physics (before the referee restores a kick-off or puts the ball back),
``hl`` half the field length and weights from :class:`~robocup_env.config.RulesConfig`:

``sparse``: ``goal`` = +1 to the scoring team, -1 to the conceding team; 0 otherwise.

``shaped``: the weighted sum of these terms (team view; red mirrors blue):

* goal (zero-sum), weight ``goal_weight`` (1.0): +1 scored, -1 conceded.
* approach (per team), ``approach_weight`` (0.1 per m): ``gamma * phi(s') - phi(s)``
  with phi = minus the distance (m) from the team's robot nearest the ball to the ball
  and gamma = ``shaping_gamma`` (1.0). Potential-based, so it leaves the optimal
  policy unchanged; the team's nearest robot (not each robot) so that one number is
  the team's reward and supporters are not paid to crowd the ball.
* progress (per team), ``progress_weight`` (1.0 per half field length): the decrease
  over the step of the ball's distance to the centre of the opponent goal's line,
  divided by ``hl``: again a difference of potentials (phi = minus that distance / hl).
  It counts the ball's y as well as its x, so a ball rolling along the goal line, or
  wide of the posts, earns little; a ball that moves toward one goal moves away from
  the other, so the two teams' terms nearly cancel (not exactly: it is not zero-sum).
* kick (per team), ``kick_weight`` (0.1): per kick on target by a robot of the team.
* possession (zero-sum), ``possession_weight`` (0.002 per step): +1 while the robot
  nearest the ball is the team's and its footprint is within ``robot.kick_reach`` of
  the ball's surface, -1 while it is the other team's.

**A goal that ends the episode is terminal for the approach term** (``end_on_goal``, as
in ``empty_goal`` and ``striker``): in that step phi(s') = 0 for both teams, as
potential-based shaping requires at a terminal state (Ng et al. 1999), so the approach
paid between a start and a goal sums to the start's distance whatever the path. Without
it a kick toward goal was fined for the distance it put between the kicker and the ball,
a fine never repaid: dribbling paid more than shooting. (Progress keeps the ball where it
is: in the goal, about 0 for the scorer.) In a full match (``end_on_goal`` False) a goal
is not terminal: phi(s') is the world's as on any step, and after the kick-off the
potentials restart from the formation (the jump is not paid), so a goal pays neither
team an approach refund and conceding is never softened. Per metre the ball advances
toward goal, progress (1.0 / hl = 0.22 on the 9 m field) outweighs the approach loss of
the chaser it leaves behind (0.1).

The approach and progress terms are computed from ``s'`` (before a kick-off jump), and
the potentials of the next step's ``s`` are taken after the referee acted, so restarts
add no shaping reward. The default ``shaping_gamma = 1`` pays the approach only for
distance actually closed. With ``shaping_gamma < 1`` (the textbook form with the
learner's discount) the term is non-zero even for a standing team, ``(1 - gamma) *
distance`` a step. Before goals were terminal for the approach, an episode ended by a
goal forfeited that income, and a PPO run with 0.99 learned not to score (README,
"Learning curves"); the default stayed 1.0.

A **touch**: a robot kicks the ball, or its footprint ends the step within
``TOUCH_GAP`` of the ball's surface (nearest robot first). A kick is **on target** when
the ball's velocity after the kick points between the opponent goal's posts (the inner
gap less a ball radius) and the ball would roll at least to the goal line under the
rolling friction.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .config import RoboCupConfig
from .kernels import ball_distances

__all__ = ["Scorekeeper", "kick_on_target", "TOUCH_GAP"]

#: m between footprint and ball surface that counts as touching the ball
TOUCH_GAP = 0.02


def kick_on_target(config: RoboCupConfig, ball_xy, velocity, sign: float) -> bool:
    """Whether a ball at ``ball_xy`` (m) rolling at ``velocity`` (m/s, field frame) heads
    into the goal attacked in direction ``sign`` (+1: red's goal at +x) and rolls far
    enough to reach its line."""
    fc, bc = config.field, config.ball
    bx, by = float(ball_xy[0]), float(ball_xy[1])
    vx, vy = float(velocity[0]), float(velocity[1])
    if sign * vx <= 0:
        return False
    line = sign * fc.half_length
    t = (line - bx) / vx
    y = by + t * vy
    half_gap = fc.goal_width / 2 - fc.goal_post_diameter / 2 - bc.radius
    path = math.hypot(line - bx, y - by)
    return abs(y) < half_gap and (vx * vx + vy * vy) / (2 * bc.deceleration) >= path


class Scorekeeper:
    """The per-step (blue, red) rewards of the module docstring, the ball's touches and
    kicks, and each team's episode statistics.

    Per episode: :meth:`reset`; per step: :meth:`step` with the world after physics,
    then :meth:`settle` once the referee has acted (it records the approach potential
    of the next step's start and forgets the last touch after a kick-off), then
    :meth:`infos` for the agents. Robot-ball distances are computed once per call, so
    scoring costs a few numpy operations per step whatever the team sizes.

    Args:
        config: the match configuration.
        agents: ``possible_agents`` (blue robots first, as the env orders them).
    """

    def __init__(self, config: RoboCupConfig, agents: list[str]) -> None:
        self.config = config
        self.agents = list(agents)
        self._nb = config.team_sizes[0]
        self._contact = config.robot.radius + config.ball.radius  # centre distance of touching
        hl = config.field.half_length
        self._goals = ((hl, 0.0), (-hl, 0.0))  # the goal each team attacks (blue: red's at +x)
        self._phi = (0.0, 0.0)
        self._prog = (0.0, 0.0)
        self._after = None
        self.reset(np.zeros((len(agents), 3)), np.zeros(2))

    def reset(self, poses: np.ndarray, ball_xy) -> None:
        """Start an episode from ``poses`` (N, 3) and the ball at ``ball_xy``."""
        self.returns = [0.0, 0.0]
        self.goals = [0, 0]
        self.length = 0
        self.last_touch: Optional[str] = None
        n = len(self.agents)
        self.kicked = np.zeros(n, dtype=bool)
        self.on_target = np.zeros(n, dtype=bool)
        self._touch_of_step: Optional[str] = None
        self.settle(poses, ball_xy, kickoff=True)

    def _distances(self, poses: np.ndarray, ball_xy) -> np.ndarray:
        """(N,) centre distances (m) of the robots to the ball."""
        return ball_distances(poses, np.ascontiguousarray(ball_xy, dtype=float))[0]

    def _potentials(self, d: np.ndarray) -> tuple[float, float]:
        """phi of blue and red from the distances ``d``: minus the distance (m) from the
        team's robot nearest the ball to the ball (0 for a team without robots)."""
        nb = self._nb
        return (-float(d[:nb].min()) if nb else 0.0, -float(d[nb:].min()) if len(d) > nb else 0.0)

    def _progress(self, ball_xy) -> tuple[float, float]:
        """The progress potentials of blue and red: minus the ball's distance (m) to the
        centre of the goal the team attacks, over half the field length."""
        hl = self.config.field.half_length
        bx, by = float(ball_xy[0]), float(ball_xy[1])
        return tuple(-math.hypot(gx - bx, gy - by) / hl for gx, gy in self._goals)

    def step(self, goal: Optional[str], ball_before: np.ndarray, kick: Optional[np.ndarray],
             kickers: np.ndarray, poses: np.ndarray, ball: np.ndarray) -> tuple[float, float]:
        """Score one step; returns the (blue, red) rewards.

        Args:
            goal: the scoring team of this step, or None.
            ball_before: (4,) the ball (x, y, vx, vy) at the start of the step.
            kick: (2,) the velocity (m/s) this step's kicks added to the ball, or None.
            kickers: indices of the robots that kicked the ball this step.
            poses: (N, 3) robot poses after physics (before any restart).
            ball: (4,) the ball after physics (before any restart).
        """
        d, nearest = ball_distances(poses, ball)
        gap = float(d[nearest]) - self._contact  # footprint to ball surface of the nearest robot
        on_target = [0, 0]
        self.kicked[:] = False
        self.on_target[:] = False
        if len(kickers):
            self.kicked[kickers] = True
            v = ball_before[2:4] + kick
            for i in kickers:
                blue = i < self._nb
                if kick_on_target(self.config, ball_before[:2], v, 1.0 if blue else -1.0):
                    self.on_target[i] = True
                    on_target[0 if blue else 1] += 1
            k = kickers[int(np.argmin(np.hypot(*(poses[kickers, :2] - ball_before[:2]).T)))]
            self.last_touch = self.agents[int(k)]
        elif gap <= TOUCH_GAP:
            self.last_touch = self.agents[nearest]
        self._touch_of_step = self.last_touch
        g = 0.0 if goal is None else (1.0 if goal == "blue" else -1.0)
        rc = self.config.rules
        if rc.reward_mode == "sparse":
            blue, red = g, -g
        else:
            terminal = goal is not None and rc.end_on_goal
            pot, prog = self._potentials(d), self._progress(ball)
            self._after = (pot, prog)  # what settle() records if the referee moves nothing
            phi = (0.0, 0.0) if terminal else pot  # a goal that ends the episode is terminal
            owner = 0 if gap > self.config.robot.kick_reach else (1 if nearest < self._nb else -1)
            zero_sum = rc.goal_weight * g + rc.possession_weight * owner
            gamma, w, wp = rc.shaping_gamma, rc.approach_weight, rc.progress_weight
            blue = (zero_sum + w * (gamma * phi[0] - self._phi[0]) + wp * (prog[0] - self._prog[0])
                    + rc.kick_weight * on_target[0])
            red = (-zero_sum + w * (gamma * phi[1] - self._phi[1]) + wp * (prog[1] - self._prog[1])
                   + rc.kick_weight * on_target[1])
        self.returns[0] += blue
        self.returns[1] += red
        if goal is not None:
            self.goals[0 if goal == "blue" else 1] += 1
        self.length += 1
        return blue, red

    def settle(self, poses: np.ndarray, ball_xy, kickoff: bool = False, moved: bool = True) -> None:
        """Record the potentials of the state the next step starts from (after the
        referee acted); at a kick-off the ball counts as untouched again. ``moved=False``
        says that ``poses`` and ``ball_xy`` are the ones the last :meth:`step` scored, whose
        potentials it kept. Sparse rewards need no potentials."""
        if self.config.rules.reward_mode == "sparse":
            pass  # the potentials only shape rewards
        elif moved or self._after is None:
            self._phi = self._potentials(self._distances(poses, ball_xy))
            self._prog = self._progress(ball_xy)
        else:
            self._phi, self._prog = self._after
        self._after = None
        if kickoff:
            self.last_touch = None

    def infos(self) -> list[dict]:
        """Per-agent entries of ``infos``, one dict per agent in ``agents`` order:
        ``kicked``, ``kick_on_target``, ``last_touch`` (of this step: a goal's scorer stays
        named in the goal's step) and ``team_episode`` (the agent's team, a fresh dict)."""
        touch, nb = self._touch_of_step, self._nb
        team = []
        for t in (0, 1):
            gf, ga = self.goals[t], self.goals[1 - t]
            team.append({"return": self.returns[t], "goals_for": gf, "goals_against": ga, "goal_difference": gf - ga,
                         "length": self.length})
        return [{"kicked": kicked, "kick_on_target": on_target, "last_touch": touch,
                 "team_episode": dict(team[0 if i < nb else 1])}
                for i, (kicked, on_target) in enumerate(zip(self.kicked.tolist(), self.on_target.tolist()))]
