"""Field geometry and the landmark map, derived from a :class:`FieldConfig`.

Field frame: origin at the centre spot, +x towards the red goal (blue attacks +x), +y
to blue's left, angles counter-clockwise from +x in (-pi, pi]. All lengths in metres.

Landmarks are the features a Nao detects for self-localisation: goal posts, penalty
marks, the centre spot and the L, T and X line crossings. Each has a unique id (its
index in :attr:`Field.landmarks`) and a type.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import FieldConfig

__all__ = ["Field", "Landmark", "LANDMARK_TYPES"]

#: landmark types, in the order of their integer codes in observations
LANDMARK_TYPES = ("goalpost", "penalty_mark", "center_spot", "L", "T", "X")


@dataclass(frozen=True)
class Landmark:
    """A point feature of the field.

    Attributes:
        id: unique index in the field's landmark list.
        type: one of :data:`LANDMARK_TYPES`.
        x, y: field-frame position, metres.
    """

    id: int
    type: str
    x: float
    y: float


class Field:
    """Derived geometry of one field: lines, goals and landmarks.

    Args:
        config: the field dimensions.
    """

    def __init__(self, config: FieldConfig) -> None:
        self.config = config
        c = config
        hl, hw = c.half_length, c.half_width
        pts: list[tuple[str, float, float]] = []
        gy = c.goal_width / 2
        for sx in (1, -1):
            for sy in (1, -1):
                pts.append(("goalpost", sx * hl, sy * gy))
        for sx in (1, -1):
            pts.append(("penalty_mark", sx * (hl - c.penalty_mark_distance), 0.0))
        pts.append(("center_spot", 0.0, 0.0))
        # L crossings: field corners, penalty-area (and goal-area) front corners
        for sx in (1, -1):
            for sy in (1, -1):
                pts.append(("L", sx * hl, sy * hw))
        for sx in (1, -1):
            for sy in (1, -1):
                pts.append(("L", sx * (hl - c.penalty_area_depth), sy * c.penalty_area_width / 2))
        if c.has_goal_area:
            for sx in (1, -1):
                for sy in (1, -1):
                    pts.append(("L", sx * (hl - c.goal_area_depth), sy * c.goal_area_width / 2))
        # T crossings: halfway line on the touch lines, area lines on the goal lines
        for sy in (1, -1):
            pts.append(("T", 0.0, sy * hw))
        for sx in (1, -1):
            for sy in (1, -1):
                pts.append(("T", sx * hl, sy * c.penalty_area_width / 2))
        if c.has_goal_area:
            for sx in (1, -1):
                for sy in (1, -1):
                    pts.append(("T", sx * hl, sy * c.goal_area_width / 2))
        # X crossings: centre circle and halfway line
        for sy in (1, -1):
            pts.append(("X", 0.0, sy * c.center_circle_radius))
        self.landmarks: tuple[Landmark, ...] = tuple(
            Landmark(i, t, float(x), float(y)) for i, (t, x, y) in enumerate(pts)
        )
        #: (L, 2) landmark positions, metres, field frame
        self.landmark_xy = np.array([[lm.x, lm.y] for lm in self.landmarks], dtype=np.float64)
        #: (L,) integer type codes (index into LANDMARK_TYPES)
        self.landmark_type_codes = np.array(
            [LANDMARK_TYPES.index(lm.type) for lm in self.landmarks], dtype=np.int64
        )
        #: (4, 2) goal post centres: red goal (+x) left/right, blue goal (-x) left/right
        self.goal_posts = self.landmark_xy[:4].copy()

    @property
    def n_landmarks(self) -> int:
        return len(self.landmarks)

    def line_segments(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Straight field lines as ((x0, y0), (x1, y1)) pairs (centre circle excluded)."""
        c = self.config
        hl, hw = c.half_length, c.half_width
        segs = [
            ((-hl, -hw), (hl, -hw)), ((hl, -hw), (hl, hw)), ((hl, hw), (-hl, hw)),
            ((-hl, hw), (-hl, -hw)), ((0.0, -hw), (0.0, hw)),
        ]
        areas = [(c.penalty_area_depth, c.penalty_area_width)]
        if c.has_goal_area:
            areas.append((c.goal_area_depth, c.goal_area_width))
        for depth, width in areas:
            for sx in (1, -1):
                x0, x1, y = sx * hl, sx * (hl - depth), width / 2
                segs += [((x0, y), (x1, y)), ((x1, y), (x1, -y)), ((x1, -y), (x0, -y))]
        return segs

    def on_carpet(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies on the carpet at least ``margin`` from its edge."""
        c = self.config
        return abs(x) <= c.carpet_half_length - margin and abs(y) <= c.carpet_half_width - margin
