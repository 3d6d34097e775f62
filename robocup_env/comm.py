"""The team radio: a broadcast medium with the SPL message budget, latency and burst loss.

The channel knows nothing of message contents: a payload is opaque ``bytes`` of at most
``comm.max_payload`` (128) bytes, broadcast by a robot to its teammates (never to itself
or to the other team). Each team may send ``config.message_budget`` messages per match
(the SPL's 1200 per game scaled to the match length); a send over budget is refused
(``send`` returns False and the sender's ``refused`` count grows), never silently dropped.

Each delivery (one per receiving teammate) is lost or delayed independently:

* loss: a Gilbert-Elliott chain per receiving robot, stepped once per control period by
  :meth:`Channel.advance` (good -> bad with ``comm.p_good_to_bad``, bad -> good with
  ``comm.p_bad_to_good``; every chain starts good at reset); a delivery is lost with
  ``comm.loss_good`` or ``comm.loss_bad`` by the receiver's state at the send. Messages
  sent within a ``faults.burst_loss_periods`` period are lost for every receiver.
* latency: ``base_latency`` + an exponential jitter of scale ``latency_jitter`` (median
  ``base + jitter * ln 2``) or, with probability ``tail_prob``, a delay log-uniform
  between ``late_after`` and ``max_latency``; capped at ``max_latency``. A delivery slower
  than ``late_after`` counts as late (and as delivered).

Every send draws exactly four uniform variates per receiver (loss, tail choice, jitter,
tail delay) and every ``advance`` one per robot, from the generator given to
:meth:`Channel.reset`, so the same seed and the same sends give the same deliveries and
the stream never depends on outcomes.

Use in the env: ``env.unwrapped.channel`` is reset by ``env.reset`` and advanced by
``env.step`` after physics; a robot's message sent between steps (or after reset) at
time t arrives at the first step whose time is >= t + latency.
"""

from __future__ import annotations

import heapq
from typing import NamedTuple

import numpy as np

from .config import RoboCupConfig
from .faults import in_periods
from .kernels import gilbert_elliott

__all__ = ["Delivery", "Channel"]

_COUNTS = ("sent", "refused", "delivered", "lost", "late")


class Delivery(NamedTuple):
    """One message as a receiver gets it.

    Attributes:
        sender: the sending agent.
        payload: the bytes sent.
        sent_time: s since reset when it was sent.
        arrival_time: s since reset when it reached the receiver (sent_time + latency).
    """

    sender: str
    payload: bytes
    sent_time: float
    arrival_time: float


class Channel:
    """The radio of both teams (each team has its own budget; teams never hear each other).

    Args:
        config: the match configuration (its ``comm`` and ``faults`` sections, ``dt`` and
            ``max_cycles`` for the budget).
        agents: agent names in ``possible_agents`` order, ``"<team>_<index>"``.
    """

    def __init__(self, config: RoboCupConfig, agents: list[str]) -> None:
        self.config = config
        self.agents = list(agents)
        self._index = {a: i for i, a in enumerate(self.agents)}
        self._team_of = {a: a.rsplit("_", 1)[0] for a in self.agents}
        self.teams = list(dict.fromkeys(self._team_of.values()))
        self._mates = {a: [b for b in self.agents if b != a and self._team_of[b] == self._team_of[a]]
                       for a in self.agents}
        self._rng: np.random.Generator | None = None
        self._budget_config: RoboCupConfig | None = None  # the config self._budget was computed from
        self._budget = 0
        self._clear()

    def _clear(self) -> None:
        self._time = 0.0
        self._seq = 0
        self._pending: list[tuple[float, int, str, Delivery]] = []  # heap by (arrival, seq)
        self._inbox: dict[str, list[Delivery]] = {a: [] for a in self.agents}
        self._counts = {a: dict.fromkeys(_COUNTS, 0) for a in self.agents}
        self._used = dict.fromkeys(self.teams, 0)
        self._bad = np.zeros(len(self.agents), dtype=bool)  # Gilbert-Elliott state per receiver

    @property
    def budget(self) -> int:
        """Messages per team for this match (``config.message_budget``)."""
        if self._budget_config is not self.config:  # computed once per config (it is immutable)
            self._budget_config, self._budget = self.config, self.config.message_budget
        return self._budget

    @property
    def time(self) -> float:
        """s since reset: the time of the last :meth:`advance` (0 after reset)."""
        return self._time

    def reset(self, rng: np.random.Generator) -> None:
        """Clear every message, inbox, count and budget; time 0; every chain in the good state."""
        self._rng = rng
        self._clear()

    def advance(self, time: float) -> None:
        """Move to ``time`` (s): deliver every message with arrival_time <= time to its
        receiver's inbox, then step every receiver's Gilbert-Elliott chain by one period."""
        if self._rng is None:
            raise RuntimeError("Channel.advance() called before reset()")
        self._time = float(time)
        late_after = self.config.comm.late_after
        while self._pending and self._pending[0][0] <= self._time:
            _, _, receiver, d = heapq.heappop(self._pending)
            self._inbox[receiver].append(d)
            c = self._counts[receiver]
            c["delivered"] += 1
            if d.arrival_time - d.sent_time > late_after:
                c["late"] += 1
        cc = self.config.comm
        gilbert_elliott(self._bad, self._rng.random(len(self.agents)), float(cc.p_bad_to_good), float(cc.p_good_to_bad))

    def send(self, sender: str, payload: bytes) -> bool:
        """Broadcast ``payload`` from ``sender`` to its teammates at the current time.

        Returns:
            True if accepted (one unit of the team's budget used, whatever the number of
            receivers; each delivery may still be lost or late), False if refused because
            the team's budget is used up (counted as ``refused``).

        Raises:
            ValueError: for an unknown sender or a payload longer than ``comm.max_payload``.
            TypeError: if ``payload`` is not ``bytes``.
            RuntimeError: before :meth:`reset`.
        """
        if sender not in self._index:
            raise ValueError(f"unknown sender {sender!r}; expected one of {self.agents}")
        if not isinstance(payload, bytes):
            raise TypeError(f"payload of {sender!r} must be bytes, got {type(payload).__name__}")
        cc = self.config.comm
        if len(payload) > cc.max_payload:
            raise ValueError(f"payload of {sender!r} is {len(payload)} B, more than comm.max_payload={cc.max_payload} B")
        if self._rng is None:
            raise RuntimeError("Channel.send() called before reset()")
        team = self._team_of[sender]
        if self._used[team] >= self.budget:
            self._counts[sender]["refused"] += 1
            return False
        self._used[team] += 1
        self._counts[sender]["sent"] += 1
        receivers = self._mates[sender]
        lost, latency = self._draw(receivers)
        for k, receiver in enumerate(receivers):
            if lost[k]:
                self._counts[receiver]["lost"] += 1
                continue
            d = Delivery(sender, payload, self._time, self._time + float(latency[k]))
            heapq.heappush(self._pending, (d.arrival_time, self._seq, receiver, d))
            self._seq += 1
        return True

    def _draw(self, receivers: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Loss flags and latencies (s) of one send's deliveries, four variates per receiver."""
        cc = self.config.comm
        u = self._rng.random((len(receivers), 4))
        bad = self._bad[[self._index[r] for r in receivers]]
        lost = u[:, 0] < np.where(bad, cc.loss_bad, cc.loss_good)
        if in_periods(self._time, self.config.faults.burst_loss_periods):
            lost[:] = True
        body = cc.base_latency - cc.latency_jitter * np.log1p(-u[:, 2])  # exponential jitter
        tail = cc.late_after * (cc.max_latency / cc.late_after) ** u[:, 3]  # log-uniform
        latency = np.where(u[:, 1] < cc.tail_prob, tail, body)
        return lost, np.minimum(latency, cc.max_latency)

    def receive(self, agent: str) -> list[Delivery]:
        """Pop everything delivered to ``agent`` so far, in arrival order (ties: send order)."""
        self._check(agent)
        out, self._inbox[agent] = self._inbox[agent], []
        return out

    def receive_all(self) -> list[list[Delivery]]:
        """:meth:`receive` of every agent in one call: their inboxes in ``agents`` order,
        each emptied (one call a step instead of one per agent)."""
        inbox = self._inbox
        out = [inbox[a] for a in self.agents]
        self._inbox = {a: [] for a in self.agents}
        return out

    def counts(self, agent: str) -> dict[str, int]:
        """``sent`` and ``refused`` by ``agent`` as sender; ``delivered``, ``lost`` and ``late``
        (a subset of delivered) to ``agent`` as receiver."""
        return dict(self._counts[self._check(agent)])

    def all_counts(self) -> list[dict[str, int]]:
        """:meth:`counts` of every agent (``agents`` order, fresh dicts), each with its
        team's ``team_used`` and ``team_remaining`` messages of the budget (the env's
        ``infos[agent]["comm"]``)."""
        budget = self.budget
        out = []
        for a in self.agents:
            used = self._used[self._team_of[a]]
            out.append({**self._counts[a], "team_used": used, "team_remaining": budget - used})
        return out

    def team_counts(self, team: str) -> dict[str, int]:
        """:meth:`counts` summed over ``team`` (``"blue"`` or ``"red"``), plus ``budget``,
        ``used`` and ``remaining`` (messages of the team's budget)."""
        self._check_team(team)
        out = dict.fromkeys(_COUNTS, 0)
        for a in self.agents:
            if self._team_of[a] == team:
                for k in _COUNTS:
                    out[k] += self._counts[a][k]
        out.update(budget=self.budget, used=self._used[team], remaining=self.budget - self._used[team])
        return out

    def budget_left(self, team: str) -> int:
        """Messages ``team`` may still send in this match."""
        return self.budget - self._used[self._check_team(team)]

    def budgets_left(self) -> list[int]:
        """:meth:`budget_left` of every team, in ``teams`` order (one call for all)."""
        budget, used = self.budget, self._used
        return [budget - used[t] for t in self.teams]

    def team_of(self, agent: str) -> str:
        """The team name of ``agent`` (the part before its last underscore)."""
        return self._team_of[self._check(agent)]

    def _check(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; expected one of {self.agents}")
        return agent

    def _check_team(self, team: str) -> str:
        if team not in self._used:
            raise ValueError(f"unknown team {team!r}; expected one of {self.teams}")
        return team
