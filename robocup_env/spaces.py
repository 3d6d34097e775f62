"""The flat observation layout: fixed slots with a "seen" flag, its bounds, frames and decoder.

Every observation is ``header + slots``; each slot holds :data:`SLOT_WIDTH` floats, its
columns named by :class:`CameraSlot` and :class:`GlobalSlot` (``slots[..., CameraSlot.RANGE]``).

Header (5 floats): ``time`` (s), ``odom_dx``, ``odom_dy`` (m, robot frame),
``odom_dtheta`` (rad), ``head_yaw`` (rad).

Camera mode, sections ``ball`` (``camera.max_ball_detections`` slots), ``robot``
(``n_agents + 2`` slots by default) and ``landmark`` (one slot per field landmark by
default), each filled with that kind's detections by increasing range, unused slots zero.
Slot fields:

=====  ============  ===============================================================
index  name          meaning
=====  ============  ===============================================================
0      seen          1 if the slot holds a detection, else 0 (all other fields 0)
1      range         metres
2      bearing       radians from the robot heading, (-pi, pi]
3      var_range     m^2
4      var_bearing   rad^2
5      team          +1 teammate, -1 opponent, 0 unknown (robots only)
6      ident         robots: agent index + 1 in ``robot_identity="full"`` mode;
                     landmarks: landmark id + 1 in ``landmark_identity="id"`` mode; else 0
7      type          landmarks: index in ``LANDMARK_TYPES`` + 1; else 0
=====  ============  ===============================================================

``global_eye`` mode, sections ``ball`` (1 slot) and ``robot`` (one slot per agent in
``possible_agents`` order, the observer's own included). Slot fields: ``seen, x, y,
theta, var_x, var_y, var_theta, ident`` (field frame; ``ident`` = agent index + 1;
``theta``/``var_theta`` are 0 for the ball).

Bounds (every one finite; the env clips its observations to them, which the sensor
models respect by construction except in the far tails noted here): ``time`` in
``[0, max_cycles * dt]``; odometry translation within ``10 m/s * dt`` per axis (40 times
the walking speed), rotation within 2 pi; head yaw within ``camera.max_head_yaw``. Camera slots: range in
``[0, R]`` with ``R`` the carpet's diagonal (or the largest camera range if larger: a
noisy range beyond it is reported as ``R``), ``var_range`` up to the noise model at
``R``, ``var_bearing`` up to the larger bearing variance, ``ident`` up to the larger of
the agent and landmark counts, ``type`` up to ``len(LANDMARK_TYPES)``. ``global_eye``
slots: positions on the carpet (a noisy measurement past its edge is reported on the
edge), variances up to the configured ones. A bound whose value would be 0 (a noise-free
sensor) is 1 instead, so that no interval is empty.

Observation frames (``config.observation_frame``): ``"field"`` is the layout above.
``"team"`` and ``"robot"`` express every field-frame quantity so that the observer's own
team attacks +x: a red robot's ``global_eye`` positions are rotated by pi (x, y negated,
theta + pi) and its landmark ids are those of the landmarks at the rotated positions (its
opponent's goal posts carry the ids blue sees on red's goal). Robot identities are
relative in both frames: ``global_eye`` robot slots and ``ident`` of named robots follow
the observer's team first (its own team in index order, then the other), so a red robot
sees red_0 in the first slot. The camera's ranges, bearings and odometry are robot-relative
already and do not change, so ``"robot"`` raw observations are the ``"team"`` ones (the
``global_eye`` sensor has no ego-centric form without an estimate of the robot's own pose;
the ego-centric view is the belief vector's, see :class:`estimators.BeliefLayout`).
:meth:`ObservationLayout.decode` undoes the frame, so it returns the field-frame
:class:`CameraFrame` that ``infos[agent]["camera"]`` holds in every frame.
"""

from __future__ import annotations

import enum
import math

import numpy as np
from gymnasium import spaces

from .config import RoboCupConfig
from .field import LANDMARK_TYPES, Field
from .geometry import wrap_angle
from .types import CameraFrame, Detection

__all__ = ["ObservationLayout", "HEADER", "CameraSlot", "GlobalSlot", "CAMERA_SLOT_FIELDS", "GLOBAL_SLOT_FIELDS",
           "SLOT_WIDTH", "mirrored_landmarks"]

HEADER = ("time", "odom_dx", "odom_dy", "odom_dtheta", "head_yaw")


class CameraSlot(enum.IntEnum):
    """Column of each field in a camera-mode slot (the table in the module docstring):
    ``slots[..., CameraSlot.RANGE]``."""

    SEEN = 0
    RANGE = 1
    BEARING = 2
    VAR_RANGE = 3
    VAR_BEARING = 4
    TEAM = 5
    IDENT = 6
    TYPE = 7


class GlobalSlot(enum.IntEnum):
    """Column of each field in a ``global_eye`` slot (field frame)."""

    SEEN = 0
    X = 1
    Y = 2
    THETA = 3
    VAR_X = 4
    VAR_Y = 5
    VAR_THETA = 6
    IDENT = 7


CAMERA_SLOT_FIELDS = tuple(c.name.lower() for c in CameraSlot)
GLOBAL_SLOT_FIELDS = tuple(c.name.lower() for c in GlobalSlot)
SLOT_WIDTH = len(CameraSlot)  #: floats per slot (both modes)
_KINDS = ("ball", "robot", "landmark")
#: fastest a robot could be displaced (m/s): bound of the odometry translation per step
_MAX_DISPLACEMENT_SPEED = 10.0


def mirrored_landmarks(field: Field) -> np.ndarray:
    """(L,) the id of the landmark at each landmark's position rotated by pi about the
    centre spot (the field is point-symmetric, so this is a permutation, its own inverse).

    Raises:
        ValueError: if some landmark has no counterpart of the same type.
    """
    xy, types = field.landmark_xy, field.landmark_type_codes
    d = np.hypot(*(xy[:, None, :] + xy[None, :, :]).transpose(2, 0, 1))
    mirror = np.argmin(d, axis=1)
    bad = (d[np.arange(len(xy)), mirror] > 1e-9) | (types[mirror] != types)
    if bad.any():
        raise ValueError(f"field {field.config.name!r} is not point-symmetric: landmark {int(np.flatnonzero(bad)[0])} "
                         f"has no counterpart at its rotated position")
    return mirror


def _nonzero(v: float) -> float:
    """A bound's upper end: ``v``, or 1 where it would be 0 (an empty interval)."""
    return float(v) if v > 0 else 1.0


class ObservationLayout:
    """Offsets, bounds, frames and decoding of the flat observation of one configuration.

    Args:
        config: the match configuration (``observation_frame`` selects the frame).
        field: its field geometry.
        agents: ``possible_agents`` in order.
    """

    def __init__(self, config: RoboCupConfig, field: Field, agents: list[str]) -> None:
        self.config = config
        self.field = field
        self.agents = list(agents)
        self.mode = config.sensor_mode
        self.frame = config.observation_frame
        n = len(agents)
        if self.mode == "camera":
            self.slot_fields = CAMERA_SLOT_FIELDS
            counts = {
                "ball": config.camera.max_ball_detections,
                "robot": config.max_robot_detections,
                "landmark": config.camera.max_landmark_detections or field.n_landmarks,
            }
        else:
            self.slot_fields = GLOBAL_SLOT_FIELDS
            counts = {"ball": 1, "robot": n}
        self.section_slots: dict[str, int] = counts
        self.section_start: dict[str, int] = {}
        start = 0
        for name, count in counts.items():
            self.section_start[name] = start
            start += count
        self.n_slots = start
        self.size = len(HEADER) + SLOT_WIDTH * self.n_slots
        self.low, self.high = self._bounds(config, field, n)
        self._frame_tables(field)
        self._spaces: list[spaces.Box] = []  # every space made, for set_time_limit

    def _bounds(self, config: RoboCupConfig, field: Field, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(size,) float64 lower and upper bounds (see the module docstring)."""
        from .camera import range_sigma  # the camera module imports this one
        fc, cam, ge = config.field, config.camera, config.global_eye
        odo = _MAX_DISPLACEMENT_SPEED * config.dt
        head = cam.max_head_yaw  # every head mode keeps the yaw within it
        head_low = [0.0, -odo, -odo, -2 * math.pi, -head]
        head_high = [config.max_cycles * config.dt, odo, odo, 2 * math.pi, head]
        if self.mode == "camera":
            self.max_range = max(2 * math.hypot(fc.carpet_half_length, fc.carpet_half_width),
                                 cam.ball_range, cam.robot_range, cam.landmark_range)
            var_r = float(range_sigma(self.max_range, cam.height, cam.radial_angle_sigma)) ** 2
            var_b = max(cam.bearing_sigma_walking, cam.bearing_sigma_standing) ** 2
            C = CameraSlot
            bounds = {C.SEEN: (0, 1), C.RANGE: (0, self.max_range), C.BEARING: (-math.pi, math.pi),
                      C.VAR_RANGE: (0, _nonzero(var_r)), C.VAR_BEARING: (0, _nonzero(var_b)), C.TEAM: (-1, 1),
                      C.IDENT: (0, max(n, field.n_landmarks)), C.TYPE: (0, len(LANDMARK_TYPES))}
        else:
            G = GlobalSlot
            hl, hw = fc.carpet_half_length, fc.carpet_half_width
            var_p, var_t = _nonzero(ge.position_sigma ** 2), _nonzero(ge.heading_sigma ** 2)
            bounds = {G.SEEN: (0, 1), G.X: (-hl, hl), G.Y: (-hw, hw), G.THETA: (-math.pi, math.pi), G.VAR_X: (0, var_p),
                      G.VAR_Y: (0, var_p), G.VAR_THETA: (0, var_t), G.IDENT: (0, n)}
        slot_low = np.array([bounds[c][0] for c in sorted(bounds)], dtype=np.float64)
        slot_high = np.array([bounds[c][1] for c in sorted(bounds)], dtype=np.float64)
        return (np.concatenate([head_low, np.tile(slot_low, self.n_slots)]),
                np.concatenate([head_high, np.tile(slot_high, self.n_slots)]))

    def _frame_tables(self, field: Field) -> None:
        """Per-observer tables of the team and robot frames (identity tables in "field")."""
        n = len(self.agents)
        teams = [a.split("_")[0] for a in self.agents]
        relative = self.frame != "field"
        #: (N,) whether each observer's field-frame quantities are rotated by pi
        self.flipped = np.array([relative and t == "red" for t in teams])
        #: (N, N) agent indices in the order observer i lists robots (own team first when relative)
        self.order = np.tile(np.arange(n), (n, 1))
        if relative:
            for i, t in enumerate(teams):
                self.order[i] = [j for j in range(n) if teams[j] == t] + [j for j in range(n) if teams[j] != t]
        #: (N, N) position of agent j in observer i's order (the inverse permutation)
        self.rank = np.argsort(self.order, axis=1)
        self._all = np.arange(n)  # the observers of a whole (N, size) observation
        self.landmark_mirror = mirrored_landmarks(field) if self.mode == "camera" else np.zeros(0, dtype=int)

    def set_time_limit(self, seconds: float) -> None:
        """Set the upper bound of ``time`` (``max_cycles * dt``, when ``max_cycles`` changes)
        in the layout and every space it made, in place (a space keeps its identity)."""
        self.high[0] = seconds
        for sp in self._spaces:
            sp.high[0] = np.float32(seconds)

    # ------------------------------------------------------------------ space
    def space(self) -> spaces.Box:
        """A new ``Box(float32)`` for one agent's observation."""
        sp = spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32), dtype=np.float32)
        self._spaces.append(sp)
        return sp

    def slot_range(self, section: str) -> slice:
        """Slot indices of one section among all slots (every section's slots follow the header)."""
        a = self.section_start[section]
        return slice(a, a + self.section_slots[section])

    def slots(self, obs: np.ndarray, section: str) -> np.ndarray:
        """View of one section's slots, shape (..., n_slots, SLOT_WIDTH)."""
        r = self.slot_range(section)
        h = len(HEADER)
        return obs[..., h + r.start * SLOT_WIDTH: h + r.stop * SLOT_WIDTH].reshape(*obs.shape[:-1], r.stop - r.start,
                                                                                   SLOT_WIDTH)

    def describe(self) -> list[tuple[int, int, str, str]]:
        """(start index, length, section, fields) rows documenting the layout."""
        rows = [(0, len(HEADER), "header", ", ".join(HEADER))]
        for name, count in self.section_slots.items():
            start = len(HEADER) + SLOT_WIDTH * self.section_start[name]
            rows.append((start, SLOT_WIDTH * count, f"{name} x {count}", ", ".join(self.slot_fields)))
        return rows

    # ------------------------------------------------------------------ frames
    def to_frame(self, rows: np.ndarray, observers=None) -> np.ndarray:
        """Field-frame observation rows expressed in ``observation_frame`` (a new array).

        Args:
            rows: (k, size) field-frame observations.
            observers: (k,) agent index of each row's observer (default: all agents in
                ``possible_agents`` order, k = N).
        """
        return self._convert(rows, observers, forward=True)

    def to_field(self, rows: np.ndarray, observers=None) -> np.ndarray:
        """The inverse of :meth:`to_frame`: observations in ``observation_frame`` (k, size)
        back in the field frame (a new float64 array)."""
        return self._convert(rows, observers, forward=False)

    def _convert(self, rows: np.ndarray, observers, forward: bool) -> np.ndarray:
        out = np.array(rows, dtype=np.float64)
        if self.frame == "field":
            return out
        idx = self._all if observers is None else np.ascontiguousarray(observers, dtype=np.int64)
        self._check_rows(out, idx)
        if self.mode == "camera":  # robot identities (agent index <-> order position), mirrored landmark ids
            from .kernels import camera_frame_idents  # (kernels imports this module's constants)
            h = len(HEADER)
            camera_frame_idents(out, idx, self.flipped, self.rank if forward else self.order, self.landmark_mirror,
                                h + SLOT_WIDTH * self.section_start["robot"], self.section_slots["robot"],
                                h + SLOT_WIDTH * self.section_start["landmark"], self.section_slots["landmark"], SLOT_WIDTH)
            return out
        G, xy = GlobalSlot, slice(GlobalSlot.X, GlobalSlot.Y + 1)
        flip = self.flipped[idx]
        sign = np.where(flip, -1.0, 1.0)[:, None]
        b = self.slots(out, "ball")[:, 0]
        b[:, xy] *= sign
        r = self.slots(out, "robot")
        order = self.order[idx]  # (k, N): frame slot p holds agent order[p]
        rows_k = np.arange(len(idx))[:, None]
        if forward:
            r[:] = r[rows_k, order]
        seen = r[..., G.SEEN] > 0.5
        r[..., xy] *= sign[..., None]
        turned = wrap_angle(r[..., G.THETA] + (np.pi if forward else -np.pi))
        r[..., G.THETA] = np.where(flip[:, None] & seen, turned, r[..., G.THETA])
        r[..., G.IDENT] = np.where(seen, (np.arange(len(self.agents)) if forward else order) + 1.0, 0.0)
        if not forward:
            r[rows_k, order] = r.copy()
        out += 0.0  # no negative zeros in unused slots
        return out

    def _check_rows(self, rows: np.ndarray, observers: np.ndarray) -> None:
        """Raise ``ValueError`` unless ``rows`` is (k, size) with one observer agent index
        in [0, N) per row (the kernel of :meth:`to_frame` indexes with them unchecked)."""
        n = len(self.agents)
        if rows.ndim != 2 or rows.shape[1] != self.size:
            raise ValueError(f"observation rows have shape {rows.shape}, expected (k, {self.size})")
        if observers.shape != (rows.shape[0],):
            raise ValueError(f"observers have shape {observers.shape}, expected one agent index per row "
                             f"({rows.shape[0]},)")
        if observers.size and (observers.min() < 0 or observers.max() >= n):
            raise ValueError(f"observers {observers.tolist()} are not agent indices in [0, {n})")

    # ------------------------------------------------------------------ decoding
    def decode(self, obs: np.ndarray, agent: str) -> CameraFrame:
        """Turn one agent's flat observation (in ``observation_frame``) back into the
        field-frame :class:`CameraFrame` that ``infos[agent]["camera"]`` holds.

        Args:
            obs: (size,) observation of ``agent``.
            agent: the observing agent (needed to turn "teammate"/"opponent" into colours).

        Raises:
            ValueError: if the shape is wrong or the agent unknown.
        """
        obs = np.asarray(obs)
        if obs.shape != (self.size,):
            raise ValueError(f"observation of {agent!r} has shape {obs.shape}, expected ({self.size},)")
        if agent not in self.agents:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.agents}")
        row = self.to_field(obs[None], [self.agents.index(agent)])[0]
        head = row[: len(HEADER)]
        return CameraFrame(
            agent, float(head[0]), head[1:4].copy(), float(head[4]),
            detections=self.detections(row, agent),
        )

    def detections(self, obs: np.ndarray, agent: str) -> tuple[Detection, ...]:
        """The detections encoded in one field-frame observation row (the env's own,
        before :meth:`to_frame`; see :meth:`decode` for observations in any frame)."""
        if self.mode == "camera":
            return self._decode_camera(obs, agent)
        return self._decode_global(obs)

    def _decode_camera(self, obs: np.ndarray, agent: str) -> tuple[Detection, ...]:
        own = agent.split("_")[0]
        other = "red" if own == "blue" else "blue"
        C = CameraSlot
        out: list[Detection] = []
        for kind in _KINDS:
            sl = self.slots(obs, kind)
            for row in sl[sl[:, C.SEEN] > 0.5].astype(np.float64):
                cov = np.array([[row[C.VAR_RANGE], 0.0], [0.0, row[C.VAR_BEARING]]])
                team = own if row[C.TEAM] > 0.5 else other if row[C.TEAM] < -0.5 else None
                ident = int(round(row[C.IDENT])) - 1
                z = float(row[C.RANGE]), float(row[C.BEARING])
                if kind == "robot":
                    out.append(Detection("robot", *z, cov, team=team, agent=self.agents[ident] if ident >= 0 else None))
                elif kind == "landmark":
                    out.append(Detection("landmark", *z, cov, landmark_id=ident if ident >= 0 else None,
                                         landmark_type=LANDMARK_TYPES[int(round(row[C.TYPE])) - 1]))
                else:
                    out.append(Detection("ball", *z, cov))
        return tuple(out)

    def _decode_global(self, obs: np.ndarray) -> tuple[Detection, ...]:
        G = GlobalSlot
        xy, pose = slice(G.X, G.Y + 1), slice(G.X, G.THETA + 1)
        out: list[Detection] = []
        nan = float("nan")
        b = self.slots(obs, "ball")[0].astype(np.float64)
        if b[G.SEEN] > 0.5:
            out.append(Detection("ball", nan, nan, np.diag(b[G.VAR_X:G.VAR_Y + 1]), frame="field", position=b[xy].copy()))
        for row in self.slots(obs, "robot").astype(np.float64):
            if row[G.SEEN] > 0.5:
                name = self.agents[int(round(row[G.IDENT])) - 1]
                out.append(Detection("robot", nan, nan, np.diag(row[G.VAR_X:G.VAR_THETA + 1]), team=name.split("_")[0],
                                     agent=name, frame="field", position=row[pose].copy()))
        return tuple(out)
