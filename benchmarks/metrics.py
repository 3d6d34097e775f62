"""Estimation metrics: beliefs scored against ground truth (only benchmarks read truth).

:class:`ErrorAccumulator` scores beliefs per robot-step; :func:`paired_difference`
compares two estimators seed by seed; :class:`TrustRecorder` and
:func:`reliability_summary` score the reliability decisions (``belief.trust``) of a
fusing estimator against an injected fault.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import t as student_t

from estimators.belief import Belief
from robocup_env.geometry import wrap_angle
from robocup_env.physics import WorldState

__all__ = ["ErrorAccumulator", "gospa", "ball_gospa", "paired_difference", "detection_delays", "TrustRecorder",
           "reliability_summary"]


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


def ball_gospa(truth: np.ndarray, est: np.ndarray | None, c: float = 1.0) -> tuple[float, float, float]:
    """GOSPA (p = 2, alpha = 2) of the one true ball against at most one estimate.

    Args:
        truth: (2,) true ball position (m, field frame).
        est: (2,) estimated position (m, field frame), or None when there is no estimate.
        c: cut-off distance (m).

    Returns:
        (localisation, missed, false) in m^2: (d^2, 0, 0) when the estimate lies within
        ``c``; (0, c^2/2, c^2/2) when it is farther (a missed ball and a false one);
        (0, c^2/2, 0) when there is none.
    """
    e = np.zeros((0, 2)) if est is None else np.asarray(est, dtype=float)[:2].reshape(1, 2)
    return gospa(np.asarray(truth, dtype=float)[:2].reshape(1, 2), e, c=c)


@dataclass
class ErrorAccumulator:
    """Accumulates errors of the beliefs against the truth over robots and steps.

    Always: squared errors of self position, heading and ball, and ball availability (an
    estimate exists and lies within ``availability_radius`` m of the truth). With
    ``consistency=True`` also the self-pose NEES (where the covariance is invertible), the
    NEES of the ball position (its median is reported: unseen kicks make the errors heavy
    tailed, and a consistent filter has the chi-square median of 1.39 for 2 dof) and GOSPA
    (c = 1 m, p = 2, alpha = 2) of the other robots, split into its parts.

    Always also the ball GOSPA (one target, c = 1 m, p = 2, alpha = 2, see
    :func:`ball_gospa`), in m^2 per robot-step, and the squared ball errors per agent (for
    the ball RMSE of a subset of robots, :meth:`ball_rmse_of`).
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
    _ball_gospa: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _ball_gospa_n: int = 0
    _ball_by_agent: dict = field(default_factory=dict)  # agent -> [sum of squared ball errors (m^2), count]

    def add(self, truth: WorldState, beliefs: dict[str, Belief], agents: list[str], only=None) -> None:
        """Score the beliefs of one step.

        Args:
            truth: the step's ground truth.
            beliefs: agent -> belief.
            agents: ``possible_agents`` (in the order of ``truth.poses``).
            only: the agents to score (default all), e.g. one team's.
        """
        for i, a in enumerate(agents):
            if only is not None and a not in only:
                continue
            b = beliefs[a]
            e = b.self_pose.mean - truth.poses[i]
            e[2] = wrap_angle(e[2])
            self._pos.append(float(e[:2] @ e[:2]))
            self._head.append(float(e[2]) ** 2)
            parts = ball_gospa(truth.ball[:2], None if b.ball is None else b.ball.mean[:2])
            self._ball_gospa = [s + q for s, q in zip(self._ball_gospa, parts)]
            self._ball_gospa_n += 1
            if b.ball is None:
                self._avail.append(0.0)
            else:
                eb = b.ball.mean[:2] - truth.ball[:2]
                d2 = float(eb @ eb)
                self._ball.append(d2)
                acc = self._ball_by_agent.setdefault(a, [0.0, 0])
                acc[0] += d2
                acc[1] += 1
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

    def merge(self, other: "ErrorAccumulator") -> None:
        """Add every sample of ``other`` (e.g. one seed's accumulator) to this one."""
        for name in ("_pos", "_head", "_ball", "_avail", "_nees", "_ball_nees", "_ball_age", "_ball_err2"):
            getattr(self, name).extend(getattr(other, name))
        self._gospa = [s + q for s, q in zip(self._gospa, other._gospa)]
        self._ball_gospa = [s + q for s, q in zip(self._ball_gospa, other._ball_gospa)]
        self._gospa_n += other._gospa_n
        self._ball_gospa_n += other._ball_gospa_n
        for a, (sse, n) in other._ball_by_agent.items():
            acc = self._ball_by_agent.setdefault(a, [0.0, 0])
            acc[0] += sse
            acc[1] += n

    def ball_rmse_of(self, agents) -> float:
        """Ball RMSE (m) over the robot-steps of ``agents`` that had a ball estimate (NaN if none)."""
        sse = sum(self._ball_by_agent.get(a, [0.0, 0])[0] for a in agents)
        n = sum(self._ball_by_agent.get(a, [0.0, 0])[1] for a in agents)
        return float(np.sqrt(sse / n)) if n else float("nan")

    def ball_sq_errors_by_agent(self) -> dict[str, list]:
        """agent -> [sum of squared ball errors (m^2), number of robot-steps with an estimate]."""
        return {a: list(v) for a, v in self._ball_by_agent.items()}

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
        """RMSE of self position (m), heading (deg), ball (m), ball availability (0..1) and
        the ball GOSPA (``ball_gospa_m2`` and its ``_localisation``/``_missed``/``_false``
        parts, m^2 per robot-step); with ``consistency`` also ``self_anees``,
        ``ball_nees_median`` and the other robots' GOSPA in m^2 per robot-step."""
        def rmse(v):
            return float(np.sqrt(np.mean(v))) if v else float("nan")
        out = {
            "self_pos_rmse_m": rmse(self._pos),
            "self_heading_rmse_deg": float(np.degrees(rmse(self._head))),
            "ball_rmse_m": rmse(self._ball),
            "ball_availability": float(np.mean(self._avail)) if self._avail else float("nan"),
        }
        bl, bm, bf = (x / max(self._ball_gospa_n, 1) for x in self._ball_gospa)
        out.update({"ball_gospa_m2": bl + bm + bf, "ball_gospa_localisation_m2": bl, "ball_gospa_missed_m2": bm,
                    "ball_gospa_false_m2": bf})
        if self.consistency:
            n = max(self._gospa_n, 1)
            lo, mi, fa = (x / n for x in self._gospa)
            out.update({"gospa_m2": lo + mi + fa, "gospa_localisation_m2": lo, "gospa_missed_m2": mi,
                        "gospa_false_m2": fa, "self_anees": float(np.mean(self._nees)) if self._nees else float("nan"),
                        "ball_nees_median": float(np.median(self._ball_nees)) if self._ball_nees else float("nan")})
        return out


def paired_difference(a, b, confidence: float = 0.95) -> dict:
    """Mean of the paired differences ``a[k] - b[k]`` (one pair per seed) and its
    confidence interval from the t distribution with n - 1 degrees of freedom.

    Args:
        a, b: (n,) per-seed values of two estimators on the same seeds.
        confidence: two-sided level of the interval.

    Returns:
        ``{"mean", "ci95": [low, high], "n"}`` (the interval is NaN for n < 2; the key is
        ``ci95`` whatever ``confidence`` is).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 1 or a.shape != b.shape or a.size == 0:
        raise ValueError(f"paired_difference needs two equal-length 1-D sequences, got shapes "
                         f"{np.shape(a)} and {np.shape(b)}")
    d = a - b
    mean = float(d.mean())
    if d.size < 2:
        return {"mean": mean, "ci95": [float("nan"), float("nan")], "n": int(d.size)}
    half = float(student_t.ppf(0.5 + confidence / 2, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size))
    return {"mean": mean, "ci95": [mean - half, mean + half], "n": int(d.size)}


def detection_delays(times: np.ndarray, flags: np.ndarray, onset: float) -> np.ndarray:
    """Seconds from ``onset`` until each observer first flags the faulty robot.

    Args:
        times: (T,) step times (s since reset), increasing.
        flags: (T, k) bool, observer j flags the faulty robot at step t.
        onset: time the fault became real (s).

    Returns:
        (k,) delays (s); the first flag at a time >= onset counts (a flag that was already
        up at the onset gives 0); ``inf`` for an observer that never flags after it.
    """
    times, flags = np.asarray(times, dtype=float), np.asarray(flags, dtype=bool).reshape(len(times), -1)
    after = flags & (times >= onset - 1e-9)[:, None]
    first = np.argmax(after, axis=0)
    return np.where(after.any(axis=0), times[first] - onset, np.inf)


class TrustRecorder:
    """Records one seed's reliability decisions (``belief.trust``, flagged below a threshold).

    The fault's onset is the first step at or after ``start_time`` at which the faulty
    robot's self-pose estimate lies more than ``onset_error`` m from its true position
    (``onset="pose"``, the biased robot), or the first step at or after ``start_time``
    (``onset="start"``, a ghost-seeing camera, which leaves self-localisation intact).
    Detection delays are measured by the faulty robot's teammates; false alarms are
    counted over (observer, healthy teammate, step) triples with neither being the
    faulty robot. A missing trust entry counts as not flagged.

    Args:
        agents: every agent in ``possible_agents`` order (truth rows follow it).
        faulty: the faulty agent, or None for a fault-free run (false alarms only).
        start_time: ``faults.start_time`` (s).
        onset: ``"pose"`` or ``"start"`` (see above).
        onset_error: self-position error (m) that marks the onset.
        flag_threshold: a teammate is flagged when its trust is below this.
    """

    def __init__(self, agents: list[str], faulty: str | None, start_time: float = 0.0, onset: str = "pose",
                 onset_error: float = 0.5, flag_threshold: float = 0.5) -> None:
        if faulty is not None and faulty not in agents:
            raise ValueError(f"invalid TrustRecorder: faulty={faulty!r} (expected one of {agents})")
        if onset not in ("pose", "start"):
            raise ValueError(f"invalid TrustRecorder: onset={onset!r} (must be 'pose' or 'start')")
        self.agents, self.faulty, self.start_time = list(agents), faulty, float(start_time)
        self.onset_mode, self.onset_error, self.flag_threshold = onset, float(onset_error), float(flag_threshold)
        self._team = {a: [b for b in agents if b != a and b.split("_")[0] == a.split("_")[0]] for a in agents}
        self.observers = [] if faulty is None else list(self._team[faulty])
        self.onset: float | None = None
        self._times: list[float] = []
        self._fault_flags: list[list[bool]] = []
        self.false_flags = 0
        self.false_triples = 0

    def _flagged(self, belief, teammate: str) -> bool:
        return getattr(belief, "trust", {}).get(teammate, 1.0) < self.flag_threshold

    def add(self, truth, beliefs: dict) -> None:
        """Record one step: ``truth`` a :class:`WorldState`, ``beliefs`` agent -> belief."""
        t = float(truth.time)
        if self.faulty is not None and self.onset is None and t >= self.start_time - 1e-9:
            i = self.agents.index(self.faulty)
            err = float(np.hypot(*(beliefs[self.faulty].self_pose.mean[:2] - truth.poses[i, :2])))
            if self.onset_mode == "start" or err > self.onset_error:
                self.onset = t
        self._times.append(t)
        self._fault_flags.append([self._flagged(beliefs[o], self.faulty) for o in self.observers])
        for o in self.agents:
            if o == self.faulty:
                continue
            for m in self._team[o]:
                if m != self.faulty:
                    self.false_triples += 1
                    self.false_flags += self._flagged(beliefs[o], m)

    def result(self) -> dict:
        """``onset_s`` (None when the fault never showed), ``delays_s`` (one per observer,
        None when it never flagged; empty without an onset), ``false_flags`` and
        ``false_triples``."""
        delays = []
        if self.onset is not None and self.observers:
            d = detection_delays(np.array(self._times), np.array(self._fault_flags), self.onset)
            delays = [float(x) if np.isfinite(x) else None for x in d]
        return {"onset_s": self.onset, "delays_s": delays, "false_flags": self.false_flags,
                "false_triples": self.false_triples}


def reliability_summary(results: list[dict]) -> dict:
    """Pool :meth:`TrustRecorder.result` over seeds.

    Returns:
        ``onset_share`` (seeds whose fault showed), ``detected_share`` (observer-seeds that
        flagged the faulty robot after the onset), ``detection_delay_median_s`` (median over
        every observer-seed, a never counting as infinitely late: None when fewer than half
        detected), ``detection_delay_median_detected_s`` (median over the detected ones),
        ``false_alarm_pct`` (% of healthy teammate-seconds flagged, i.e. of (observer, healthy
        teammate, step) triples) and the counts behind them.
    """
    delays = np.array([np.inf if d is None else d for r in results for d in r["delays_s"]], dtype=float)
    detected = delays[np.isfinite(delays)]
    med = float(np.median(delays)) if delays.size else float("nan")
    flags, triples = sum(r["false_flags"] for r in results), sum(r["false_triples"] for r in results)
    return {"onset_share": float(np.mean([r["onset_s"] is not None for r in results])) if results else float("nan"),
            "observer_seeds": int(delays.size),
            "detected_share": float(detected.size / delays.size) if delays.size else float("nan"),
            "detection_delay_median_s": None if np.isinf(med) else med,
            "detection_delay_median_detected_s": float(np.median(detected)) if detected.size else float("nan"),
            "false_alarm_pct": 100.0 * flags / triples if triples else float("nan"),
            "false_flags": int(flags), "false_triples": int(triples)}
