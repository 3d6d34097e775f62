"""When each robot talks: the tuning of the fused wrapper and its event-triggered send policy.

As the best SPL teams do, a robot sends when what its teammates can predict from its last
message is off (its position by ``pose_threshold``; its ball, predicted with the model the
receivers use, by ``ball_threshold`` plus twice its sigma), when it first sees or loses the
ball, or as a heartbeat that spreads the unused budget evenly (at most ``max_interval``
apart); never more often than ``min_interval``, and only while the team's spending stays on
an even pace over the match plus ``pacing_slack`` (of which ``ball_reserve`` is kept for ball
events), so that the budget lasts the whole game. See :mod:`estimators.fused`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import send_order
from .params import check_params

__all__ = ["FusionParams", "SendPolicy"]


@dataclass(frozen=True)
class FusionParams:
    """Tuning of :class:`FusedEKFBelief` (SI units)."""

    min_interval: float = 1.0  # s between two messages of one robot
    max_interval: float = 10.0  # s: the longest gap between heartbeats (they spread the unused budget evenly)
    pose_threshold: float = 0.6  # m the sender's position moved from its last message
    ball_threshold: float = 0.3  # m (plus twice its position sigma) its ball is off the prediction from its last message
    pacing_slack: float = 6.0  # s of budget the team may spend ahead of an even pace
    ball_reserve: float = 3.0  # s of that slack kept for ball events (pose events and heartbeats may not use it)
    fresh_age: float = 0.5  # s: ball estimates seen within are fused as independent
    gate_prob: float = 0.99  # chi-square gate between ball sources
    keep_report: float = 5.0  # s since the sender's sighting a reported ball is kept
    walk_sigma: float = 0.25  # m/s random walk of reported positions
    report_sigma: float = 0.5  # m: the team ball is in the belief while its position sigma is below
    track_sigma: float = 0.9  # m: reported robots are in the belief while their position sigma is below
    evidence_age: float = 1.0  # s: sightings older than this are not compared (trust evidence)

    def __post_init__(self) -> None:
        check_params(self, positive=tuple(self.__dataclass_fields__), unit=("gate_prob",))
        if self.ball_reserve >= self.pacing_slack:
            raise ValueError(f"invalid FusionParams: ball_reserve={self.ball_reserve!r} (must be < pacing_slack="
                             f"{self.pacing_slack!r})")


class SendPolicy:
    """When each robot sends (see the module docstring, step 4): the state of what its
    teammates know of it, and the team's pacing over the match.

    Attributes:
        ball_ok, ball, ball_P: (N,), (N, 4), (N, 4, 4) the ball of each robot's last
            message as its teammates predict it now: the fused wrapper propagates them in
            place each step with the model the receivers use
            (:func:`~estimators.kernels.propagate_reports`).
    """

    def __init__(self, n: int, params: FusionParams, budget: int, match_seconds: float) -> None:
        self.params, self.budget, self.match_seconds = params, budget, match_seconds
        self.n = n
        self.n_team = n // 2
        p = params
        #: send_order's floats (the last, the radio's budget, set per call)
        self._floats = np.array([self.n_team, match_seconds, p.min_interval, p.max_interval, p.pose_threshold,
                                 p.ball_threshold, budget, p.pacing_slack, p.ball_reserve, 0.0], dtype=float)
        self.reset(np.zeros((n, 3)))

    def reset(self, poses: np.ndarray, ball_known: bool = True) -> None:
        """Teammates know ``poses`` (N, 3) and (at a kick-off) the ball on the centre spot:
        nothing needs sending, but events may go out at once (the clock starts at the next
        :meth:`senders`, one ``min_interval`` in the past)."""
        self.last_time = np.full(self.n, np.nan)
        self.pose = poses[:, :2].copy()
        self.ball_ok = np.full(self.n, ball_known)
        self.ball = np.zeros((self.n, 4))
        self.ball_P = np.tile(np.diag([0.01, 0.01, 1e-4, 1e-4]), (self.n, 1, 1))

    def senders(self, now: float, pose: np.ndarray, ball_ok: np.ndarray, ball: np.ndarray, ball_P: np.ndarray,
                team: np.ndarray, left: np.ndarray, radio_budget: int) -> np.ndarray:
        """(k,) int64 the robots that send now, in the order they send; one compiled call
        (:func:`~estimators.kernels.send_order`).

        A robot is due at most every ``min_interval``, with a priority: 3 on a ball event
        (it saw or lost the ball, or its ball is more than ``ball_threshold`` plus twice
        its position sigma off what its teammates predict), else 2 on a pose event (moved
        more than ``pose_threshold``), else 1 for a heartbeat (:meth:`heartbeat_interval`
        since its last message; ``send_due``). The due robots send by priority (ties by
        index), each while its team has budget left and the radio's ``radio_budget``
        less what the team has left, plus this message, is within its :meth:`allowance`.

        Args:
            now: s; pose, ball_ok, ball, ball_P: (N, 3), (N,), (N, 4), (N, 4, 4) each
                robot's estimates (C-contiguous float64 / bool).
            team: (N,) int64 each robot's team, an index into ``left``.
            left: (T,) int64 messages each team may still send; lowered in place by one per
                sender chosen.
            radio_budget: messages per team of the radio (``Channel.budget``).
        """
        f = self._floats
        f[9] = radio_budget
        return send_order(float(now), self.last_time, self.pose, self.ball_ok, self.ball, pose, ball_ok, ball, ball_P,
                          team, left, f)

    def heartbeat_interval(self, now: float, remaining: np.ndarray) -> np.ndarray:
        """Seconds between heartbeats: what spreads the team's ``remaining`` messages evenly
        over its robots and the rest of the match, within [min_interval, max_interval]."""
        p = self.params
        even = self.n_team * max(self.match_seconds - now, 0.0) / np.maximum(remaining, 1)
        return np.minimum(np.maximum(even, p.min_interval), p.max_interval)

    def allowance(self, now: float, priority: int) -> float:
        """Messages the team may have used by ``now`` on an even pace plus the slack (less
        the ball reserve for messages without a ball event)."""
        p = self.params
        ahead = p.pacing_slack - (0.0 if priority >= 3 else p.ball_reserve)
        return self.budget * min(1.0, (now + ahead) / self.match_seconds)

    def told(self, ball_ok: np.ndarray, ball: np.ndarray, ball_P: np.ndarray) -> None:
        """The referee told every robot where the ball is (put back on a line): so did its teammates."""
        self.ball_ok, self.ball, self.ball_P = ball_ok.copy(), ball.copy(), ball_P.copy()

    def sent(self, i: int, now: float, pose: np.ndarray, ball_ok: bool, ball: np.ndarray, ball_P: np.ndarray) -> None:
        self.last_time[i], self.pose[i], self.ball_ok[i] = now, pose[:2], ball_ok
        if ball_ok:
            self.ball[i], self.ball_P[i] = ball, ball_P
