"""Estimation metrics: beliefs scored against ground truth (only benchmarks read truth)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from estimators.belief import Belief
from robocup_env.geometry import wrap_angle
from robocup_env.physics import WorldState

__all__ = ["ErrorAccumulator", "gospa"]


def gospa(truth: np.ndarray, est: np.ndarray, c: float = 1.0, p: float = 2.0) -> tuple[float, float, float]:
    """GOSPA (alpha = 2) of point sets (m, 2) and (k, 2): (localisation, missed, false) parts,
    each in m^p; the GOSPA distance is their sum to the power 1/p."""
    m, k = len(truth), len(est)
    if m == 0 or k == 0:
        return 0.0, c ** p / 2 * m, c ** p / 2 * k
    d = np.hypot(*(truth[:, None, :] - est[None, :, :]).transpose(2, 0, 1))
    cost = np.minimum(d, c) ** p
    rows, cols = linear_sum_assignment(cost)
    good = d[rows, cols] < c
    loc = float(np.sum(cost[rows, cols][good]))
    matched = int(good.sum())
    return loc, c ** p / 2 * (m - matched), c ** p / 2 * (k - matched)


@dataclass
class ErrorAccumulator:
    """Accumulates errors of the beliefs against the truth over robots and steps.

    Always: squared errors of self position, heading and ball, and ball availability (an
    estimate exists and lies within ``availability_radius`` m of the truth). With
    ``consistency=True`` also the self-pose NEES (where the covariance is invertible), the
    NEES of the ball position (its median is reported: unseen kicks make the errors heavy
    tailed, and a consistent filter has the chi-square median of 1.39 for 2 dof) and GOSPA
    (c = 1 m, p = 2, alpha = 2) of the other robots, split into its parts.
    """

    availability_radius: float = 0.5
    consistency: bool = False
    _pos: list = field(default_factory=list)
    _head: list = field(default_factory=list)
    _ball: list = field(default_factory=list)
    _avail: list = field(default_factory=list)
    _nees: list = field(default_factory=list)
    _ball_nees: list = field(default_factory=list)
    _ball_age: list = field(default_factory=list)  # age of the estimate behind each ball NEES
    _ball_err2: list = field(default_factory=list)
    _gospa: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _gospa_n: int = 0

    def add(self, truth: WorldState, beliefs: dict[str, Belief], agents: list[str]) -> None:
        for i, a in enumerate(agents):
            b = beliefs[a]
            e = b.self_pose.mean - truth.poses[i]
            e[2] = wrap_angle(e[2])
            self._pos.append(float(e[:2] @ e[:2]))
            self._head.append(float(e[2]) ** 2)
            if b.ball is None:
                self._avail.append(0.0)
            else:
                eb = b.ball.mean[:2] - truth.ball[:2]
                d2 = float(eb @ eb)
                self._ball.append(d2)
                self._avail.append(1.0 if d2 <= self.availability_radius ** 2 else 0.0)
                if self.consistency and np.linalg.det(b.ball.cov[:2, :2]) > 0:
                    self._ball_nees.append(float(eb @ np.linalg.solve(b.ball.cov[:2, :2], eb)))
                    self._ball_age.append(b.ball.age)
                    self._ball_err2.append(d2)
            if self.consistency:
                try:
                    self._nees.append(float(e @ np.linalg.solve(b.self_pose.cov, e)))
                except np.linalg.LinAlgError:
                    pass  # a zero covariance (the oracle) has no NEES
                ests = [x.mean[:2] for x in b.teammates.values()] + [x.mean[:2] for x in b.opponents]
                parts = gospa(np.delete(truth.poses[:, :2], i, axis=0), np.array(ests).reshape(-1, 2))
                self._gospa = [s + q for s, q in zip(self._gospa, parts)]
                self._gospa_n += 1

    def ball_by_age(self, edges=(0.0, 0.05, 0.5, 1.0, float("inf"))) -> list[dict[str, float]]:
        """Ball consistency by the age of the estimate (seconds since it was last seen):
        per bin [edges[k], edges[k + 1]) the count, the ball RMSE (m) and the median NEES
        (``consistency=True`` only)."""
        age, nees, err2 = (np.asarray(v) for v in (self._ball_age, self._ball_nees, self._ball_err2))
        rows = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (age >= lo) & (age < hi)
            rows.append({"age_from_s": lo, "age_to_s": hi, "count": int(m.sum()),
                         "rmse_m": float(np.sqrt(err2[m].mean())) if m.any() else float("nan"),
                         "nees_median": float(np.median(nees[m])) if m.any() else float("nan")})
        return rows

    def summary(self) -> dict[str, float]:
        """RMSE of self position (m), heading (deg), ball (m), and ball availability (0..1);
        with ``consistency`` also ``self_anees``, ``ball_nees_median`` and GOSPA in m^2 per
        robot-step."""
        def rmse(v):
            return float(np.sqrt(np.mean(v))) if v else float("nan")
        out = {
            "self_pos_rmse_m": rmse(self._pos),
            "self_heading_rmse_deg": float(np.degrees(rmse(self._head))),
            "ball_rmse_m": rmse(self._ball),
            "ball_availability": float(np.mean(self._avail)) if self._avail else float("nan"),
        }
        if self.consistency:
            n = max(self._gospa_n, 1)
            lo, mi, fa = (x / n for x in self._gospa)
            out.update({"gospa_m2": lo + mi + fa, "gospa_localisation_m2": lo, "gospa_missed_m2": mi,
                        "gospa_false_m2": fa, "self_anees": float(np.mean(self._nees)) if self._nees else float("nan"),
                        "ball_nees_median": float(np.median(self._ball_nees)) if self._ball_nees else float("nan")})
        return out
