"""Typed, frozen configuration for the robocup environment.

Every number from the SPL rule books that the simulator uses is a field here, in SI
units (metres, seconds, radians, kilograms). Derived values are properties. Invalid
values raise :class:`ValueError` naming the field and the offending value.

Build a configuration with :func:`make_config`, which accepts flat keyword overrides
(``max_cycles=200``), dotted ones (``camera.fov=1.2``) or nested dictionaries
(``camera={"fov": 1.2}``), and rejects unknown keys.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields, replace
from dataclasses import field as _dc_field
from typing import Any, Mapping

import numpy as np

__all__ = [
    "FieldConfig",
    "RobotConfig",
    "BallConfig",
    "CameraConfig",
    "GlobalEyeConfig",
    "NoiseConfig",
    "RulesConfig",
    "CommConfig",
    "FaultsConfig",
    "RoboCupConfig",
    "FIELD_PRESETS",
    "make_config",
]


def _check(cond: bool, name: str, value: Any, why: str) -> None:
    if not cond:
        raise ValueError(f"invalid config: {name}={value!r} ({why})")


def _finite(name: str, value: Any) -> None:
    _check(
        isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
        name,
        value,
        "must be a finite number",
    )


def _positive(name: str, value: Any) -> None:
    _finite(name, value)
    _check(value > 0, name, value, "must be > 0")


def _non_negative(name: str, value: Any) -> None:
    _finite(name, value)
    _check(value >= 0, name, value, "must be >= 0")


def _probability(name: str, value: Any) -> None:
    _finite(name, value)
    _check(0.0 <= value <= 1.0, name, value, "must lie in [0, 1]")


@dataclass(frozen=True)
class FieldConfig:
    """Field geometry (distances to line centres), metres.

    Use :data:`FIELD_PRESETS` (``"spl2012"``, ``"spl"``) or :meth:`preset`.
    """

    name: str = "spl"
    length: float = 9.0
    width: float = 6.0
    border: float = 0.7
    line_width: float = 0.05
    center_circle_radius: float = 0.75
    penalty_area_depth: float = 1.65
    penalty_area_width: float = 4.0
    goal_area_depth: float = 0.6  # 0 means the field has no goal area (SPL 2012)
    goal_area_width: float = 2.2
    penalty_mark_distance: float = 1.3
    goal_width: float = 1.6  # between post centres
    goal_post_diameter: float = 0.1
    goal_depth: float = 0.5

    def __post_init__(self) -> None:
        for f in ("length", "width", "line_width", "center_circle_radius", "penalty_area_depth",
                  "penalty_area_width", "penalty_mark_distance", "goal_width",
                  "goal_post_diameter", "goal_depth"):
            _positive(f"field.{f}", getattr(self, f))
        for f in ("border", "goal_area_depth", "goal_area_width"):
            _non_negative(f"field.{f}", getattr(self, f))
        _check(self.penalty_area_width < self.width, "field.penalty_area_width",
               self.penalty_area_width, "must be narrower than the field")
        _check(self.goal_width < self.penalty_area_width, "field.goal_width", self.goal_width,
               "must be narrower than the penalty area")
        _check(self.penalty_area_depth < self.length / 2, "field.penalty_area_depth",
               self.penalty_area_depth, "must be shorter than half the field")
        _check(self.border >= self.goal_depth or self.border > 0, "field.border", self.border,
               "must leave room for the goals")

    @property
    def half_length(self) -> float:
        return self.length / 2

    @property
    def half_width(self) -> float:
        return self.width / 2

    @property
    def carpet_half_length(self) -> float:
        return self.length / 2 + self.border

    @property
    def carpet_half_width(self) -> float:
        return self.width / 2 + self.border

    @property
    def has_goal_area(self) -> bool:
        return self.goal_area_depth > 0 and self.goal_area_width > 0

    @staticmethod
    def preset(name: str) -> "FieldConfig":
        """Return the named preset (``"spl"`` or ``"spl2012"``)."""
        if name not in FIELD_PRESETS:
            raise ValueError(
                f"invalid config: field={name!r} (unknown preset; choose one of {sorted(FIELD_PRESETS)})"
            )
        return FIELD_PRESETS[name]


FIELD_PRESETS: dict[str, FieldConfig] = {
    "spl": FieldConfig(),
    "spl2012": FieldConfig(
        name="spl2012",
        length=6.0,
        width=4.0,
        center_circle_radius=0.6,
        penalty_area_depth=0.6,
        penalty_area_width=2.2,
        goal_area_depth=0.0,
        goal_area_width=0.0,
        penalty_mark_distance=1.8,
        goal_width=1.4,
    ),
}


@dataclass(frozen=True)
class RobotConfig:
    """Nao body and walking limits (robot frame, SI units)."""

    radius: float = 0.2
    mass: float = 5.2
    max_forward: float = 0.25
    max_backward: float = 0.15
    max_sideways: float = 0.2
    max_turn: float = 1.8
    max_linear_accel: float = 1.0  # m/s^2, limit of the walking controller
    max_angular_accel: float = 6.0  # rad/s^2
    kick_reach: float = 0.12  # m in front of the footprint edge
    kick_half_angle: float = 0.6  # rad either side of the heading
    kick_speed: float = 3.0  # m/s ball speed for kick = 1
    kick_direction_sigma: float = 0.05  # rad
    elasticity: float = 0.3

    def __post_init__(self) -> None:
        for f in ("radius", "mass", "max_forward", "max_backward", "max_sideways", "max_turn",
                  "max_linear_accel", "max_angular_accel", "kick_reach", "kick_half_angle",
                  "kick_speed"):
            _positive(f"robot.{f}", getattr(self, f))
        _non_negative("robot.kick_direction_sigma", self.kick_direction_sigma)
        _probability("robot.elasticity", self.elasticity)


@dataclass(frozen=True)
class BallConfig:
    """Ball size, mass and rolling friction."""

    radius: float = 0.05
    mass: float = 0.044
    deceleration: float = 0.3  # m/s^2, rolling friction as constant deceleration
    stop_speed: float = 0.08  # m/s, below this a rolling ball counts as stopped
    elasticity: float = 0.7
    net_elasticity: float = 0.1

    def __post_init__(self) -> None:
        for f in ("radius", "mass", "deceleration"):
            _positive(f"ball.{f}", getattr(self, f))
        _non_negative("ball.stop_speed", self.stop_speed)
        _probability("ball.elasticity", self.elasticity)
        _probability("ball.net_elasticity", self.net_elasticity)


@dataclass(frozen=True)
class CameraConfig:
    """The Nao camera cone and the B-Human camera-geometry noise model.

    Radial sigma = h / tan(atan(h / d) - radial_angle_sigma) - d; lateral sigma =
    d * tan(bearing_sigma_walking) (``bearing_sigma_standing`` when the robot stands), so
    the bearing sigma is the lateral angle itself.

    Head: ``head_mode="fixed"`` looks straight ahead, ``"scan"`` sweeps a sine of
    ``scan_amplitude`` and ``scan_period``, ``"commanded"`` adds a fifth action component,
    the head-yaw target as a fraction of ``max_head_yaw`` (the Nao's +-119.5 deg), which
    the head turns to at up to ``head_speed`` rad/s (default pi: B-Human's default head
    motion speed, ``SetHeadTarget`` in its code release; the Nao's HeadYaw joint itself
    is faster).
    """

    fov: float = math.radians(56.0)
    height: float = 0.5
    min_ground_range: float = 0.3  # ball and landmarks closer than this are below the image
    ball_range: float = 5.0
    robot_range: float = 4.0
    landmark_range: float = 5.0
    radial_angle_sigma: float = 0.02
    bearing_sigma_walking: float = 0.06
    bearing_sigma_standing: float = 0.04
    detection_prob_near: float = 0.95
    detection_prob_far: float = 0.6  # at the maximum range, linear in between
    ghost_ball_rate: float = 0.02  # expected false balls per frame
    ghost_robot_rate: float = 0.02  # expected false robots per frame
    head_mode: str = "fixed"  # "fixed" (straight ahead), "scan" or "commanded" (a 5th action component)
    scan_amplitude: float = math.radians(60.0)
    scan_period: float = 4.0
    max_head_yaw: float = math.radians(119.5)
    head_speed: float = math.pi  # rad/s, B-Human's default head motion speed (SetHeadTarget)
    robot_identity: str = "team"  # "team" (colour only), "full" (agent name) or "none"
    landmark_identity: str = "id"  # "id" (unique id) or "type"
    max_ball_detections: int = 3
    max_robot_detections: int = 0  # 0: 2 * team_size + 2
    max_landmark_detections: int = 0  # 0: one slot per landmark of the field

    def __post_init__(self) -> None:
        _finite("camera.fov", self.fov)
        _check(0 < self.fov <= 2 * math.pi, "camera.fov", self.fov, "must lie in (0, 2*pi]")
        for f in ("height", "ball_range", "robot_range", "landmark_range", "scan_period", "head_speed"):
            _positive(f"camera.{f}", getattr(self, f))
        for f in ("min_ground_range", "radial_angle_sigma", "bearing_sigma_walking",
                  "bearing_sigma_standing", "ghost_ball_rate", "ghost_robot_rate",
                  "scan_amplitude", "max_head_yaw"):
            _non_negative(f"camera.{f}", getattr(self, f))
        _probability("camera.detection_prob_near", self.detection_prob_near)
        _probability("camera.detection_prob_far", self.detection_prob_far)
        _check(self.head_mode in ("fixed", "scan", "commanded"), "camera.head_mode", self.head_mode,
               "must be 'fixed', 'scan' or 'commanded'")
        _check(self.scan_amplitude <= self.max_head_yaw, "camera.scan_amplitude",
               self.scan_amplitude, "must not exceed camera.max_head_yaw")
        _check(self.robot_identity in ("team", "full", "none"), "camera.robot_identity",
               self.robot_identity, "must be 'team', 'full' or 'none'")
        _check(self.landmark_identity in ("id", "type"), "camera.landmark_identity",
               self.landmark_identity, "must be 'id' or 'type'")
        for f in ("max_ball_detections", "max_robot_detections", "max_landmark_detections"):
            v = getattr(self, f)
            _check(isinstance(v, int) and not isinstance(v, bool) and v >= 0, f"camera.{f}", v,
                   "must be an integer >= 0")
        _check(self.max_ball_detections >= 1, "camera.max_ball_detections",
               self.max_ball_detections, "must be >= 1")
        # the radial formula diverges where atan(h/d) <= radial_angle_sigma
        far = max(self.ball_range, self.robot_range, self.landmark_range)
        _check(math.atan(self.height / far) > self.radial_angle_sigma, "camera.radial_angle_sigma",
               self.radial_angle_sigma, f"too large for a {self.height} m camera seeing {far} m")


@dataclass(frozen=True)
class GlobalEyeConfig:
    """The source study's first sensor: every robot and the ball in the field frame."""

    position_sigma: float = 0.05
    heading_sigma: float = 0.05
    dropout: float = 0.1

    def __post_init__(self) -> None:
        _non_negative("global_eye.position_sigma", self.position_sigma)
        _non_negative("global_eye.heading_sigma", self.heading_sigma)
        _probability("global_eye.dropout", self.dropout)


@dataclass(frozen=True)
class NoiseConfig:
    """Process noise of the executed walk and odometry noise.

    The executed walk is the command plus Gaussian noise of standard deviation
    ``motion_sigma_xy`` (m/s, each axis of the robot frame) and ``motion_sigma_theta``
    (rad/s) while the robot is commanded to move. Odometry reports the true displacement
    over the step, shortened by ``odometry_forward_bias`` (a fraction) on the forward
    axis, plus noise with standard deviation proportional to the motion.
    """

    motion_sigma_xy: float = 0.02
    motion_sigma_theta: float = 0.05
    odometry_translation: float = 0.2
    odometry_rotation: float = 0.3
    odometry_forward_bias: float = 0.0

    def __post_init__(self) -> None:
        for f in ("motion_sigma_xy", "motion_sigma_theta", "odometry_translation",
                  "odometry_rotation"):
            _non_negative(f"noise.{f}", getattr(self, f))
        _finite("noise.odometry_forward_bias", self.odometry_forward_bias)
        _check(0 <= self.odometry_forward_bias < 1, "noise.odometry_forward_bias",
               self.odometry_forward_bias, "must lie in [0, 1)")


@dataclass(frozen=True)
class RulesConfig:
    """Referee and reward settings (the terms are defined in :mod:`robocup_env.rewards`).

    ``reward_mode="sparse"``: +1 to every robot of the scoring team, -1 to every robot of
    the conceding team. ``"shaped"``: per step the weighted sum of a goal term (+-1), the
    potential-based approach term, ball progress toward the opponent goal, kicks on
    target and possession.

    Attributes:
        reward_mode: ``"sparse"`` or ``"shaped"``.
        goal_weight: shaped: per goal scored (conceded: minus).
        approach_weight: shaped: per metre of the potential phi = minus the distance from
            the team's robot nearest the ball to the ball.
        shaping_gamma: shaped: discount of the potential-based approach term, in [0, 1]
            (1: a plain difference of potentials, paid only for distance closed; below 1
            a standing team earns ``(1 - gamma) * distance`` a step, which an episode
            ended by a goal forfeits, so scoring pays less than waiting).
        progress_weight: shaped: per half field length by which the ball's distance to
            the centre of the opponent goal shrinks (grows: minus).
        kick_weight: shaped: per kick on target by a robot of the team.
        possession_weight: shaped: per step the team holds the ball (the other: minus).
        end_on_goal: terminate the episode at the first goal.
    """

    reward_mode: str = "sparse"
    goal_weight: float = 1.0
    approach_weight: float = 0.1
    shaping_gamma: float = 1.0
    progress_weight: float = 1.0
    kick_weight: float = 0.1
    possession_weight: float = 0.002
    end_on_goal: bool = False

    def __post_init__(self) -> None:
        _check(self.reward_mode in ("sparse", "shaped"), "rules.reward_mode", self.reward_mode,
               "must be 'sparse' or 'shaped'")
        for f in ("goal_weight", "approach_weight", "progress_weight", "kick_weight", "possession_weight"):
            _non_negative(f"rules.{f}", getattr(self, f))
        _probability("rules.shaping_gamma", self.shaping_gamma)
        _check(isinstance(self.end_on_goal, bool), "rules.end_on_goal", self.end_on_goal,
               "must be a bool")


@dataclass(frozen=True)
class CommConfig:
    """The team radio (:class:`robocup_env.comm.Channel`): SPL budget, latency, burst loss.

    Latency of a delivery: ``base_latency`` plus an exponential jitter of scale
    ``latency_jitter`` or, with probability ``tail_prob``, a heavy-tail delay
    log-uniform (density proportional to 1 / delay) between ``late_after`` and
    ``max_latency``; every delay is capped at ``max_latency``. Loss follows a
    Gilbert-Elliott chain per receiving robot, stepped once per control period: good ->
    bad with ``p_good_to_bad``, bad -> good with ``p_bad_to_good``; a delivery is lost
    with ``loss_good`` or ``loss_bad`` depending on the receiver's state when it is sent.

    Attributes:
        max_payload: bytes per message (SPL: 128).
        budget_per_game: messages per team per game (SPL 2023+: 1200).
        game_duration: s the budget is for (two 10-minute halves).
        base_latency: s, the minimum delay.
        latency_jitter: s, scale of the exponential jitter.
        tail_prob: probability that a delivery takes a heavy-tail delay.
        max_latency: s, cap of every delay.
        late_after: s; a delivery slower than this counts as late.
        p_good_to_bad: per control period, per receiver.
        p_bad_to_good: per control period, per receiver.
        loss_good: loss probability in the good state.
        loss_bad: loss probability in the bad state.
    """

    max_payload: int = 128
    budget_per_game: int = 1200
    game_duration: float = 1200.0
    base_latency: float = 0.05
    latency_jitter: float = 0.03
    tail_prob: float = 0.03
    max_latency: float = 2.0
    late_after: float = 0.5
    p_good_to_bad: float = 0.02
    p_bad_to_good: float = 0.25
    loss_good: float = 0.02
    loss_bad: float = 0.7

    def __post_init__(self) -> None:
        for f in ("max_payload", "budget_per_game"):
            v = getattr(self, f)
            _check(isinstance(v, int) and not isinstance(v, bool) and v >= 1, f"comm.{f}", v,
                   "must be an integer >= 1")
        for f in ("game_duration", "max_latency", "late_after"):
            _positive(f"comm.{f}", getattr(self, f))
        for f in ("base_latency", "latency_jitter"):
            _non_negative(f"comm.{f}", getattr(self, f))
        for f in ("tail_prob", "p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"):
            _probability(f"comm.{f}", getattr(self, f))
        _check(self.base_latency <= self.max_latency, "comm.base_latency", self.base_latency,
               f"must not exceed comm.max_latency={self.max_latency}")
        _check(self.late_after <= self.max_latency, "comm.late_after", self.late_after,
               f"must not exceed comm.max_latency={self.max_latency}")


@dataclass(frozen=True)
class FaultsConfig:
    """Injected faults (:mod:`robocup_env.faults`), all off by default.

    Attributes:
        biased_agent: agent whose self-localisation is misled ("" = none): its landmark
            detections are computed as if it stood at T(pose).
        bias_mode: ``"offset"`` (T translates by ``bias_offset`` in a direction drawn per
            reset) or ``"mirror"`` (T rotates the world by pi about the centre spot).
        bias_offset: m, the translation of ``"offset"`` mode.
        ghost_agent: agent whose camera sees a persistent ghost ball ("" = none).
        ghost_detection_prob: per frame while the ghost spot is in that camera's view.
        burst_loss_periods: ``((start_s, end_s), ...)``: every message sent at a time t
            with start <= t < end is lost for every receiver.
        start_time: s after reset when the biased and ghost faults begin.
    """

    biased_agent: str = ""
    bias_mode: str = "offset"
    bias_offset: float = 1.0
    ghost_agent: str = ""
    ghost_detection_prob: float = 0.8
    burst_loss_periods: tuple = ()
    start_time: float = 0.0

    def __post_init__(self) -> None:
        for f in ("biased_agent", "ghost_agent"):
            _check(isinstance(getattr(self, f), str), f"faults.{f}", getattr(self, f), "must be a str")
        _check(self.bias_mode in ("offset", "mirror"), "faults.bias_mode", self.bias_mode,
               "must be 'offset' or 'mirror'")
        _non_negative("faults.bias_offset", self.bias_offset)
        _probability("faults.ghost_detection_prob", self.ghost_detection_prob)
        _non_negative("faults.start_time", self.start_time)
        object.__setattr__(self, "burst_loss_periods", _periods(self.burst_loss_periods))


def _periods(value: Any) -> tuple[tuple[float, float], ...]:
    """``faults.burst_loss_periods`` as a tuple of (start, end) float pairs, validated."""
    name = "faults.burst_loss_periods"
    _check(isinstance(value, (tuple, list)), name, value, "must be a sequence of (start_s, end_s) pairs")
    out = []
    for p in value:
        ok = isinstance(p, (tuple, list)) and len(p) == 2 and all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) for t in p)
        _check(ok and 0 <= p[0] < p[1], name, value,
               f"period {p!r} must be a pair of finite numbers 0 <= start_s < end_s")
        out.append((float(p[0]), float(p[1])))
    return tuple(out)


#: values of ``RoboCupConfig.observation_frame``
OBSERVATION_FRAMES = ("field", "team", "robot")


@dataclass(frozen=True)
class RoboCupConfig:
    """The whole configuration of one match.

    Attributes:
        field: field geometry; a :class:`FieldConfig` or a preset name.
        team_size: robots per team: an int 1 to 7 (both teams), or a pair
            ``(n_blue, n_red)`` of ints 0 to 7 for unequal sides (either may be 0, not
            both). Index 0 of each team is its goalkeeper. Read the sizes through
            :attr:`team_sizes`.
        dt: control period in seconds (one ``env.step()``).
        substeps: physics substeps per control period.
        max_cycles: the episode is truncated after this many steps.
        sensor_mode: ``"camera"`` or ``"global_eye"``.
        observation_frame: ``"field"``, ``"team"`` or ``"robot"``: the frame of the raw
            observations and belief vectors (see :mod:`robocup_env.spaces`); ``Belief``
            objects and ``infos[agent]["camera"]`` stay in the field frame.
        camera_period: camera frames every this many control periods.
        comm: the team radio (:class:`CommConfig`).
        faults: injected faults (:class:`FaultsConfig`); agent names are checked against
            ``team_size``.
        scenario: name of a :data:`robocup_env.scenarios.SCENARIOS` entry ("" = the
            ordinary kick-off). :func:`make_config` (and so ``parallel_env``) applies
            its overrides under the caller's; the env draws its spawn at every reset.
    """

    field: FieldConfig = _dc_field(default_factory=FieldConfig)
    team_size: int | tuple[int, int] = 4
    dt: float = 0.1
    substeps: int = 5
    max_cycles: int = 6000
    sensor_mode: str = "camera"
    observation_frame: str = "field"
    camera_period: int = 1
    robot: RobotConfig = _dc_field(default_factory=RobotConfig)
    ball: BallConfig = _dc_field(default_factory=BallConfig)
    camera: CameraConfig = _dc_field(default_factory=CameraConfig)
    global_eye: GlobalEyeConfig = _dc_field(default_factory=GlobalEyeConfig)
    noise: NoiseConfig = _dc_field(default_factory=NoiseConfig)
    rules: RulesConfig = _dc_field(default_factory=RulesConfig)
    comm: CommConfig = _dc_field(default_factory=CommConfig)
    faults: FaultsConfig = _dc_field(default_factory=FaultsConfig)
    scenario: str = ""

    def __post_init__(self) -> None:
        if isinstance(self.field, str):
            object.__setattr__(self, "field", FieldConfig.preset(self.field))
        _check(isinstance(self.field, FieldConfig), "field", self.field,
               "must be a FieldConfig or a preset name")
        object.__setattr__(self, "team_size", _team_size(self.team_size))
        for name in ("substeps", "max_cycles", "camera_period"):
            v = getattr(self, name)
            _check(isinstance(v, int) and not isinstance(v, bool), name, v, "must be an integer")
        _check(self.substeps >= 1, "substeps", self.substeps, "must be >= 1")
        _check(self.max_cycles >= 1, "max_cycles", self.max_cycles, "must be >= 1")
        _check(self.camera_period >= 1, "camera_period", self.camera_period, "must be >= 1")
        _positive("dt", self.dt)
        _check(self.sensor_mode in ("camera", "global_eye"), "sensor_mode", self.sensor_mode,
               "must be 'camera' or 'global_eye'")
        _check(self.observation_frame in OBSERVATION_FRAMES, "observation_frame", self.observation_frame,
               "must be 'field', 'team' or 'robot'")
        for name, cls in (("robot", RobotConfig), ("ball", BallConfig), ("camera", CameraConfig),
                          ("global_eye", GlobalEyeConfig), ("noise", NoiseConfig),
                          ("rules", RulesConfig), ("comm", CommConfig), ("faults", FaultsConfig)):
            _check(isinstance(getattr(self, name), cls), name, getattr(self, name),
                   f"must be a {cls.__name__}")
        _check(self.field.goal_width / 2 + self.field.goal_post_diameter > self.ball.radius * 2,
               "field.goal_width", self.field.goal_width, "goal too narrow for the ball")
        agents = self.agent_names
        for name in ("biased_agent", "ghost_agent"):
            v = getattr(self.faults, name)
            _check(v == "" or v in agents, f"faults.{name}", v,
                   f"not an agent of a {self.team_sizes[0]} v {self.team_sizes[1]} match; "
                   f"expected '' or one of {agents}")
        _check(isinstance(self.scenario, str), "scenario", self.scenario, "must be a str")
        if self.scenario:
            from .scenarios import check_scenario
            check_scenario(self)

    @property
    def team_sizes(self) -> tuple[int, int]:
        """(n_blue, n_red) robots per team."""
        m = self.team_size
        return (m, m) if isinstance(m, int) else m

    @property
    def n_agents(self) -> int:
        """Robots on the field, both teams."""
        return sum(self.team_sizes)

    @property
    def agent_names(self) -> list[str]:
        """``possible_agents`` of the env: ``blue_0 .. blue_{n_blue-1}, red_0 .. red_{n_red-1}``."""
        nb, nr = self.team_sizes
        return [f"blue_{i}" for i in range(nb)] + [f"red_{i}" for i in range(nr)]

    @property
    def team_signs(self) -> np.ndarray:
        """(N,) +1 for every blue robot, -1 for every red one, in ``possible_agents`` order."""
        return np.repeat([1, -1], self.team_sizes)

    def camera_frame_at(self, time: float) -> bool:
        """Whether the camera takes a frame at ``time`` (s since reset): at reset and then
        every ``camera_period`` control periods. Between frames observations carry the
        header (time, odometry, head yaw) and empty slots."""
        return round(time / self.dt) % self.camera_period == 0

    @property
    def message_budget(self) -> int:
        """Messages per team for this match: ``comm.budget_per_game`` scaled by the match
        length ``max_cycles * dt`` over ``comm.game_duration``, rounded down (with a 1e-9
        guard against floating-point round-off), at least 1."""
        c = self.comm
        return max(1, int(c.budget_per_game * self.max_cycles * self.dt / c.game_duration + 1e-9))

    @property
    def substep_dt(self) -> float:
        return self.dt / self.substeps

    @property
    def max_robot_detections(self) -> int:
        return self.camera.max_robot_detections or self.n_agents + 2


def _team_size(value: Any) -> int | tuple[int, int]:
    """``team_size`` validated: an int 1..7, or a pair (n_blue, n_red) of ints 0..7, not
    both 0 (a list is taken as a pair)."""
    def is_int(v: Any) -> bool:
        return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

    if is_int(value):
        _check(1 <= value <= 7, "team_size", value, "must lie in 1..7")
        return int(value)
    _check(isinstance(value, (tuple, list)) and len(value) == 2 and all(is_int(v) for v in value),
           "team_size", value, "must be an integer or a pair (n_blue, n_red) of integers")
    _check(all(0 <= v <= 7 for v in value), "team_size", value, "each side must lie in 0..7")
    _check(sum(value) >= 1, "team_size", value, "at least one side needs a robot")
    nb, nr = int(value[0]), int(value[1])
    return nb if nb == nr else (nb, nr)  # equal sides are stored as one int


_SECTIONS = {
    "field": FieldConfig,
    "robot": RobotConfig,
    "ball": BallConfig,
    "camera": CameraConfig,
    "global_eye": GlobalEyeConfig,
    "noise": NoiseConfig,
    "rules": RulesConfig,
    "comm": CommConfig,
    "faults": FaultsConfig,
}


def _section_fields(cls: type) -> set[str]:
    return {f.name for f in fields(cls)}


def _route_overrides(overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Sort overrides into top-level fields and per-section field updates."""
    top = {f.name for f in fields(RoboCupConfig)} - set(_SECTIONS)
    flat_owner: dict[str, list[str]] = {}
    for sec, cls in _SECTIONS.items():
        for name in _section_fields(cls):
            flat_owner.setdefault(name, []).append(sec)

    top_kw: dict[str, Any] = {}
    sec_kw: dict[str, dict[str, Any]] = {}
    field_value: Any = None
    for key, value in overrides.items():
        if key == "field":
            field_value = value
            continue
        if key in top:
            top_kw[key] = value
        elif key in _SECTIONS:
            if isinstance(value, _SECTIONS[key]):
                top_kw[key] = value
            elif isinstance(value, Mapping):
                for k, v in value.items():
                    sec_kw.setdefault(key, {})[f"{k}"] = v
            else:
                raise ValueError(f"invalid config: {key}={value!r} (must be a {_SECTIONS[key].__name__} or a mapping)")
        elif "." in key:
            sec, name = key.split(".", 1)
            if sec not in _SECTIONS:
                raise ValueError(f"invalid config: unknown key {key!r}")
            sec_kw.setdefault(sec, {})[name] = value
        elif key in flat_owner:
            owners = flat_owner[key]
            if len(owners) > 1:
                raise ValueError(
                    f"invalid config: key {key!r} is ambiguous; write one of "
                    + ", ".join(f"'{o}.{key}'" for o in owners)
                )
            sec_kw.setdefault(owners[0], {})[key] = value
        else:
            raise ValueError(f"invalid config: unknown key {key!r}")

    if field_value is not None:
        if isinstance(field_value, str):
            top_kw["field"] = FieldConfig.preset(field_value)
        elif isinstance(field_value, FieldConfig):
            top_kw["field"] = field_value
        elif isinstance(field_value, Mapping):
            for k, v in field_value.items():
                if k == "preset":
                    top_kw["field"] = FieldConfig.preset(v)
                else:
                    sec_kw.setdefault("field", {})[k] = v
        else:
            raise ValueError(f"invalid config: field={field_value!r} (must be a preset name, FieldConfig or mapping)")

    return top_kw, sec_kw


def make_config(config: RoboCupConfig | Mapping[str, Any] | None = None, **overrides: Any) -> RoboCupConfig:
    """Build a :class:`RoboCupConfig` from a base and keyword overrides.

    Args:
        config: a base configuration, a nested mapping, or None for the defaults.
        **overrides: top-level fields (``team_size=5``), section fields either dotted
            (``"camera.fov"`` via ``**{"camera.fov": 1.0}``), nested (``camera={...}``) or,
            where the name is unambiguous, flat (``fov=1.0``, ``reward_mode="shaped"``).

    Raises:
        ValueError: on an unknown key or an invalid value.
    """
    if config is None:
        base = RoboCupConfig()
    elif isinstance(config, RoboCupConfig):
        base = config
    elif isinstance(config, Mapping):
        base = RoboCupConfig()
        overrides = {**dict(config), **overrides}
    else:
        raise TypeError(f"config must be a RoboCupConfig, a mapping or None, got {type(config).__name__}")

    if overrides.get("scenario"):
        from .scenarios import scenario_overrides
        overrides = {**scenario_overrides(overrides["scenario"]), **overrides}
    top_kw, sec_kw = _route_overrides(overrides)
    for sec, kw in sec_kw.items():
        cls = _SECTIONS[sec]
        known = _section_fields(cls)
        for k in kw:
            if k not in known:
                raise ValueError(f"invalid config: unknown key '{sec}.{k}'")
        current = top_kw.get(sec, getattr(base, sec))
        top_kw[sec] = replace(current, **kw)
    return replace(base, **top_kw)


def config_to_dict(config: RoboCupConfig) -> dict[str, Any]:
    """A plain nested dict of the configuration (JSON-serialisable)."""
    return dataclasses.asdict(config)
