"""Tracks of the other robots, kept by every observer at once in one array bank.

Robots are seen anonymously by default (team colour only), so each observer keeps up to
``capacity`` tracks: position (x, y) with a random-walk motion model (standard
deviation ``walk_speed * dt`` per step), detections moved into the field frame with the
observer's own pose uncertainty, gated association by Hungarian assignment
(the exact minimum-cost assignment :func:`estimators.kernels.linear_assignment`) on Mahalanobis cost where team colours (and
identities, when known) agree, M-of-N confirmation (``confirm_hits`` of the last
``confirm_window`` frames) and deletion after ``max_misses`` consecutive frames in which
the track lay well inside the camera cone but was not detected (it should have been
seen), or after ``max_age`` seconds unseen.

Identity: with ``robot_identity="full"`` (and in ``global_eye`` mode) detections name
their robot, so there is one filter per robot, as in the source study. Otherwise a newly
confirmed own-team track is given the name of the teammate whose last known position is
nearest (Hungarian assignment, within ``name_distance``), and keeps it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import linear_assignment, record_last_known, tracks_gate, tracks_predict, tracks_update, tracks_visible
from .models import batch_detection_to_field
from .params import check_params
from .stages import tracks_camera

__all__ = ["TrackBank", "TrackerParams", "assign_identities"]

_POPCOUNT = np.array([bin(i).count("1") for i in range(256)])


@dataclass(frozen=True)
class TrackerParams:
    """Tuning of :class:`TrackBank` (SI units)."""

    walk_speed: float = 0.3
    gate: float = 13.8
    confirm_hits: int = 3
    confirm_window: int = 5
    max_misses: int = 5
    max_age: float = 6.0
    max_sigma: float = 4.0
    name_distance: float = float("inf")  # m; a free teammate name goes to the nearest new track

    def __post_init__(self) -> None:
        check_params(self, positive=("gate", "confirm_hits", "confirm_window", "max_misses", "max_age", "max_sigma"),
                     integer=("confirm_hits", "confirm_window", "max_misses"), infinite_ok=("name_distance",))
        if not 1 <= self.confirm_hits <= self.confirm_window <= 8:
            raise ValueError(f"invalid TrackerParams: need 1 <= confirm_hits={self.confirm_hits} "
                             f"<= confirm_window={self.confirm_window} <= 8")


def _inner_view(fov: float, max_range: float) -> tuple[float, float]:
    """The part of a camera's view (field of view ``fov`` (rad), range ``max_range`` (m))
    in which a track "should be seen": the half angle (rad) and range (m) of
    :meth:`TrackBank.visible`."""
    return 0.45 * fov, 0.9 * max_range


def assign_identities(previous: dict[str, np.ndarray], candidates, max_distance: float = 1.5) -> dict[str, int]:
    """Match named last positions to candidate positions (Hungarian on distance).

    Args:
        previous: name -> (2,) last known position.
        candidates: (m, 2) positions (an array or a list of (2,) arrays).
        max_distance: pairs this far apart (m) or more are not matched.

    Returns name -> candidate index for pairs closer than ``max_distance``.
    """
    names = list(previous)
    if not names or len(candidates) == 0:
        return {}
    d = np.array([previous[n] for n in names])[:, None, :] - np.asarray(candidates)[None, :, :]
    cost = np.hypot(d[..., 0], d[..., 1])
    rows, cols = linear_assignment(np.minimum(cost, 1e3))
    return {names[r]: int(c) for r, c in zip(rows, cols) if cost[r, c] < max_distance}


class TrackBank:
    """Robot tracks of N observers, ``capacity`` slots each.

    Arrays (N observers, K slots): ``alive``, ``mean`` (N, K, 2), ``cov`` (N, K, 2, 2),
    ``team`` (+1 observer's team, -1 other, 0 unknown), ``ident`` (agent index or -1),
    ``age`` (s), ``hits`` (bit history of the last frames), ``misses``, ``confirmed``.

    Args:
        n: observers.
        capacity: track slots per observer.
        team_of: (n,) +1 / -1 team of each agent (to name teammates).
        params: tuning.
    """

    def __init__(self, n: int, capacity: int, team_of: np.ndarray, params: TrackerParams | None = None,
                 n_agents: int | None = None) -> None:
        self.n, self.K = n, capacity
        #: agents that detections may name (identities 0 .. n_agents - 1; default: the observers)
        self.n_agents = n if n_agents is None else n_agents
        self.params = params or TrackerParams()
        self.team_of = np.asarray(team_of)
        p = self.params
        self._camera_floats = np.array([0.0, 0.0, p.gate])  # view half angle and range set per frame
        self._camera_ints = np.array([p.confirm_window, p.max_misses, p.confirm_hits, p.confirm_hits <= 1], dtype=np.int64)
        self.reset()

    def reset(self, poses: np.ndarray | None = None) -> None:
        """Clear all tracks; ``poses`` (n, 3) are the last known positions of teammates."""
        n, K = self.n, self.K
        self.alive = np.zeros((n, K), dtype=bool)
        self.mean = np.zeros((n, K, 2))
        self.cov = np.tile(np.eye(2), (n, K, 1, 1))
        self.team = np.zeros((n, K), dtype=int)
        self.ident = np.full((n, K), -1)
        self.age = np.zeros((n, K))
        self.hits = np.zeros((n, K), dtype=int)
        self.misses = np.zeros((n, K), dtype=int)
        self.confirmed = np.zeros((n, K), dtype=bool)
        self._frame_updated = np.zeros((n, K), dtype=bool)  # tracks updated / in view so far this frame
        self._frame_visible = np.zeros((n, K), dtype=bool)
        #: (n, n_agents, 2) last known position of each agent per observer (teammates only used)
        na = self.n_agents
        self.last_known = np.zeros((n, na, 2)) if poses is None else np.broadcast_to(poses[None, :, :2], (n, na, 2)).copy()

    # ------------------------------------------------------------------ predict
    def predict(self, dt: float) -> None:
        tracks_predict(*self.prediction_args(dt))

    def prediction_args(self, dt: float) -> tuple:
        """The arguments of :func:`~estimators.kernels.tracks_predict` that :meth:`predict`
        calls it with (for :func:`~estimators.stages.predict_filters`)."""
        p = self.params
        return self.cov, self.age, self.alive, (p.walk_speed * dt) ** 2, p.max_sigma ** 2, float(dt), p.max_age

    # ------------------------------------------------------------------ update
    def update(self, seen: np.ndarray, pts: np.ndarray, C: np.ndarray, teams: np.ndarray, idents: np.ndarray,
               visible: np.ndarray, frame_end: bool = True) -> None:
        """Associate and update with this frame's detections.

        Args:
            seen: (N, S) which detection slots are filled.
            pts: (N, S, 2) field positions of the detections.
            C: (N, S, 2, 2) their covariances.
            teams: (N, S) +1 teammate, -1 opponent, 0 unknown.
            idents: (N, S) agent index or -1.
            visible: (N, K) whether each track lies where the camera should see it.
            frame_end: whether these are the frame's last detections. An observer fed by
                several cameras in turn (a team) passes False for all but the last: the
                confirmation window and the miss counts then move once per frame, with a
                track counted updated (visible) when any camera updated it (should see it).
        """
        p = self.params
        c = np.ascontiguousarray
        seen, pts, C, teams, idents = c(seen), c(pts, dtype=float), c(C, dtype=float), c(teams, dtype=np.int64), c(idents, dtype=np.int64)
        oi, sj, tk = self._associate(seen, pts, C, teams, idents)
        newly, anonymous_mates = tracks_update(
            self.alive, self.mean, self.cov, self.team, self.ident, self.age, self.hits, self.misses, self.confirmed,
            self._frame_updated, self._frame_visible, self.last_known, oi, sj, tk, seen, pts, C, teams, idents,
            c(visible), frame_end, p.confirm_window, p.max_misses, p.confirm_hits, p.confirm_hits <= 1)
        if anonymous_mates:
            self._name_teammates(newly)
            record_last_known(self.alive, self.confirmed, self.ident, self.mean, self.last_known)

    def update_camera(self, poses: np.ndarray, pose_P: np.ndarray, seen: np.ndarray, z: np.ndarray, var: np.ndarray,
                      teams: np.ndarray, idents: np.ndarray, heads: np.ndarray, fov: float, max_range: float) -> None:
        """One camera frame's detections (:meth:`update`): range/bearing detections moved
        into the field frame with the observers' pose estimates, tracks in view by
        :meth:`visible`; one compiled call (:func:`~estimators.stages.tracks_camera`) but
        where a conflict needs scipy's assignment.

        Args:
            poses, pose_P: (N, 3), (N, 3, 3) the observers' pose estimates.
            seen, z, var, teams, idents: (N, S) detections: range/bearing (N, S, 2), their
                variances (N, S, 2), team and identity codes (int64).
            heads: (N,) head yaws; fov, max_range: the camera's field of view (rad) and range (m).
        """
        f = self._camera_floats
        f[0], f[1] = _inner_view(fov, max_range)
        done, newly, anonymous_mates = tracks_camera(
            self.alive, self.mean, self.cov, self.team, self.ident, self.age, self.hits, self.misses, self.confirmed,
            self._frame_updated, self._frame_visible, self.last_known, poses, pose_P, seen, z, var, teams, idents, heads,
            f, self._camera_ints)
        if not done:
            pts, C = batch_detection_to_field(poses, pose_P, z, var)
            self.update(seen, pts, C, teams, idents, self.visible(poses, heads, fov, max_range))
        elif anonymous_mates:
            self._name_teammates(newly)
            record_last_known(self.alive, self.confirmed, self.ident, self.mean, self.last_known)

    def _associate(self, seen, pts, C, teams, idents) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gated Hungarian assignment of detections to tracks.

        Returns (observer, detection slot, track slot) of each assigned pair. Only pairs of
        a live track and a detection of the same observer are scored.
        """
        oi, ki, sj, d2, shared = tracks_gate(self.alive, self.mean, self.cov, self.team, self.ident, seen, pts, C, teams,
                                             idents, self.params.gate)
        # without conflicts (every gated track has one gated detection and vice versa) the
        # Hungarian assignment is the set of gated pairs itself: only solve where they compete
        if not shared.any():
            return oi, sj, ki
        competing = np.zeros(self.n, dtype=bool)
        competing[oi[shared]] = True
        hard = competing[oi]
        out = [(oi[~hard], sj[~hard], ki[~hard])]
        for i in np.unique(oi[hard]):
            sel = oi == i
            rows, r_of = np.unique(ki[sel], return_inverse=True)
            cols, c_of = np.unique(sj[sel], return_inverse=True)
            sub = np.full((len(rows), len(cols)), np.inf)
            sub[r_of, c_of] = d2[sel]
            r, c = linear_assignment(np.where(np.isfinite(sub), sub, 1e9))
            good = np.isfinite(sub[r, c])
            out.append((np.full(good.sum(), i), cols[c[good]], rows[r[good]]))
        return tuple(np.concatenate(z) for z in zip(*out))

    def _name_teammates(self, newly: np.ndarray) -> None:
        """Give newly confirmed anonymous own-team tracks the nearest free teammate name."""
        cand = newly & (self.team > 0) & (self.ident < 0)
        if not cand.any():
            return
        for i in cand.any(axis=1).nonzero()[0]:
            held = set(self.ident[i][self.alive[i] & (self.ident[i] >= 0)].tolist())
            mates = [j for j in np.flatnonzero(self.team_of == self.team_of[i]) if j != i and j not in held]
            ks = np.flatnonzero(cand[i])
            if not mates:
                continue
            names = assign_identities({j: self.last_known[i, j] for j in mates}, [self.mean[i, k] for k in ks],
                                      self.params.name_distance)
            for j, c in names.items():
                self.ident[i, ks[c]] = j

    def visible(self, poses: np.ndarray, heads: np.ndarray, fov: float, max_range: float) -> np.ndarray:
        """(N, K) whether each track lies well inside its observer's camera cone and range."""
        c = np.ascontiguousarray
        return tracks_visible(self.mean, c(poses, dtype=float), c(heads, dtype=float), *_inner_view(fov, max_range))
