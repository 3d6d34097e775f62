"""The RoboCup SPL match as a PettingZoo ``ParallelEnv``.

## Description

Two teams of Nao robots (``team_size`` each, default 4 on the current 9 x 6 m SPL
field, or ``team_size=(n_blue, n_red)`` for unequal sides, either possibly empty) play
in a pymunk world. Each robot perceives only what its camera cone shows: noisy
range/bearing detections of the ball, other robots and field landmarks, with
misses, occlusions and false positives, plus its own noisy odometry.

## Agents

``blue_0 … blue_{n_blue-1}``, ``red_0 … red_{n_red-1}``; index 0 is the goalkeeper. Blue
attacks +x.

## Action Space

``Box(-1, 1, (4,), float32)`` per robot: forward, leftward, turn, kick; with
``camera.head_mode="commanded"`` ``Box(-1, 1, (5,), float32)``, the fifth component
``head_yaw`` being the head-yaw target as a fraction of ``camera.max_head_yaw``, which
the head turns to at up to ``camera.head_speed`` rad/s (the header's ``head_yaw``
reports where it points; it starts at 0 at reset). The first three
are clipped to [-1, 1] and scaled to the walking limits (``robot.max_forward`` forward and
``robot.max_backward`` backward, ``robot.max_sideways``, ``robot.max_turn``); the walk
controller reaches the command within the acceleration limits. ``kick > 0`` kicks the
ball along the robot's heading at ``kick * robot.kick_speed`` if the ball lies within
``robot.kick_reach`` of the footprint and ``robot.kick_half_angle`` of the heading.

## Observation Space

A flat ``Box(float32)`` with finite bounds: see :mod:`robocup_env.spaces` for the table,
the bounds and the frames (``observation_frame``: ``"field"``, or ``"team"``/``"robot"``,
where each team attacks +x); ``env.unwrapped.layout.decode(obs, agent)`` returns the
field-frame :class:`CameraFrame`, and ``infos[agent]["camera"]`` holds the same frame (in
float64).

## Rewards

Every robot receives its team's reward, see :mod:`robocup_env.rewards`: ``sparse`` (+1
scored, -1 conceded) or ``shaped`` (a weighted sum of goal, potential-based approach,
ball progress, kick-on-target and possession terms).

## Starting State

The kick-off formation (blue kicks off), the spawn of the configured ``scenario`` (see
:mod:`robocup_env.scenarios`), and over both the poses and ball given in
``reset(options={"poses": {agent: (x, y, theta)}, "ball": (x, y[, vx, vy])})``.
``teleport(agent, pose)`` moves a robot between steps without telling it (a kidnapping).
``reset(seed=s)`` seeds every random stream; a later ``reset()`` without a seed continues
from ``s`` (Gymnasium's convention), so seeded runs with automatic resets repeat.

## Episode End

Truncation after ``max_cycles`` steps; with ``rules.end_on_goal`` termination at the
first goal. Afterwards ``agents`` is empty and ``step`` raises until ``reset``.

## Info

``infos[agent]``: ``camera`` (:class:`CameraFrame`), ``goal`` (scoring team of this
step or None), ``kickoff`` (True when the formation was restored this step, so poses
jumped), ``ball_out`` (True when the ball was put back in play this step), ``comm``
(the team radio's counts: ``sent`` and ``refused`` by this robot, ``delivered``,
``lost`` and ``late`` to it, and its team's ``team_used`` and ``team_remaining``
messages of the budget), ``kicked`` (this robot's kick reached the ball this step),
``kick_on_target`` (and sent it toward the opponent goal, far enough to reach its
line), ``last_touch`` (the agent that last kicked or touched the ball, None since the
last kick-off) and ``team_episode`` (the robot's team since reset: ``return``, the team
reward summed; ``goals_for``, ``goals_against``, ``goal_difference``; ``length`` in
steps). ``team_episode`` is not ``episode``, which SB3's monitors reserve.

## Team radio and faults

``env.unwrapped.channel`` is the :class:`robocup_env.comm.Channel` (reset by ``reset``,
advanced by ``step`` after physics): ``channel.send(agent, payload)`` between steps,
``channel.receive(agent)`` after a step. Injected faults (``faults`` section, off by
default, see :mod:`robocup_env.faults`): ``fault_pose(agent)`` and ``ghost_spot()`` tell
benchmarks what a faulty robot is misled to.

## Arguments

``parallel_env(render_mode=None, config=None, **overrides)``; overrides are
:class:`RoboCupConfig` fields, see :func:`robocup_env.config.make_config`.

## Version History

* v0: initial release.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from .camera import Sensors, head_yaws, measure_odometry
from .comm import Channel
from .config import RoboCupConfig, make_config
from .faults import FaultInjector
from .field import Field
from .geometry import wrap_angle
from .kernels import clip_actions, clip_cast, kick_impulse, walk_commands
from .physics import World, WorldState
from .rewards import Scorekeeper
from .rules import Referee
from .scenarios import SCENARIOS
from .spaces import ObservationLayout
from .types import CameraFrame

__all__ = ["RoboCupEnv", "ACTION_FIELDS"]

#: names of the action components (the fifth only with ``camera.head_mode="commanded"``)
ACTION_FIELDS = ("forward", "leftward", "turn", "kick", "head_yaw")


class RoboCupEnv(ParallelEnv, EzPickle):
    """SPL match with camera-cone observations (see the module docstring)."""

    metadata = {"name": "robocup_v0", "render_modes": ["human", "rgb_array"], "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, config: RoboCupConfig | dict | None = None,
                 **overrides: Any) -> None:
        EzPickle.__init__(self, render_mode=render_mode, config=config, **overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not one of {self.metadata['render_modes']} or None")
        self.config: RoboCupConfig = make_config(config, **overrides)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.config.dt))}
        cfg = self.config
        self.possible_agents = cfg.agent_names
        self._scenario = SCENARIOS[cfg.scenario] if cfg.scenario else None
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.field = Field(cfg.field)
        self.layout = ObservationLayout(cfg, self.field, self.possible_agents)
        self._obs_spaces = {a: self.layout.space() for a in self.possible_agents}
        #: action components: forward, leftward, turn, kick (and head_yaw in commanded head mode)
        self._commanded_head = cfg.camera.head_mode == "commanded"
        self._act_fields = ACTION_FIELDS if self._commanded_head else ACTION_FIELDS[:4]
        width = len(self._act_fields)
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (width,), np.float32) for a in self.possible_agents}
        #: (N,) head yaws (rad) of the commanded head mode
        self._head = np.zeros(cfg.n_agents)
        self.world = World(cfg, self.field)
        self.referee = Referee(cfg, self.field)
        self.scorekeeper = Scorekeeper(cfg, self.possible_agents)
        self.sensors = Sensors(cfg, self.field, self.layout)
        self.channel = Channel(cfg, self.possible_agents)
        self.faults = FaultInjector(cfg, self.possible_agents)
        #: per agent in possible_agents order: its team's name, and whether it plays blue
        self._teams = [self.channel.team_of(a) for a in self.possible_agents]
        self._blue = [bool(s > 0) for s in cfg.team_signs]
        rc = cfg.robot
        self._walk_low = np.array([-rc.max_backward, -rc.max_sideways, -rc.max_turn])
        self._walk_high = np.array([rc.max_forward, rc.max_sideways, rc.max_turn])
        self._walk_scale = np.array([rc.max_forward, rc.max_backward, rc.max_sideways, rc.max_turn], dtype=float)
        nc = cfg.noise
        self._walk_sigma = np.array([nc.motion_sigma_xy, nc.motion_sigma_xy, nc.motion_sigma_theta], dtype=float)
        self._renderer = None
        self._overlays: list = []
        #: generator of the seeds of unseeded resets, from the last seeded reset (None before one)
        self._seeder: np.random.Generator | None = None
        self._rng_motion: np.random.Generator | None = None
        self._rng_sensor: np.random.Generator | None = None
        self._state: WorldState | None = None
        self._frames: dict[str, CameraFrame] = {}
        self._cycles = 0
        self._score = [0, 0]
        self._time = 0.0

    @property
    def max_cycles(self) -> int:
        """Steps before truncation (``config.max_cycles``); settable, as PettingZoo's tests do."""
        return self.config.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        from dataclasses import replace
        self.config = replace(self.config, max_cycles=value)
        self.layout.set_time_limit(value * self.config.dt)  # the bound of the observed time
        self.channel.config = self.config  # the message budget scales with the match length

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a match. See the module docstring for ``options``.

        ``seed`` seeds every random stream of the episode. ``seed=None`` after a seeded
        reset continues that seed's generator (Gymnasium's convention: the next seed is
        drawn from it, so automatic resets of a seeded run repeat); entropy is drawn only
        when the env was never reset with a seed.
        """
        ss = np.random.SeedSequence(self._episode_seed(seed))
        # SeedSequence children are index-stable: motion and sensor streams are as before comm and faults
        motion_ss, sensor_ss, comm_ss, faults_ss, spawn_ss = ss.spawn(5)
        self._rng_motion = np.random.default_rng(motion_ss)
        self._rng_sensor = np.random.default_rng(sensor_ss)
        self.channel.reset(np.random.default_rng(comm_ss))
        self.faults.reset(np.random.default_rng(faults_ss))
        poses, ball = self.referee.kickoff("blue")
        options = options or {}
        if self._scenario is not None:
            options = self._with_spawn(options, np.random.default_rng(spawn_ss))
        poses, ball = self._apply_options(options, poses, ball)
        self.world.reset(poses, ball)
        self.agents = list(self.possible_agents)
        self._cycles = 0
        self._score = [0, 0]
        self._time = 0.0
        self._head = np.zeros(len(self.possible_agents))
        self._snapshot()
        self.scorekeeper.reset(self._poses, self._state.ball[:2])
        n = len(self.possible_agents)
        obs = self._sense(np.zeros((n, 3)), np.zeros(n, dtype=bool))
        infos = self._infos(None, True, False)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _episode_seed(self, seed: int | None) -> int | None:
        """The seed of this episode's SeedSequence: ``seed`` itself when given (the
        streams of a seeded reset never change), else the next draw of the last seeded
        reset's generator, else None (fresh entropy)."""
        if seed is not None:
            self._seeder = np.random.default_rng(seed)
            return seed
        if self._seeder is None:
            return None
        return int(self._seeder.integers(0, 2**63 - 1))

    def _with_spawn(self, options: dict, rng: np.random.Generator) -> dict:
        """``options`` over the scenario's spawn drawn from ``rng``: explicit poses win
        agent by agent, an explicit ball wins over the spawned one."""
        spawn = self._scenario.spawn(self.config, self.field, rng)
        out = {**spawn, **options}
        if isinstance(options.get("poses"), dict):
            out["poses"] = {**spawn.get("poses", {}), **options["poses"]}
        return out

    def _apply_options(self, options: dict, poses: np.ndarray, ball: np.ndarray):
        unknown = set(options) - {"poses", "ball"}
        if unknown:  # PettingZoo's own API test passes arbitrary options: warn, do not fail
            import gymnasium
            gymnasium.logger.warn(f"ignoring unknown reset option(s) {sorted(unknown)}; known: 'poses', 'ball'")
        fc, rc, bc = self.config.field, self.config.robot, self.config.ball
        poses = poses.copy()
        placed = options.get("poses") or {}
        if not isinstance(placed, dict):
            raise TypeError(f"reset option 'poses' must be a dict agent -> (x, y, theta), got {type(placed).__name__}")
        for agent, pose in placed.items():
            self._check_agent(agent)
            p = np.asarray(pose, dtype=np.float64)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"reset pose of {agent!r} must be 3 finite numbers (x, y, theta), got {pose!r}")
            if not self.field.on_carpet(p[0], p[1], rc.radius):
                raise ValueError(f"reset pose of {agent!r} at ({p[0]:.3f}, {p[1]:.3f}) is off the carpet "
                                 f"(|x| <= {fc.carpet_half_length - rc.radius:.2f}, |y| <= {fc.carpet_half_width - rc.radius:.2f})")
            poses[self._index[agent]] = (p[0], p[1], wrap_angle(float(p[2])))
        if "ball" in options:
            b = np.asarray(options["ball"], dtype=np.float64)
            if b.shape not in ((2,), (4,)) or not np.all(np.isfinite(b)):
                raise ValueError(f"reset option 'ball' must be (x, y) or (x, y, vx, vy) finite numbers, got {options['ball']!r}")
            ball = np.concatenate([b, np.zeros(4 - len(b))])
            if not self.field.on_carpet(ball[0], ball[1], bc.radius):
                raise ValueError(f"reset ball at ({ball[0]:.3f}, {ball[1]:.3f}) is off the carpet")
        n = len(poses)
        d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
        d[np.arange(n), np.arange(n)] = np.inf
        i, j = np.unravel_index(np.argmin(d), d.shape)
        if d[i, j] < 2 * rc.radius:
            raise ValueError(f"reset poses place {self.possible_agents[i]!r} and {self.possible_agents[j]!r} "
                             f"{d[i, j]:.3f} m apart, closer than two robot radii ({2 * rc.radius:.2f} m)")
        db = np.hypot(poses[:, 0] - ball[0], poses[:, 1] - ball[1])
        k = int(np.argmin(db))
        if db[k] < rc.radius + bc.radius:
            raise ValueError(f"reset ball at ({ball[0]:.3f}, {ball[1]:.3f}) overlaps {self.possible_agents[k]!r}")
        return poses, ball

    def teleport(self, agent: str, pose) -> None:
        """Move ``agent`` to ``pose`` = (x, y, theta) between steps, at rest, without telling
        it: its odometry and camera are not informed, so its estimators see a kidnapping
        (as when a robot is picked up and put down elsewhere).

        Raises:
            ValueError: for an unknown agent, a malformed pose, a pose off the carpet or on
                top of another robot or the ball (the same checks as ``reset`` options).
        """
        if self._state is None:
            raise RuntimeError("teleport() called before reset()")
        i = self._index[self._check_agent(agent)]
        poses, _ = self._apply_options({"poses": {agent: pose}}, self._poses, self._state.ball)
        self.world.place_robot(i, poses[i])
        self._snapshot()

    # ------------------------------------------------------------------ step
    def step(self, actions: dict[str, Any]):
        """Advance one control period ``dt`` (all robots at once)."""
        if not self.agents:
            raise RuntimeError("step() called after the episode ended (or before reset()); call reset() first")
        act = self._validate_actions(actions)
        cfg = self.config
        z = self._rng_motion.standard_normal((len(self.possible_agents), 7))  # walk 3, kick 1, odometry 3
        walk, walking = self._walk_command(act, z)  # the first three columns of z
        if self._commanded_head:
            self._turn_heads(act[:, 4])
        kick, kickers = self._kick_velocity(act, z)
        prev_poses = self._poses
        prev_ball = self._state.ball.copy()
        self.world.step(walk, kick)
        self._time = (self._cycles + 1) * cfg.dt
        self._cycles += 1
        self.channel.advance(self._time)
        snap = self.world.snapshot()
        poses, ball = snap[0], snap[2]
        decision = self.referee.judge(ball)
        odom = measure_odometry(cfg, prev_poses, poses, z[:, 4:7])
        blue_r, red_r = self.scorekeeper.step(decision.goal, prev_ball, kick, kickers, poses, ball)
        kickoff = False
        if decision.goal is not None:
            self._score[0 if decision.goal == "blue" else 1] += 1
            new_poses, new_ball = self.referee.kickoff("red" if decision.goal == "blue" else "blue")
            self.world.reset(new_poses, new_ball)
            kickoff = True
        elif decision.out:
            self.world.place_ball(*decision.ball)
        # read the world again only if the referee moved something
        self._snapshot(None if kickoff or decision.out else snap)
        self.scorekeeper.settle(self._poses, self._state.ball[:2], kickoff, moved=kickoff or decision.out)
        obs = self._sense(odom, walking)
        rewards = {a: (blue_r if blue else red_r) for a, blue in zip(self.possible_agents, self._blue)}
        done = cfg.rules.end_on_goal and decision.goal is not None
        trunc = self._cycles >= cfg.max_cycles
        terminations = dict.fromkeys(self.possible_agents, done)
        truncations = dict.fromkeys(self.possible_agents, trunc and not done)
        infos = self._infos(decision.goal, kickoff, decision.out)
        if done or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _infos(self, goal: str | None, kickoff: bool, ball_out: bool) -> dict[str, dict[str, Any]]:
        frames = self._frames
        return {a: {"camera": frames[a], "goal": goal, "kickoff": kickoff, "ball_out": ball_out, "comm": comm, **keeper}
                for a, comm, keeper in zip(self.possible_agents, self.channel.all_counts(), self.scorekeeper.infos())}

    def _validate_actions(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        if actions.keys() != self._index.keys() or len(self.agents) != len(self._index):  # else: all there, none extra
            missing = [a for a in self.agents if a not in actions]
            if missing:
                raise ValueError(f"actions missing for agent(s) {missing}")
            extra = [a for a in actions if a not in self._index or a not in self.agents]
            if extra:
                raise ValueError(f"actions given for unknown or inactive agent(s) {extra}; active: {self.agents}")
        try:
            out = np.array([actions[a] for a in self.possible_agents], dtype=np.float64)
        except (ValueError, TypeError):
            out = None
        width = len(self._act_fields)
        if out is None or out.shape != (len(self.possible_agents), width):
            for a in self.possible_agents:
                try:
                    shape = np.asarray(actions[a], dtype=np.float64).shape
                except (ValueError, TypeError) as exc:
                    raise TypeError(f"action of {a!r} is not numeric: {actions[a]!r}") from exc
                if shape != (width,):
                    raise ValueError(f"action of {a!r} has shape {shape}, expected ({width},) = "
                                     + ", ".join(self._act_fields))
        i = clip_actions(out)  # documented: out-of-range components are clipped
        if i >= 0:
            bad = [f for f, v in zip(self._act_fields, out[i]) if not np.isfinite(v)]
            raise ValueError(f"action of {self.possible_agents[i]!r} is not finite: {', '.join(bad)} in {out[i].tolist()}")
        return out

    def _turn_heads(self, command: np.ndarray) -> None:
        """Turn every head toward ``command * camera.max_head_yaw`` by at most
        ``camera.head_speed * dt`` this step (command (N,) in [-1, 1])."""
        cam = self.config.camera
        step = cam.head_speed * self.config.dt
        self._head = self._head + np.clip(command * cam.max_head_yaw - self._head, -step, step)

    def _walk_command(self, act: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Executed walk commands (N, 3) of clipped actions (scaled, noised, limited) and
        whether each robot walks (N,)."""
        return walk_commands(act, z, self._walk_scale, self._walk_sigma, self._walk_low, self._walk_high)

    def _kick_velocity(self, act: np.ndarray, z: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        """The (2,) ball velocity change of this step's kicks (None without one) and the
        indices of the robots whose kick reached the ball (:func:`robocup_env.rules.ball_at_feet`),
        from the clipped actions (N, >= 4) and the step's normal draws (N, 7), column 3 of each."""
        rc, bc = self.config.robot, self.config.ball
        total, hit = kick_impulse(self._poses, self._state.ball, act, z, rc.kick_reach, rc.radius, bc.radius,
                                  rc.kick_half_angle, rc.kick_direction_sigma, rc.kick_speed)
        return (total if len(hit) else None), hit

    # ------------------------------------------------------------------ sensing
    def _sense(self, odom: np.ndarray, walking: np.ndarray) -> dict[str, np.ndarray]:
        n = len(self.possible_agents)
        heads = self._head.copy() if self._commanded_head else head_yaws(self.config, self._time, n)
        self._heads = heads
        camera_on = self.config.camera_frame_at(self._time)
        faults = self.faults.sensor_faults(self._poses, self._time) if camera_on else None
        obs64 = self.sensors.observe(self._poses, self._state.ball, heads, walking, self._time, odom,
                                     self._rng_sensor, camera_on, faults)
        layout = self.layout
        obs32 = clip_cast(obs64, layout.low, layout.high)  # the documented bounds (see robocup_env.spaces)
        if layout.frame != "field":
            obs32 = layout.to_frame(obs64).astype(np.float32)
        odometry = obs64[:, 1:4].copy()  # each frame's (3,) row of it, apart from the observation
        t, decode, frame = float(self._time), layout.detections, CameraFrame.deferred
        self._frames = {a: frame(a, t, odo, yaw, partial(decode, row, a))  # decoded on first use
                        for a, odo, yaw, row in zip(self.possible_agents, odometry, heads.tolist(), obs64)}
        return dict(zip(self.possible_agents, obs32))

    def _snapshot(self, snap: tuple | None = None) -> None:
        """Record the world's state (``snap``: a ``World.snapshot()`` taken since the last change)."""
        poses, vel, ball = self.world.snapshot() if snap is None else snap
        self._poses = poses
        self._state = WorldState(poses, vel, ball, self._time, (self._score[0], self._score[1]))

    # ------------------------------------------------------------------ truth
    def truth(self) -> WorldState:
        """Ground truth now (a copy: later steps do not change it)."""
        if self._state is None:
            raise RuntimeError("truth() called before reset()")
        s = self._state
        return WorldState(s.poses.copy(), s.velocities.copy(), s.ball.copy(), s.time, s.score)

    def state(self) -> np.ndarray:
        """The ground truth as a flat float32 array (see :meth:`WorldState.flat`)."""
        return self.truth().flat()

    @property
    def state_space(self) -> spaces.Box:
        n = len(self.possible_agents)
        size = 6 * n + 4 + 3
        return spaces.Box(-np.inf, np.inf, (size,), np.float32)

    def fault_pose(self, agent: str) -> np.ndarray | None:
        """The pose T(pose) (3,) = (x, y, theta), field frame, that ``agent``'s misled
        self-localisation is led to (``faults.biased_agent`` once ``faults.start_time`` has
        passed), or None for a healthy robot. Truth, for benchmarks."""
        if self._state is None:
            raise RuntimeError("fault_pose() called before reset()")
        return self.faults.fault_pose(self._check_agent(agent), self._poses, self._time)

    def ghost_spot(self) -> np.ndarray | None:
        """The field position (2,) in m of the ghost ball ``faults.ghost_agent``'s camera
        sees (once ``faults.start_time`` has passed), or None. Truth, for benchmarks."""
        if self._state is None:
            raise RuntimeError("ghost_spot() called before reset()")
        return self.faults.ghost_spot(self._time)

    def head_yaws(self) -> np.ndarray:
        """(N,) every robot's head yaw now (rad, relative to its heading), in
        ``possible_agents`` order (a copy)."""
        if self._state is None:
            raise RuntimeError("head_yaws() called before reset()")
        return self._heads.copy()

    def camera_frame(self, agent: str) -> CameraFrame:
        """The latest camera frame of ``agent``."""
        return self._frames[self._check_agent(agent)]

    # ------------------------------------------------------------------ rendering
    def add_overlay(self, draw) -> None:
        """Register ``draw(canvas)`` to be called on every rendered frame after the scene.

        ``canvas`` is a :class:`robocup_env.render.Canvas` (field-frame drawing helpers:
        ``point``, ``ellipse``, ``line``). Estimator wrappers use it for belief overlays.
        """
        self._overlays.append(draw)

    def clear_overlays(self) -> None:
        self._overlays.clear()

    def render(self):
        """Draw the scene: an (H, W, 3) uint8 array in ``rgb_array`` mode, a window in ``human``."""
        if self.render_mode is None:
            import gymnasium
            gymnasium.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._state is None:
            raise RuntimeError("render() called before reset()")
        if self._renderer is None:
            from .render import Renderer
            self._renderer = Renderer(self.config, self.field, self.render_mode)
        return self._renderer.draw(self, self._overlays)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
