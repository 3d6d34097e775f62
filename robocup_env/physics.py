"""The pymunk world: carpet, walls, goals, robots and ball.

Robots are dynamic circles driven by the omnidirectional walk through a kinematic
*control body* per robot, a pivot joint and a gear joint with zero bias and a bounded
force (Chipmunk's top-down "tank" pattern): the joints pull each robot toward its
commanded velocity with at most the configured linear and angular acceleration, while
contacts with other robots, posts and walls still act. Rolling friction of the ball is
a pivot joint to the static body whose force is capped at ``mass * deceleration``, a
constant deceleration exactly as B-Human models it, solved inside pymunk's C core.

The space is built fresh at every :meth:`World.reset`, so nothing carries over between
episodes and the same commands give bit-identical trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as pb

from .config import RoboCupConfig
from .field import Field
from .kernels import body_state, control_rows

__all__ = ["World", "WorldState"]

_WALL_RADIUS = 0.1
_NET_RADIUS = 0.02
_F = pb.BodyFields
_FIELDS = _F.ANGLE | _F.POSITION | _F.VELOCITY | _F.ANGULAR_VELOCITY
_FIELDS_SET = _FIELDS
_STRIDE = pb.get_body_layout(_FIELDS).float_stride
if _STRIDE != 6 or pb.get_body_layout(_FIELDS)[_F.POSITION] != (1, 2):  # pragma: no cover
    raise ImportError("pymunk.batch packs bodies differently than robocup_env expects; install pymunk 7.x")


@dataclass(frozen=True)
class WorldState:
    """Ground truth at one instant (field frame, SI units).

    Attributes:
        poses: (2n, 3) x, y, theta of every robot in ``possible_agents`` order.
        velocities: (2n, 3) vx, vy (field frame, m/s), omega (rad/s).
        ball: (4,) x, y, vx, vy.
        time: seconds since reset.
        score: (blue, red) goals.
    """

    poses: np.ndarray
    velocities: np.ndarray
    ball: np.ndarray
    time: float
    score: tuple[int, int]

    def flat(self) -> np.ndarray:
        """The state as one float32 vector: poses, velocities, ball, time, score."""
        return np.concatenate(
            [self.poses.ravel(), self.velocities.ravel(), self.ball,
             [self.time, float(self.score[0]), float(self.score[1])]]
        ).astype(np.float32)


class World:
    """pymunk simulation of one SPL match (no rules, no sensing).

    Args:
        config: the match configuration.
        field: the derived field geometry.
    """

    def __init__(self, config: RoboCupConfig, field: Field) -> None:
        self.config = config
        self.field = field
        self.n = config.n_agents
        self.space: pymunk.Space | None = None
        self._robots: list[pymunk.Body] = []
        self._controls: list[pymunk.Body] = []
        self._ball: pymunk.Body | None = None
        # pymunk.batch.Buffer's native arrays are never freed (pymunk 7.4): one read and one
        # write buffer per World, reused by every reset and step, keep the memory flat
        self._buffer = pb.Buffer()
        self._write_buffer = pb.Buffer()
        #: (bodies * 6,) float64 records written to the space each step, exported by _write_buffer
        self._write = np.zeros(0)
        #: (bodies, 6) the records of the last snapshot while the space has not changed since, else None
        self._rows: np.ndarray | None = None

    # ------------------------------------------------------------------ building
    def reset(self, poses: np.ndarray, ball: np.ndarray) -> None:
        """Build a fresh space with robots at ``poses`` (2n, 3) and the ball (4,)."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = 10
        space.add(*self._static_shapes(space.static_body))
        self._add_robots(space, poses)
        ball_body = self._add_ball(space, ball)
        self._ball = ball_body
        self.space = space
        # map bodies to rows of the batched buffers (native iteration order)
        self._buffer.clear()
        pb.get_space_bodies(space, _F.BODY_ID, self._buffer)
        ids = list(np.frombuffer(self._buffer.int_buf(), dtype=np.uintp))
        if self._write.size != len(ids) * _STRIDE:  # the first reset: the body count never changes after it
            self._write = np.zeros(len(ids) * _STRIDE)
            self._write_buffer.set_float_buf(self._write)
        row = {int(b): k for k, b in enumerate(ids)}
        self._robot_rows = np.array([row[b.id] for b in self._robots], dtype=np.int64)
        self._control_rows = np.array([row[b.id] for b in self._controls], dtype=np.int64)
        self._ball_row = row[ball_body.id]
        self._rows = None

    def _static_shapes(self, static: pymunk.Body) -> list[pymunk.Shape]:
        """Carpet walls, goal posts and nets."""
        cfg, fc = self.config, self.config.field
        hx, hy = fc.carpet_half_length + _WALL_RADIUS, fc.carpet_half_width + _WALL_RADIUS
        shapes: list[pymunk.Shape] = []
        corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            seg = pymunk.Segment(static, a, b, _WALL_RADIUS)
            seg.elasticity, seg.friction = 0.5, 0.5
            shapes.append(seg)
        post_r = fc.goal_post_diameter / 2
        gy = fc.goal_width / 2
        for sx in (1.0, -1.0):
            x0, x1 = sx * fc.half_length, sx * (fc.half_length + fc.goal_depth)
            for sy in (1.0, -1.0):
                post = pymunk.Circle(static, post_r, (x0, sy * gy))
                post.elasticity, post.friction = cfg.ball.elasticity, 0.0
                shapes.append(post)
                side = pymunk.Segment(static, (x0 + sx * post_r, sy * gy), (x1, sy * gy), _NET_RADIUS)
                side.elasticity, side.friction = cfg.ball.net_elasticity, 0.5
                shapes.append(side)
            back = pymunk.Segment(static, (x1, gy), (x1, -gy), _NET_RADIUS)
            back.elasticity, back.friction = cfg.ball.net_elasticity, 0.5
            shapes.append(back)
        return shapes

    def _add_robots(self, space: pymunk.Space, poses: np.ndarray) -> None:
        """Robots with their kinematic control bodies and force-capped walk joints."""
        rc = self.config.robot
        moment = pymunk.moment_for_circle(rc.mass, 0.0, rc.radius)
        self._robots, self._controls = [], []
        for i in range(self.n):
            body = pymunk.Body(rc.mass, moment)
            body.position = (float(poses[i, 0]), float(poses[i, 1]))
            body.angle = float(poses[i, 2])
            shape = pymunk.Circle(body, rc.radius)
            shape.elasticity, shape.friction = rc.elasticity, 0.3
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = body.position
            pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias, pivot.max_force = 0.0, rc.mass * rc.max_linear_accel
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.max_bias, gear.max_force = 0.0, moment * rc.max_angular_accel
            space.add(body, shape, control, pivot, gear)
            self._robots.append(body)
            self._controls.append(control)

    def _add_ball(self, space: pymunk.Space, ball: np.ndarray) -> pymunk.Body:
        """The ball, with rolling friction as a force-capped pivot to the static body."""
        bc = self.config.ball
        ball_body = pymunk.Body(bc.mass, pymunk.moment_for_circle(bc.mass, 0.0, bc.radius))
        ball_body.position = (float(ball[0]), float(ball[1]))
        ball_body.velocity = (float(ball[2]), float(ball[3]))
        ball_shape = pymunk.Circle(ball_body, bc.radius)
        ball_shape.elasticity, ball_shape.friction = bc.elasticity, 0.0
        friction = pymunk.PivotJoint(space.static_body, ball_body, (0.0, 0.0), (0.0, 0.0))
        friction.max_bias, friction.max_force = 0.0, bc.mass * bc.deceleration
        space.add(ball_body, ball_shape, friction)
        return ball_body

    # ------------------------------------------------------------------ state
    def _read(self) -> np.ndarray:
        """(bodies, 6) angle, x, y, vx, vy, omega of every non-static body (native order)."""
        buf = self._buffer
        buf.clear()
        pb.get_space_bodies(self.space, _FIELDS, buf)
        return np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, _STRIDE).copy()

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(poses (2n, 3), velocities (2n, 3), ball (4,)) read in one pass.

        poses are x, y, theta (wrapped to (-pi, pi]); velocities vx, vy (field frame), omega.
        """
        if self._rows is None:
            self._rows = self._read()
        return body_state(self._rows, self._robot_rows, self._ball_row)

    def place_robot(self, i: int, pose: np.ndarray) -> None:
        """Move robot ``i`` to ``pose`` (3,) at rest (a referee pick-up)."""
        body, control = self._robots[i], self._controls[i]
        body.position = control.position = (float(pose[0]), float(pose[1]))
        body.angle = float(pose[2])
        body.velocity = control.velocity = (0.0, 0.0)
        body.angular_velocity = control.angular_velocity = 0.0
        self._rows = None

    def place_ball(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        self._ball.position = (float(x), float(y))
        self._ball.velocity = (float(vx), float(vy))
        self._ball.angular_velocity = 0.0
        self._rows = None

    # ------------------------------------------------------------------ stepping
    def step(self, walk: np.ndarray, kick_velocity: np.ndarray | None = None) -> None:
        """Advance one control period.

        Args:
            walk: (2n, 3) executed walk command per robot in its own frame: forward m/s,
                leftward m/s, turn rad/s (already limited and noised).
            kick_velocity: optional (2,) field-frame velocity change given to the ball at
                the start of the period (the sum of this period's kicks).

        The control bodies are set in one batched write: each moves with its robot's
        command rotated to the field frame at the heading expected mid-period.
        """
        rows = self._read() if self._rows is None else self._rows
        self._rows = None  # the space moves on
        write = self._write.reshape(rows.shape)  # in place: the write buffer exports this array
        control_rows(rows, write, self._robot_rows, self._control_rows, np.ascontiguousarray(walk, dtype=float),
                     self.config.dt)
        if kick_velocity is not None:
            write[self._ball_row, 3:5] += kick_velocity
        pb.set_space_bodies(self.space, _FIELDS_SET, self._write_buffer)
        h = self.config.substep_dt
        space = self.space
        for _ in range(self.config.substeps):
            space.step(h)
