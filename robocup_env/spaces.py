"""The flat observation layout: fixed slots with a "seen" flag, and its decoder.

Every observation is ``header + slots``; each slot holds :data:`SLOT_WIDTH` floats.

Header (5 floats): ``time`` (s), ``odom_dx``, ``odom_dy`` (m, robot frame),
``odom_dtheta`` (rad), ``head_yaw`` (rad).

Camera mode, sections ``ball`` (``camera.max_ball_detections`` slots), ``robot``
(``2 * team_size + 2`` slots by default) and ``landmark`` (one slot per field landmark by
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
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from .config import RoboCupConfig
from .field import LANDMARK_TYPES, Field
from .types import CameraFrame, Detection

__all__ = ["ObservationLayout", "HEADER", "CAMERA_SLOT_FIELDS", "GLOBAL_SLOT_FIELDS", "SLOT_WIDTH"]

HEADER = ("time", "odom_dx", "odom_dy", "odom_dtheta", "head_yaw")
CAMERA_SLOT_FIELDS = ("seen", "range", "bearing", "var_range", "var_bearing", "team", "ident", "type")
GLOBAL_SLOT_FIELDS = ("seen", "x", "y", "theta", "var_x", "var_y", "var_theta", "ident")
SLOT_WIDTH = 8
_KINDS = ("ball", "robot", "landmark")

#: bounds of every slot field (camera mode); the sensor produces values inside them by construction
_CAMERA_BOUNDS = [(0, 1), (0, np.inf), (-math.pi, math.pi), (0, np.inf), (0, np.inf), (-1, 1), (0, 64), (0, 8)]


class ObservationLayout:
    """Offsets, bounds and decoding of the flat observation of one configuration.

    Args:
        config: the match configuration.
        field: its field geometry.
        agents: ``possible_agents`` in order.
    """

    def __init__(self, config: RoboCupConfig, field: Field, agents: list[str]) -> None:
        self.config = config
        self.field = field
        self.agents = list(agents)
        self.mode = config.sensor_mode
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

        fc = config.field
        span = 2 * math.hypot(fc.carpet_half_length, fc.carpet_half_width)
        t_max = np.inf  # independent of max_cycles, which PettingZoo's tests change
        head_low = [0.0, -span, -span, -2 * math.pi, -math.pi]
        head_high = [t_max, span, span, 2 * math.pi, math.pi]
        if self.mode == "camera":
            bounds = _CAMERA_BOUNDS
        else:
            bounds = [(0, 1), (-np.inf, np.inf), (-np.inf, np.inf), (-math.pi, math.pi), (0, np.inf), (0, np.inf), (0, np.inf), (0, 64)]
        slot_low = np.array([b[0] for b in bounds], dtype=np.float64)
        slot_high = np.array([b[1] for b in bounds], dtype=np.float64)
        self.low = np.concatenate([head_low, np.tile(slot_low, self.n_slots)])
        self.high = np.concatenate([head_high, np.tile(slot_high, self.n_slots)])

    # ------------------------------------------------------------------ space
    def space(self) -> spaces.Box:
        """A new ``Box(float32)`` for one agent's observation."""
        return spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32), dtype=np.float32)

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

    # ------------------------------------------------------------------ decoding
    def decode(self, obs: np.ndarray, agent: str) -> CameraFrame:
        """Turn one agent's flat observation back into a :class:`CameraFrame`.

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
        head = obs[: len(HEADER)].astype(np.float64)
        return CameraFrame(
            agent, float(head[0]), head[1:4].copy(), float(head[4]),
            detections=self.detections(obs, agent),
        )

    def detections(self, obs: np.ndarray, agent: str) -> tuple[Detection, ...]:
        """The detections encoded in one observation (see :meth:`decode`)."""
        if self.mode == "camera":
            return self._decode_camera(obs, agent)
        return self._decode_global(obs)

    def _decode_camera(self, obs: np.ndarray, agent: str) -> tuple[Detection, ...]:
        own = agent.split("_")[0]
        other = "red" if own == "blue" else "blue"
        out: list[Detection] = []
        for kind in _KINDS:
            sl = self.slots(obs, kind)
            for row in sl[sl[:, 0] > 0.5].astype(np.float64):
                cov = np.array([[row[3], 0.0], [0.0, row[4]]])
                team = own if row[5] > 0.5 else other if row[5] < -0.5 else None
                ident = int(round(row[6])) - 1
                if kind == "robot":
                    out.append(Detection("robot", float(row[1]), float(row[2]), cov, team=team,
                                         agent=self.agents[ident] if ident >= 0 else None))
                elif kind == "landmark":
                    out.append(Detection("landmark", float(row[1]), float(row[2]), cov,
                                         landmark_id=ident if ident >= 0 else None,
                                         landmark_type=LANDMARK_TYPES[int(round(row[7])) - 1]))
                else:
                    out.append(Detection("ball", float(row[1]), float(row[2]), cov))
        return tuple(out)

    def _decode_global(self, obs: np.ndarray) -> tuple[Detection, ...]:
        out: list[Detection] = []
        nan = float("nan")
        b = self.slots(obs, "ball")[0].astype(np.float64)
        if b[0] > 0.5:
            out.append(Detection("ball", nan, nan, np.diag(b[4:6]), frame="field", position=b[1:3].copy()))
        for row in self.slots(obs, "robot").astype(np.float64):
            if row[0] > 0.5:
                name = self.agents[int(round(row[7])) - 1]
                out.append(Detection("robot", nan, nan, np.diag(row[4:7]), team=name.split("_")[0],
                                     agent=name, frame="field", position=row[1:4].copy()))
        return tuple(out)
