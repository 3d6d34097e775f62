"""Scripted SPL roles acting on a :class:`~estimators.belief.Belief` (never the truth).

* :class:`BallChaser`: walk to the believed ball, face it, kick it when at the feet.
* :class:`Striker`: walk to a point behind the ball on the line from the opponent goal's
  centre through the ball, then push and kick toward the goal.
* :class:`Goalie`: stand on the segment between the ball and the own goal's centre,
  inside the penalty area, facing the ball; clear the ball when it is at its feet.
* :class:`TeamPolicy`: one instance per robot; each step it picks the robot's role from
  its belief (index 0 keeps goal, the field player nearest the believed ball attacks,
  the others support between ball and own goal, spread in y).

Without a ball belief every role holds a position (goal centre, formation point) and
turns in place to search. All policies are deterministic functions of the belief: they
hold no state and use no random numbers. Frames: field frame (blue attacks +x); actions
are (forward, leftward, turn, kick) in [-1, 1] as the env expects.
"""

from __future__ import annotations

import math

import numpy as np

from estimators.belief import Belief
from robocup_env.config import RoboCupConfig
from robocup_env.geometry import wrap_angle
from robocup_env.rules import ball_at_feet

__all__ = ["BallChaser", "Striker", "Goalie", "TeamPolicy"]

SEARCH_TURN = 0.5  # turn command while searching for the ball (fraction of max_turn)
POS_GAIN = 2.0  # 1/s, field velocity per metre of position error
TURN_GAIN = 2.0  # 1/s, turn rate per radian of heading error


def attack_sign(team: str) -> float:
    """+1 for blue (attacks +x), -1 for red."""
    return 1.0 if team == "blue" else -1.0


def drive(config: RoboCupConfig, pose: np.ndarray, target: np.ndarray, face: float | None,
          kick: bool = False) -> np.ndarray:
    """Action (4,) float32 that walks toward ``target`` and turns toward ``face``.

    Args:
        config: walking limits.
        pose: (3,) believed own pose (x, y, theta), field frame (m, rad).
        target: (2,) field-frame point (m) to walk to (proportional, saturated).
        face: field-frame heading (rad) to turn to, or None to turn in place to search.
        kick: whether to kick (kick component +1, else -1).
    """
    rc = config.robot
    x, y, th = (float(v) for v in pose)
    v = POS_GAIN * (np.asarray(target, dtype=float) - (x, y))
    c, s = math.cos(th), math.sin(th)
    fwd, left = c * v[0] + s * v[1], -s * v[0] + c * v[1]
    fwd = fwd / rc.max_forward if fwd >= 0 else fwd / rc.max_backward
    left = left / rc.max_sideways
    scale = max(1.0, abs(fwd), abs(left))  # keep the direction when saturating
    turn = SEARCH_TURN if face is None else TURN_GAIN * wrap_angle(face - th) / rc.max_turn
    return np.clip(np.array([fwd / scale, left / scale, turn, 1.0 if kick else -1.0], dtype=np.float32), -1, 1)


def bearing(src: np.ndarray, dst: np.ndarray) -> float:
    """Field-frame direction (rad) from point ``src`` to point ``dst``."""
    return math.atan2(float(dst[1] - src[1]), float(dst[0] - src[0]))


class _Role:
    """Shared construction and ``reset`` of the stateless roles."""

    def __init__(self, config: RoboCupConfig | None = None) -> None:
        self.config = config if config is not None else RoboCupConfig()
        if not isinstance(self.config, RoboCupConfig):
            raise TypeError(f"{type(self).__name__} needs a RoboCupConfig, got {type(config).__name__}")

    def reset(self, seed: int | None = None) -> None:
        """No state and no random numbers: nothing to reset (the Policy protocol)."""

    def at_feet(self, belief: Belief) -> bool:
        """Whether the believed ball lies at the feet (the env's kick geometry)."""
        return belief.ball is not None and ball_at_feet(belief.self_pose.mean, belief.ball.mean[:2],
                                                        self.config.robot, self.config.ball)


class BallChaser(_Role):
    """Walks to the believed ball facing it and kicks it whenever it is at the feet;
    without a ball belief it turns in place to search.

    Args:
        config: match configuration (walking limits, kick geometry); default ``RoboCupConfig()``.
    """

    def act(self, belief: Belief) -> np.ndarray:
        pose = belief.self_pose.mean
        if belief.ball is None:
            return drive(self.config, pose, pose[:2], None)
        ball = belief.ball.mean[:2]
        return drive(self.config, pose, ball, bearing(pose[:2], ball), kick=self.at_feet(belief))


class Striker(_Role):
    """Gets behind the ball on the line from the opponent goal's centre through it, then
    pushes and kicks toward that goal; goes around the ball when on its goal side, so
    it does not push the ball toward its own goal. Without a ball belief it turns in
    place to search.

    Args:
        config: match configuration; default ``RoboCupConfig()``.
        behind: extra distance (m) of the approach point behind the ball's surface
            beyond the robot's footprint.
        align_tolerance: lateral offset (m) from the goal-ball line within which the
            robot counts as lined up and goes for the ball.
    """

    def __init__(self, config: RoboCupConfig | None = None, behind: float = 0.15,
                 align_tolerance: float = 0.12) -> None:
        super().__init__(config)
        if not (math.isfinite(behind) and behind >= 0):
            raise ValueError(f"invalid Striker: behind={behind!r} (must be finite and >= 0)")
        if not (math.isfinite(align_tolerance) and align_tolerance > 0):
            raise ValueError(f"invalid Striker: align_tolerance={align_tolerance!r} (must be finite and > 0)")
        self.behind = behind
        self.align_tolerance = align_tolerance

    def goal(self, belief: Belief) -> np.ndarray:
        """(2,) centre of the opponent goal (field frame, m)."""
        return np.array([attack_sign(belief.team) * self.config.field.half_length, 0.0])

    def approach_point(self, belief: Belief) -> np.ndarray:
        """(2,) the point behind the ball: on the ray from the opponent goal's centre
        through the believed ball, ``robot.radius + ball.radius + behind`` past the ball."""
        ball = belief.ball.mean[:2]
        u = ball - self.goal(belief)
        u = u / max(float(np.hypot(*u)), 1e-9)
        return ball + u * self._standoff()

    def _standoff(self) -> float:
        return self.config.robot.radius + self.config.ball.radius + self.behind

    def act(self, belief: Belief) -> np.ndarray:
        pose = belief.self_pose.mean
        if belief.ball is None:
            return drive(self.config, pose, pose[:2], None)
        me, ball, goal = pose[:2], belief.ball.mean[:2], self.goal(belief)
        u = ball - goal
        u = u / max(float(np.hypot(*u)), 1e-9)  # from the goal through the ball
        rel = me - ball
        along = float(rel @ u)  # > 0: behind the ball (away from the goal)
        lateral = float(u[0] * rel[1] - u[1] * rel[0])
        shot = bearing(ball, goal)
        if along > 0 and abs(lateral) < self.align_tolerance + 0.3 * max(along - self._standoff(), 0.0):
            # lined up: walk through the ball toward the goal, kick when on target
            half = self.config.field.goal_width / 2 - self.config.ball.radius - 0.1
            dist = float(np.hypot(*(goal - ball)))
            tol = max(0.15, math.atan2(max(half, 0.05), dist))
            on_target = abs(wrap_angle(float(pose[2]) - shot)) < tol
            if along < self._standoff() + 0.1:
                return drive(self.config, pose, ball - u * 0.3, shot, kick=on_target and self.at_feet(belief))
            return drive(self.config, pose, self.approach_point(belief), bearing(me, ball))
        clear = self.config.robot.radius + self.config.ball.radius + 0.15
        perp = np.array([-u[1], u[0]]) * (1.0 if lateral >= 0 else -1.0)  # toward the robot's side
        if along < 0:  # goal side of the ball: first to the ball's side, never through it
            target = ball + perp * clear
        else:  # beside or behind: to the approach point, the lateral offset shrinking as it gets behind
            target = self.approach_point(belief) + perp * clear * max(0.0, 1.0 - along / self._standoff())
        return drive(self.config, pose, target, bearing(me, ball))


class Goalie(_Role):
    """Keeps goal: stands on the segment between the own goal's centre and the
    believed ball, inside the penalty area, facing the ball; walks onto a ball inside
    its penalty area and clears it (kicks, never toward its own goal) when at its feet.
    Without a ball belief it stands at the goal centre and turns to search.

    Args:
        config: match configuration; default ``RoboCupConfig()``.
        radius: distance (m) from the goal centre it keeps along the ball line (capped
            by the penalty area).
    """

    def __init__(self, config: RoboCupConfig | None = None, radius: float = 0.5) -> None:
        super().__init__(config)
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"invalid Goalie: radius={radius!r} (must be finite and > 0)")
        self.radius = radius

    def home(self, belief: Belief) -> np.ndarray:
        """(2,) the standing point at the own goal with no ball: the goal centre moved a
        footprint radius into the field."""
        s = attack_sign(belief.team)
        return np.array([-s * (self.config.field.half_length - self.config.robot.radius - 0.05), 0.0])

    def target(self, belief: Belief) -> np.ndarray:
        """(2,) where the keeper stands: on the goal-centre-to-ball segment at
        ``radius`` from the goal centre (closer for a nearer ball), clipped into the
        penalty area."""
        fc, s = self.config.field, attack_sign(belief.team)
        if belief.ball is None:
            return self.home(belief)
        goal = np.array([-s * fc.half_length, 0.0])
        d = belief.ball.mean[:2] - goal
        n = float(np.hypot(*d))
        limit = min(self.radius, fc.penalty_area_depth - 0.05, fc.penalty_area_width / 2 - 0.05)
        p = goal + d / max(n, 1e-9) * min(limit, n)
        lo = self.config.robot.radius * 0.5  # keep the footprint off the goal line
        depth = s * (p[0] - goal[0])
        if depth < lo:  # ball at the goal-line corner: slide along the line, stay in front
            p = np.array([goal[0] + s * lo, p[1]])
        return p

    def act(self, belief: Belief) -> np.ndarray:
        pose = belief.self_pose.mean
        if belief.ball is None:
            return drive(self.config, pose, self.home(belief), None)
        fc, s = self.config.field, attack_sign(belief.team)
        ball = belief.ball.mean[:2]
        in_area = (s * (ball[0] + s * fc.half_length) <= fc.penalty_area_depth + 0.3
                   and abs(ball[1]) <= fc.penalty_area_width / 2 + 0.2)
        target = ball if in_area else self.target(belief)
        outward = s * math.cos(float(pose[2])) > 0.2  # heading away from the own goal
        return drive(self.config, pose, target, bearing(pose[:2], ball), kick=outward and self.at_feet(belief))


class TeamPolicy(_Role):
    """Assigns this robot's role from its belief each step and acts in it.

    Index 0 (from ``belief.agent``) keeps goal (:class:`Goalie`). Of the field players
    (index >= 1), the one nearest the believed ball attacks (:class:`Striker`),
    judged from the robot's own pose and its teammates' estimates in
    ``belief.teammates`` (teammates it has no estimate of do not compete; ties go to the
    lower index); the others support: they stand between the ball and the own goal,
    spread in y, facing the ball. Without a ball belief field players walk to
    formation points in their own half and turn to search.

    Head control (``camera.head_mode == "commanded"``: the action gets a fifth component,
    the head-yaw target as a fraction of ``camera.max_head_yaw``): while the ball is
    believed known and fresh (seen within ``look_age`` s) the head looks at it (its
    bearing from the believed pose, clipped to the head's range); with a stale ball it
    scans around the ball's believed bearing (half the head's range either side); with
    no ball it scans the whole range. The scan is a triangle wave in ``belief.time``
    whose slope is ``camera.head_speed``, so the head follows it exactly; the policy
    stays a stateless function of the belief. In the other head modes the action has
    four components.

    Args:
        config: match configuration; default ``RoboCupConfig()``.
        support_spacing: y spacing (m) of the supporters.
        look_age: s since the ball was last seen up to which the head looks at it
            (older: it scans around it).
    """

    def __init__(self, config: RoboCupConfig | None = None, support_spacing: float = 1.0,
                 look_age: float = 1.0) -> None:
        super().__init__(config)
        if not (math.isfinite(support_spacing) and support_spacing >= 0):
            raise ValueError(f"invalid TeamPolicy: support_spacing={support_spacing!r} (must be finite and >= 0)")
        if not (math.isfinite(look_age) and look_age >= 0):
            raise ValueError(f"invalid TeamPolicy: look_age={look_age!r} (must be finite and >= 0)")
        self.support_spacing = support_spacing
        self.look_age = look_age
        self.commands_head = self.config.camera.head_mode == "commanded"
        self.goalie = Goalie(self.config)
        self.striker = Striker(self.config)

    @staticmethod
    def index(agent: str) -> int:
        """The robot's index within its team (``"blue_2"`` -> 2)."""
        return int(agent.rsplit("_", 1)[1])

    def role(self, belief: Belief) -> str:
        """``"goalie"``, ``"striker"``, ``"support"`` or ``"search"`` (field player, no ball)."""
        me = self.index(belief.agent)
        if me == 0:
            return "goalie"
        if belief.ball is None:
            return "search"
        return "striker" if self._attacker(belief) == me else "support"

    def _field_players(self, belief: Belief) -> list[tuple[int, np.ndarray]]:
        """(index, position) of the field players this robot knows of, itself included."""
        out = [(self.index(belief.agent), belief.self_pose.mean[:2])]
        out += [(self.index(a), e.mean[:2]) for a, e in belief.teammates.items() if self.index(a) != 0]
        return sorted(out, key=lambda t: t[0])

    def _attacker(self, belief: Belief) -> int:
        ball = belief.ball.mean[:2]
        return min(self._field_players(belief), key=lambda t: (float(np.hypot(*(t[1] - ball))), t[0]))[0]

    def support_point(self, belief: Belief) -> np.ndarray:
        """(2,) a supporter's point: halfway between the ball and the own goal's centre,
        offset in y by its rank among the supporters (spacing ``support_spacing``)."""
        fc, s = self.config.field, attack_sign(belief.team)
        ball = belief.ball.mean[:2]
        goal = np.array([-s * fc.half_length, 0.0])
        striker = self._attacker(belief)
        mates = [i for i, _ in self._field_players(belief) if i != striker]
        k = mates.index(self.index(belief.agent))
        offset = (k - (len(mates) - 1) / 2) * self.support_spacing
        if len(mates) == 1:  # a lone supporter stands off the ball's side, toward the centre
            offset = -0.5 * self.support_spacing * (1.0 if ball[1] >= 0 else -1.0)
        p = (ball + goal) / 2 + (0.0, offset)
        lim = fc.half_width - self.config.robot.radius
        return np.array([p[0], float(np.clip(p[1], -lim, lim))])

    def formation_point(self, belief: Belief) -> np.ndarray:
        """(2,) the field player's position without a ball belief: in its own half,
        spread in y by index."""
        fc, s = self.config.field, attack_sign(belief.team)
        n = self.config.team_sizes[0 if belief.team == "blue" else 1] - 1
        i = self.index(belief.agent)
        y = 0.0 if n <= 1 else (i - 1 - (n - 1) / 2) * (fc.width * 0.7 / max(n - 1, 1))
        x = -s * fc.half_length * (0.25 + 0.25 * ((i - 1) % 2))
        return np.array([x, y])

    def head_target(self, belief: Belief) -> float:
        """The head-yaw target in [-1, 1] (fraction of ``camera.max_head_yaw``, relative to
        the body, counter-clockwise): at a fresh ball, else a scan (see the class docstring)."""
        cam = self.config.camera
        limit = cam.max_head_yaw
        if belief.ball is None:
            centre, amplitude = 0.0, limit
        else:
            pose = belief.self_pose.mean
            centre = float(np.clip(wrap_angle(bearing(pose[:2], belief.ball.mean[:2]) - float(pose[2])), -limit, limit))
            if belief.ball.age <= self.look_age:
                return centre / limit
            amplitude = limit / 2
        # triangle wave of slope head_speed through [centre - amplitude, centre + amplitude]
        period = 4 * amplitude / cam.head_speed
        phase = (belief.time / period) % 1.0
        wave = 4 * phase - 1 if phase < 0.5 else 3 - 4 * phase
        return float(np.clip(centre + amplitude * wave, -limit, limit)) / limit

    def act(self, belief: Belief) -> np.ndarray:
        action = self._body(belief)
        if not self.commands_head:
            return action
        return np.append(action, np.float32(self.head_target(belief)))

    def _body(self, belief: Belief) -> np.ndarray:
        """The (4,) walk and kick action of the robot's role."""
        role = self.role(belief)
        if role == "goalie":
            return self.goalie.act(belief)
        if role == "striker":
            return self.striker.act(belief)
        pose = belief.self_pose.mean
        if role == "search":
            return drive(self.config, pose, self.formation_point(belief), None)
        ball = belief.ball.mean[:2]
        return drive(self.config, pose, self.support_point(belief), bearing(pose[:2], ball))
