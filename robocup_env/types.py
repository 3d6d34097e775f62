"""Value types of the sensing pipeline: :class:`Detection` and :class:`CameraFrame`.

Conventions: robot-relative measurements are range (m) and bearing (rad,
counter-clockwise from the robot's heading, in (-pi, pi]). Field-frame measurements
(the ``global_eye`` sensor) carry ``position`` instead, with ``range`` and ``bearing``
set to NaN.
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import numpy as np

__all__ = ["Detection", "CameraFrame"]


class Detection(NamedTuple):
    """One percept.

    Attributes:
        kind: ``"ball"``, ``"robot"`` or ``"landmark"``.
        range: metres from the robot (NaN for field-frame detections).
        bearing: radians from the robot's heading (NaN for field-frame detections).
        cov: (2, 2) covariance of (range, bearing) in m^2, m rad, rad^2; for field-frame
            detections the covariance of ``position`` ((2, 2) ball, (3, 3) robot).
        team: ``"blue"``/``"red"`` for a robot whose jersey colour was seen, else None.
        landmark_id: index into ``Field.landmarks`` when the camera could tell, else None.
        landmark_type: the landmark's type (see ``LANDMARK_TYPES``), None for others.
        agent: the robot's agent name in ``robot_identity="full"`` mode (and for every
            robot in ``global_eye`` mode), else None.
        frame: ``"robot"`` (range/bearing) or ``"field"`` (``position``).
        position: field-frame (x, y) of a ball or (x, y, theta) of a robot in ``"field"``
            frame, else None.
    """

    kind: str
    range: float
    bearing: float
    cov: np.ndarray
    team: Optional[str] = None
    landmark_id: Optional[int] = None
    landmark_type: Optional[str] = None
    agent: Optional[str] = None
    frame: str = "robot"
    position: Optional[np.ndarray] = None

    def __eq__(self, other: object) -> bool:
        """Equal when every field is: arrays and floats by value with NaN equal to NaN
        (field-frame detections carry NaN ``range``/``bearing``), the rest with ``==``."""
        if not isinstance(other, Detection):
            return NotImplemented
        return all(_same(a, b) for a, b in zip(self, other))

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # holds arrays: compared by value, not hashable


class CameraFrame:
    """What one robot sensed during one control period.

    Attributes:
        agent: the observing robot.
        time: seconds since reset at which the frame was taken.
        odometry: (3,) measured dx, dy (m), dtheta (rad) since the last step, robot frame
            at the start of the step.
        head_yaw: head yaw (rad, relative to the body) when the frame was taken.
        detections: tuple of :class:`Detection`, balls first, then robots, then landmarks,
            each group by increasing range (field-frame: balls, then robots in agent order).
    """

    __slots__ = ("agent", "time", "odometry", "head_yaw", "_detections", "_build")

    def __init__(
        self,
        agent: str,
        time: float,
        odometry: np.ndarray,
        head_yaw: float,
        detections: tuple[Detection, ...] | None = None,
        build: Callable[[], tuple[Detection, ...]] | None = None,
    ) -> None:
        if detections is None and build is None:
            detections = ()
        self.agent = agent
        self.time = float(time)
        self.odometry = odometry
        self.head_yaw = float(head_yaw)
        self._detections = detections
        self._build = build

    @classmethod
    def deferred(cls, agent: str, time: float, odometry: np.ndarray, head_yaw: float,
                 build: Callable[[], tuple[Detection, ...]]) -> "CameraFrame":
        """The frame ``CameraFrame(agent, time, odometry, head_yaw, build=build)`` with
        ``time`` and ``head_yaw`` already floats: the env's constructor, every step, without
        the conversions of ``__init__``."""
        frame = object.__new__(cls)
        frame.agent, frame.time, frame.odometry, frame.head_yaw = agent, time, odometry, head_yaw
        frame._detections, frame._build = None, build
        return frame

    @property
    def detections(self) -> tuple[Detection, ...]:
        """The detections (built from the sensor's arrays on first access)."""
        if self._detections is None:
            self._detections = self._build()
            self._build = None
        return self._detections

    def of_kind(self, kind: str) -> tuple[Detection, ...]:
        """The detections of one kind (``"ball"``, ``"robot"`` or ``"landmark"``)."""
        return tuple(d for d in self.detections if d.kind == kind)

    def __eq__(self, other: object) -> bool:
        """Equal when agent, time, odometry, head yaw and every detection are (by value,
        NaN equal to NaN), so two runs with one seed give equal frames."""
        if not isinstance(other, CameraFrame):
            return NotImplemented
        if self is other:
            return True
        return (self.agent == other.agent and _same(self.time, other.time) and _same(self.head_yaw, other.head_yaw)
                and _same(self.odometry, other.odometry) and self.detections == other.detections)

    __hash__ = None  # mutable (lazily built) and holds arrays: not hashable

    def __repr__(self) -> str:
        return (f"CameraFrame(agent={self.agent!r}, time={self.time:.2f}, "
                f"head_yaw={self.head_yaw:.3f}, detections={len(self.detections)})")

    def __reduce__(self):
        return (CameraFrame, (self.agent, self.time, self.odometry, self.head_yaw, self.detections))


def _same(a, b) -> bool:
    """Value equality of two fields: None only equals None, strings compare with ``==``,
    numbers and arrays with ``np.array_equal`` (shape and values, NaN equal to NaN)."""
    if a is None or b is None:
        return a is b
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind in "fc" and b.dtype.kind in "fc":
        return bool(np.array_equal(a, b, equal_nan=True))
    return bool(np.array_equal(a, b))
