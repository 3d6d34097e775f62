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

    def __repr__(self) -> str:
        return (f"CameraFrame(agent={self.agent!r}, time={self.time:.2f}, "
                f"head_yaw={self.head_yaw:.3f}, detections={len(self.detections)})")

    def __reduce__(self):
        return (CameraFrame, (self.agent, self.time, self.odometry, self.head_yaw, self.detections))
