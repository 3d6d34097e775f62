"""The referee: kick-off formation, goals and ball out of play.

Rules (documented here once):

* **Kick-off formation.** Blue defends -x, red +x. Each team lines up in its own half by
  role (index 0 is the goalkeeper in front of its goal); the kicking-off team's striker
  stands just behind the ball at the centre spot, the other team stays outside the
  centre circle. Blue kicks off first; after a goal the conceding team kicks off.
* **Goal.** The ball has fully crossed the goal line (its centre is more than one ball
  radius behind the line) between the posts. The scorer's count goes up and both teams
  return to the kick-off formation.
* **Ball out.** A ball that fully crosses a touch line is put back, at rest, on that
  touch line where it crossed; one that fully crosses a goal line outside the goal is
  put back on the goal line where it crossed.
* **Rewards** (shared by every robot of a team) are scored by
  :class:`robocup_env.rewards.Scorekeeper`: ``sparse`` +1 / -1 per goal, ``shaped`` a
  documented weighted sum of goal, approach, progress, kick and possession terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .config import BallConfig, RoboCupConfig, RobotConfig
from .field import Field
from .geometry import wrap_angle

__all__ = ["Referee", "RefereeDecision", "ball_at_feet", "kickoff_formation"]

# role positions of the blue team as fractions of (half_length, half_width); red mirrors
_ROLES = [(-0.93, 0.0), (-0.6, 0.4), (-0.6, -0.4), (None, 0.0), (-0.3, 0.7), (-0.3, -0.7), (-0.45, 0.0)]


def ball_at_feet(pose, ball_xy, robot: RobotConfig, ball: BallConfig) -> bool:
    """Whether a robot at ``pose`` (x, y, theta) can kick a ball at ``ball_xy``: the ball
    lies within ``robot.kick_reach`` of the footprint and ``robot.kick_half_angle`` of the
    heading."""
    dx, dy = float(ball_xy[0]) - float(pose[0]), float(ball_xy[1]) - float(pose[1])
    gap = math.hypot(dx, dy) - robot.radius - ball.radius
    return gap <= robot.kick_reach and abs(wrap_angle(math.atan2(dy, dx) - float(pose[2]))) <= robot.kick_half_angle


def kickoff_formation(config: RoboCupConfig, kicking: str) -> tuple[np.ndarray, np.ndarray]:
    """The kick-off formation (the rule in the module docstring), a pure function of the
    configuration (field size, team sizes, robot and ball radii).

    Args:
        config: the match configuration.
        kicking: the team that kicks off, ``"blue"`` or ``"red"``.

    Returns:
        (poses (N, 3) in ``config.agent_names`` order, field frame; the ball (4,) at rest
        on the centre spot).

    Raises:
        ValueError: if ``kicking`` is not a team.
    """
    if kicking not in ("blue", "red"):
        raise ValueError(f"kicking team must be 'blue' or 'red', got {kicking!r}")
    fc, rc = config.field, config.robot
    hl, hw = fc.half_length, fc.half_width
    poses = np.zeros((config.n_agents, 3))
    row = 0
    for team, m in zip(("blue", "red"), config.team_sizes):
        sign = 1.0 if team == "blue" else -1.0
        for i in range(m):
            fx, fy = _ROLES[i]
            if fx is None:  # striker
                if team == kicking:
                    x = -(rc.radius + config.ball.radius + 0.1)
                else:
                    x = -(fc.center_circle_radius + rc.radius + 0.05)
            else:
                x = fx * hl
            poses[row] = (sign * x, sign * fy * hw, 0.0 if team == "blue" else np.pi)
            row += 1
    return poses, np.zeros(4)


@dataclass(frozen=True)
class RefereeDecision:
    """What the referee decided after one step.

    Attributes:
        goal: ``"blue"`` or ``"red"`` (the scoring team) or None.
        out: True when the ball was put back in play this step.
        ball: (4,) the ball state to set when ``out`` (else None).
    """

    goal: Optional[str]
    out: bool
    ball: Optional[np.ndarray]


class Referee:
    """Applies the rules of :mod:`robocup_env.rules` to the world state.

    Args:
        config: the match configuration.
        field: the field geometry.
    """

    def __init__(self, config: RoboCupConfig, field: Field) -> None:
        self.config = config
        self.field = field

    def kickoff(self, kicking: str) -> tuple[np.ndarray, np.ndarray]:
        """Kick-off formation: poses (N, 3) in agent order and the ball (4,) at rest
        (:func:`kickoff_formation` of this match's configuration)."""
        return kickoff_formation(self.config, kicking)

    def judge(self, ball: np.ndarray) -> RefereeDecision:
        """Check the ball (4,) after a step for a goal or for leaving the field."""
        fc = self.config.field
        r = self.config.ball.radius
        hl, hw = fc.half_length, fc.half_width
        x, y = float(ball[0]), float(ball[1])
        if abs(x) > hl + r and abs(y) < fc.goal_width / 2:
            return RefereeDecision("blue" if x > 0 else "red", False, None)
        if abs(y) > hw + r:
            return RefereeDecision(None, True, np.array([np.clip(x, -hl, hl), np.sign(y) * hw, 0.0, 0.0]))
        if abs(x) > hl + r:
            return RefereeDecision(None, True, np.array([np.sign(x) * hl, np.clip(y, -hw, hw), 0.0, 0.0]))
        return RefereeDecision(None, False, None)

