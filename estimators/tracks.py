"""Tracks of other robots seen by one robot.

Robots are seen anonymously by default (team colour only), so each robot keeps tracks:
position (x, y) with a random-walk motion model (standard deviation ``walk_speed * dt``
per step), detections moved into the field frame with the observer's pose uncertainty,
gated association by Hungarian assignment on Mahalanobis cost (team colours must
match), M-of-N confirmation and deletion after ``max_misses`` consecutive frames in
which the track lay inside the camera cone and range but was not detected (the robot
should have been seen), or after ``max_age`` seconds unseen.

With ``robot_identity="full"`` (or field-frame ``global_eye`` measurements with identity)
each detection names its robot, so there is one filter per robot, as in the source study.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from robocup_env.geometry import wrap_angle

__all__ = ["Track", "RobotTracker", "TrackerParams", "assign_identities"]


@dataclass(frozen=True)
class TrackerParams:
    """Tuning of :class:`RobotTracker` (SI units)."""

    walk_speed: float = 0.3
    gate: float = 13.8
    confirm_hits: int = 3
    confirm_window: int = 5
    max_misses: int = 5
    max_age: float = 6.0
    max_sigma: float = 4.0


@dataclass
class Track:
    """One tracked robot: mean (2,), cov (2, 2), team (+1 own, -1 other, 0 unknown)."""

    mean: np.ndarray
    cov: np.ndarray
    team: int
    ident: int = -1
    age: float = 0.0
    hits: list = field(default_factory=list)
    misses: int = 0
    confirmed: bool = False


def assign_identities(previous: dict[str, np.ndarray], candidates: list[np.ndarray], max_distance: float = 1.5
                      ) -> dict[str, int]:
    """Match named last positions to candidate positions (Hungarian on distance).

    Returns name -> candidate index for pairs closer than ``max_distance``.
    """
    names = list(previous)
    if not names or not candidates:
        return {}
    cost = np.array([[float(np.hypot(*(previous[n] - c))) for c in candidates] for n in names])
    rows, cols = linear_sum_assignment(np.minimum(cost, 1e3))
    return {names[r]: int(c) for r, c in zip(rows, cols) if cost[r, c] < max_distance}


class RobotTracker:
    """Tracks of the other robots for one observer."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self.tracks: list[Track] = []

    def reset(self) -> None:
        self.tracks = []

    def predict(self, dt: float) -> None:
        p = self.params
        q = (p.walk_speed * dt) ** 2
        cap = p.max_sigma ** 2
        keep = []
        for t in self.tracks:
            t.cov = t.cov + q * np.eye(2)  # P = P + Q (random walk)
            d = np.diag(t.cov)
            if d.max() > cap:
                s = np.sqrt(np.minimum(1.0, cap / d))
                t.cov = t.cov * s[:, None] * s[None, :]
            t.age += dt
            if t.age <= p.max_age:
                keep.append(t)
        self.tracks = keep

    def update(self, pts: np.ndarray, C: np.ndarray, teams: np.ndarray, idents: np.ndarray,
               visible) -> None:
        """Associate and update with this frame's detections.

        Args:
            pts: (k, 2) field positions of the detections.
            C: (k, 2, 2) their covariances.
            teams: (k,) +1 teammate, -1 opponent, 0 unknown.
            idents: (k,) agent index or -1.
            visible: callable (m, 2) -> (m,) bool, whether field points lie in the current
                camera cone and range (for "should have been seen" misses).
        """
        p = self.params
        k, m = len(pts), len(self.tracks)
        assigned_det = np.full(k, -1)
        if k and m:
            cost = np.full((m, k), 1e6)
            for a, t in enumerate(self.tracks):
                y = pts - t.mean
                S = t.cov[None] + C
                det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] ** 2
                d2 = (S[:, 1, 1] * y[:, 0] ** 2 - 2 * S[:, 0, 1] * y[:, 0] * y[:, 1] + S[:, 0, 0] * y[:, 1] ** 2) / det
                ok = d2 < p.gate
                ok &= (t.team == 0) | (teams == 0) | (teams == t.team)
                if t.ident >= 0:
                    ok &= (idents < 0) | (idents == t.ident)
                cost[a] = np.where(ok, d2, 1e6)
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols):
                if cost[r, c] < 1e6:
                    assigned_det[c] = r
        updated = np.zeros(m, dtype=bool)
        for c in range(k):
            a = assigned_det[c]
            if a < 0:
                continue
            t = self.tracks[a]
            S = t.cov + C[c]
            K = t.cov @ np.linalg.inv(S)  # K = P S^-1 (H = I)
            t.mean = t.mean + K @ (pts[c] - t.mean)
            I_K = np.eye(2) - K
            t.cov = I_K @ t.cov @ I_K.T + K @ C[c] @ K.T  # Joseph form
            t.age = 0.0
            if t.team == 0:
                t.team = int(teams[c])
            if t.ident < 0 and idents[c] >= 0:
                t.ident = int(idents[c])
            updated[a] = True
        if m:
            should = visible(np.array([t.mean for t in self.tracks]))
        for a, t in enumerate(self.tracks):
            t.hits = (t.hits + [bool(updated[a])])[-p.confirm_window:]
            if updated[a]:
                t.misses = 0
            elif should[a]:
                t.misses += 1
            if not t.confirmed and sum(t.hits) >= p.confirm_hits:
                t.confirmed = True
        self.tracks = [t for t in self.tracks if t.misses < p.max_misses]
        for c in range(k):
            if assigned_det[c] < 0:
                t = Track(pts[c].copy(), C[c].copy(), int(teams[c]), int(idents[c]), hits=[True])
                t.confirmed = idents[c] >= 0 or p.confirm_hits <= 1  # a named robot needs no confirmation
                self.tracks.append(t)

    def confirmed(self) -> list[Track]:
        return [t for t in self.tracks if t.confirmed]


def cone_visibility(pose: np.ndarray, head_yaw: float, fov: float, max_range: float, min_range: float = 0.0):
    """A ``visible`` callable for :meth:`RobotTracker.update` (no occlusion check)."""

    def visible(points: np.ndarray) -> np.ndarray:
        d = points - pose[:2]
        r = np.hypot(d[:, 0], d[:, 1])
        b = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[2] - head_yaw)
        return (np.abs(b) < fov / 2 * 0.9) & (r < 0.9 * max_range) & (r > min_range)

    return visible

