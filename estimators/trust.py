"""Reliability (trust) of teammates: Dempster-Shafer evidence and a chi-square baseline.

Each receiver judges every teammate from evidence over the frame {reliable, unreliable}
(a teammate is *unreliable* when its reports are shifted, e.g. its self-localisation is
1 m off or on the mirrored half). Evidence is a basic belief assignment :class:`Mass`
with mass on "reliable", "unreliable" and the whole frame ("unknown", ignorance).

Evidence kinds (:data:`EVIDENCE_KINDS`):

- ``"ball"``: NIS of the teammate's ball report against the receiver's fused ball built
  without it (:func:`evidence_from_nis`);
- ``"seen"``: NIS of its reported position against where the receiver's own camera tracks it;
- ``"localisation"``: its own reported position sigma (:func:`evidence_from_localisation`);
- ``"jump"``: its reported pose moved farther between two messages than walking allows
  (:func:`evidence_from_jump`);
- ``"tracks"``: NIS of its opponent reports against the receiver's own tracks;
- ``"shift"``: the p-value of the common-shift test of everything it reported in the
  window against the receiver's own estimates (:class:`~estimators.shift.ShiftWindows`).
  Each item summarises the window, so only the newest counts (:data:`SUMMARY_KINDS`).

:class:`TrustAssessor` combines the evidence of the last ``window`` seconds as follows:

1. the reports of each kind are combined by Dempster's rule (:func:`combine`); reports of
   one kind about a steady teammate rarely conflict much, and where they do (a consistent
   report and an inconsistent one) the rule keeps the balance of the two and renormalises
   the conflict away; two certain and opposite reports (conflict K = 1) cancel to ignorance;
2. each kind's combination is discounted by the kind's weight (:func:`discount`), so that
   no kind is ever certain and no single kind can override the others by itself;
3. the kinds are combined with the prior ``Mass(prior_reliable, 0, 1 - prior_reliable)``
   and the trust is the pignistic probability BetP(reliable) (:func:`pignistic`).

With the prior's reliable mass r0 and a combined unreliable mass u of one kind (and
nothing else), BetP < 1/2 exactly when u > r0. The defaults (r0 = 0.6, ball weight 0.9 x
strength 0.65 = 0.585 at most per report) therefore never flag a teammate on one
inconsistent report, but do on two strongly inconsistent ones (0.9 (1 - 0.35^2) = 0.79 > 0.6)
or on one inconsistent ball and one inconsistent sighting together (two independent
kinds). The one exception is ``"shift"`` (0.9 x 0.7 = 0.63 > 0.6): a single window test
pools several reports already, and the wrapper counts it against the teammate only far
in the tail (:attr:`~estimators.fused.FusedEKFBelief.SHIFT_EVIDENCE_P`). Evidence older
than ``window`` is forgotten, so a teammate that recovers regains the prior trust (0.8)
within ``window`` seconds, and more as consistent reports arrive.

:class:`ChiSquareTrust` is the baseline: a windowed chi-square test on the sum of NIS.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import ClassVar, Iterable

import numpy as np

from .fusion import chi2_bound, chi2_sf
from .kernels import combine_evidence
from .params import check_params
from .report_kernels import RULE_CHI2, RULE_DS, window_matrix, window_summary

__all__ = ["Mass", "combine", "combine_all", "discount", "pignistic", "evidence_from_nis",
           "evidence_from_localisation",
           "evidence_from_jump", "TrustParams", "EVIDENCE_KINDS", "SUMMARY_KINDS", "TrustAssessor", "ChiSquareTrust"]

EVIDENCE_KINDS = ("ball", "seen", "localisation", "jump", "tracks", "shift")
#: kinds whose every item already summarises the window (:class:`~estimators.shift.ShiftWindows`):
#: only the newest counts
SUMMARY_KINDS = ("shift",)
_KIND_INDEX = {kind: c for c, kind in enumerate(EVIDENCE_KINDS)}
_SUMMARY_MASK = np.array([kind in SUMMARY_KINDS for kind in EVIDENCE_KINDS])
_SUM_TOL = 1e-9  # a Mass may miss 1 by rounding this much (estimators.kernels.combine_evidence uses the same)
_TOTAL_CONFLICT = 1e-12  # 1 - K below this counts as total conflict


@dataclass(frozen=True)
class Mass:
    """A basic belief assignment on the frame {reliable, unreliable}.

    Attributes:
        reliable: m({reliable}).
        unreliable: m({unreliable}).
        unknown: m(Theta), the mass left uncommitted (ignorance).

    Each is >= 0 and they sum to 1 (within 1e-9).
    """

    reliable: float
    unreliable: float
    unknown: float
    VACUOUS: ClassVar[Mass]  # Mass(0, 0, 1): total ignorance, the identity of Dempster's rule

    def __post_init__(self) -> None:
        r, u, k = self.reliable, self.unreliable, self.unknown
        if (type(r) is float and type(u) is float and type(k) is float and 0.0 <= r < math.inf and 0.0 <= u < math.inf
                and 0.0 <= k < math.inf and abs(r + u + k - 1.0) <= _SUM_TOL):
            return  # the common case, checked without the generic number tests below
        values = (r, u, k)
        ok = all((type(v) is float or isinstance(v, numbers.Real)) and math.isfinite(v) and v >= 0 for v in values)
        if not ok or abs(sum(values) - 1.0) > _SUM_TOL:
            raise ValueError(f"invalid Mass: reliable={self.reliable!r}, unreliable={self.unreliable!r}, "
                             f"unknown={self.unknown!r} (each must be >= 0 and they must sum to 1)")


Mass.VACUOUS = Mass(0.0, 0.0, 1.0)


def _mass(r: float, u: float) -> Mass:
    """Mass(r, u, 1 - r - u) with rounding errors clipped."""
    r, u = min(max(r, 0.0), 1.0), min(max(u, 0.0), 1.0)
    return Mass(r, u, max(0.0, 1.0 - r - u))


def combine(a: Mass, b: Mass) -> Mass:
    """Dempster's rule of combination of two independent pieces of evidence.

    Raises:
        ValueError: total conflict (K = 1, e.g. certain "reliable" against certain "unreliable").
    """
    K = a.reliable * b.unreliable + a.unreliable * b.reliable  # K = m1(R) m2(U) + m1(U) m2(R)
    norm = 1.0 - K
    if norm <= _TOTAL_CONFLICT:
        raise ValueError(f"combine: total conflict (K=1) between {a} and {b}")
    r = a.reliable * b.reliable + a.reliable * b.unknown + a.unknown * b.reliable  # m(R) = sum_{A∩B=R} m1(A) m2(B)
    u = a.unreliable * b.unreliable + a.unreliable * b.unknown + a.unknown * b.unreliable
    return _mass(r / norm, u / norm)  # renormalised by 1 - K


def combine_all(masses: Iterable[Mass]) -> Mass:
    """Dempster's combination of any number of masses (VACUOUS for none); order does not matter."""
    out = Mass.VACUOUS
    for m in masses:
        out = combine(out, m)
    return out


def _count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an int, raising unless it is an integer (or integral number) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or value != int(value) or value < minimum:
        raise ValueError(f"{name}={value!r} (must be an integer >= {minimum})")
    return int(value)


def _unit(name: str, value: float) -> None:
    """Raise unless ``value`` is a finite number in [0, 1]."""
    if not (isinstance(value, numbers.Real) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name}={value!r} (must lie in [0, 1])")


def discount(m: Mass, alpha: float) -> Mass:
    """Shafer discounting by the source's reliability ``alpha`` in [0, 1].

    m'(A) = alpha m(A) for A = R, U; m'(Theta) = 1 - alpha (1 - m(Theta)). alpha = 1 keeps
    ``m``; alpha = 0 gives VACUOUS.
    """
    _unit("discount: alpha", alpha)
    return _mass(alpha * m.reliable, alpha * m.unreliable)


def pignistic(m: Mass) -> float:
    """Pignistic probability BetP(reliable) = m(R) + m(Theta) / 2."""
    return m.reliable + 0.5 * m.unknown


def evidence_from_nis(nis: float, dof: int, strength: float, *, low: float = 0.1, support: float = 0.9) -> Mass:
    """Evidence from one report's consistency with the receiver's own estimate.

    With p = chi2.sf(nis, dof) (uniform on [0, 1] for a consistent report):

    - p < ``low`` (inconsistent): m(U) = strength (1 - p / low), from 0 at the gate to
      ``strength`` for p -> 0;
    - p >= ``low`` (consistent): m(R) = strength support (p - low) / (1 - low). Consistent
      reports are slightly weaker evidence (``support`` < 1) than inconsistent ones,
      because a faulty teammate's reports also look consistent now and then when its
      covariance is large. The rest is m(Theta). The defaults were tuned on the simulated
      streams of ``tests/estimators/test_trust.py`` (a ramp in log p flags fewer
      consistent checks but detects a 1 m bias later).

    Args:
        nis: normalised innovation squared d' S^-1 d (>= 0; inf counts as p = 0).
        dof: its degrees of freedom (2 for a position).
        strength: largest mass a report may carry, in [0, 1].
        low: p-value below which a report counts against the teammate, in (0, 1).
        support: reliable mass of a perfectly consistent report relative to ``strength``, in [0, 1].
    """
    if not (isinstance(nis, numbers.Real) and nis >= 0):
        raise ValueError(f"evidence_from_nis: nis={nis!r} (must be >= 0)")
    dof = _count("evidence_from_nis: dof", dof)
    _unit("evidence_from_nis: strength", strength)
    _unit("evidence_from_nis: support", support)
    if not 0.0 < low < 1.0:
        raise ValueError(f"evidence_from_nis: low={low!r} (must lie in (0, 1))")
    p = chi2_sf(nis, dof)
    if p < low:
        return _mass(0.0, strength * (1.0 - p / low))
    return _mass(strength * support * (p - low) / (1.0 - low), 0.0)


def evidence_from_localisation(sigma: float, good: float = 0.15, bad: float = 0.6, strength: float = 0.3) -> Mass:
    """Evidence from the teammate's own reported localisation quality.

    With x = (sigma - good) / (bad - good): m(R) = strength clip(1 - 2x, 0, 1) and m(U) =
    strength clip(2x - 1, 0, 1), i.e. full ``strength`` on "reliable" at sigma <= good, on
    "unreliable" at sigma >= bad, and ignorance half-way. The default strength is low: a
    robot confidently localised on the mirrored half reports a small sigma.

    Args:
        sigma: reported position standard deviation (m), e.g. sqrt of the largest
            eigenvalue of its 2 x 2 position covariance.
        good: m; at or below it the report supports "reliable".
        bad: m (> good); at or above it the report supports "unreliable".
        strength: in [0, 1].
    """
    if not (isinstance(sigma, numbers.Real) and sigma >= 0):
        raise ValueError(f"evidence_from_localisation: sigma={sigma!r} (must be >= 0)")
    if not 0 <= good < bad:
        raise ValueError(f"evidence_from_localisation: good={good!r}, bad={bad!r} (need 0 <= good < bad)")
    _unit("evidence_from_localisation: strength", strength)
    x = (sigma - good) / (bad - good)
    return _mass(strength * min(max(1.0 - 2.0 * x, 0.0), 1.0), strength * min(max(2.0 * x - 1.0, 0.0), 1.0))


def evidence_from_jump(distance: float, allowed: float, strength: float = 0.6) -> Mass:
    """Evidence from how far the teammate's reported position moved between two of its messages.

    Up to ``allowed`` (walking speed x time between the messages + a margin, m) the move
    says nothing (VACUOUS); beyond it m(U) grows linearly to ``strength`` at 2 x allowed.

    Args:
        distance: m between the two reported positions.
        allowed: m (> 0).
        strength: in [0, 1].
    """
    if not (isinstance(distance, numbers.Real) and distance >= 0):
        raise ValueError(f"evidence_from_jump: distance={distance!r} (must be >= 0)")
    if not (isinstance(allowed, numbers.Real) and allowed > 0):
        raise ValueError(f"evidence_from_jump: allowed={allowed!r} (must be > 0)")
    _unit("evidence_from_jump: strength", strength)
    return _mass(0.0, strength * min(max((distance - allowed) / allowed, 0.0), 1.0))


@dataclass(frozen=True)
class TrustParams:
    """Tuning of :class:`TrustAssessor` (see the module doc for how the numbers interact).

    ``*_weight`` is the Shafer discount (in [0, 1]) applied to each kind's combined
    evidence; ``*_strength`` is the strength (in [0, 1]) the caller passes to the
    ``evidence_from_*`` function of that kind (:meth:`strength`).
    """

    window: float = 4.0  # s of evidence kept
    flag_threshold: float = 0.5  # a teammate is flagged (unreliable) when its trust < this
    prior_reliable: float = 0.6  # prior mass on "reliable" (the rest unknown): prior trust 0.8
    ball_weight: float = 0.9
    seen_weight: float = 0.9
    localisation_weight: float = 0.5
    jump_weight: float = 0.8
    tracks_weight: float = 0.6  # opponents are anonymous: association errors make this kind noisier
    ball_strength: float = 0.65
    seen_strength: float = 0.65
    localisation_strength: float = 0.3
    jump_strength: float = 0.6
    tracks_strength: float = 0.5
    shift_weight: float = 0.9
    shift_strength: float = 0.7  # 0.9 x 0.7 = 0.63 > prior_reliable: one strong window test flags

    def __post_init__(self) -> None:
        check_params(self, positive=("window",), unit=tuple(f for f in self.__dataclass_fields__ if f != "window"))
        if self.prior_reliable >= 1:
            raise ValueError(f"invalid TrustParams: prior_reliable={self.prior_reliable!r} (must be < 1)")

    def weight(self, kind: str) -> float:
        """The discount weight of an evidence kind."""
        return getattr(self, f"{_check_kind(kind)}_weight")

    def strength(self, kind: str) -> float:
        """The evidence strength to pass to that kind's ``evidence_from_*`` function."""
        return getattr(self, f"{_check_kind(kind)}_strength")


def _check_kind(kind: str) -> str:
    if kind not in EVIDENCE_KINDS:
        raise ValueError(f"unknown evidence kind {kind!r} (must be one of {EVIDENCE_KINDS})")
    return kind


class _PairWindows:
    """Timestamped items per (observer, teammate) pair over a sliding window, with a cached summary.

    Items older than ``window`` (time_item < time - window) are dropped when queried; the
    summary is recomputed only when an item was added or has expired since the last query.
    Query times are expected not to decrease between resets. The items are arrays
    (:mod:`estimators.report_kernels` documents them) of ``capacity`` items per pair to
    start with; a pair's items beyond that double the capacity (the same results: no
    item is ever dropped before it leaves the window). The summaries are compiled
    (:func:`~estimators.report_kernels.window_summary`, ``window_matrix``).

    Args:
        n_agents: number of robots.
        window: s of items kept.
        rule: ``RULE_DS`` (Dempster-Shafer masses, ``weights``, ``summary`` and ``prior`` of
            :func:`~estimators.kernels.combine_evidence`) or ``RULE_CHI2`` (NIS and dof
            items, flagged at ``min_samples`` items when their NIS sum exceeds
            ``bound(sum of dof)``).
        capacity: items per pair the arrays hold before they grow (>= 1).
    """

    def __init__(self, n_agents: int, window: float, rule: int, weights=None, summary=None, prior=None, bound=None,
                 min_samples: int = 1, capacity: int = 32) -> None:
        self.n_agents, self.window = _count("n_agents", n_agents), float(window)
        self.capacity = _count("capacity", capacity)
        self.rule, self._bound, self._min_samples = rule, bound, int(min_samples)
        self._weights = np.zeros(1) if weights is None else weights
        self._summary = np.zeros(1, dtype=bool) if summary is None else summary
        self._prior = np.zeros(3) if prior is None else prior
        self._bounds = np.zeros(1)
        self.reset()

    def reset(self) -> None:
        n, cap = self.n_agents, self.capacity
        self.times, self.codes = np.zeros((n, n, cap)), np.zeros((n, n, cap), dtype=np.int64)
        self.values, self.count = np.zeros((n, n, cap, 3)), np.zeros((n, n), dtype=np.int64)
        self.cache = np.full((n, n, 4), np.nan)  # summary (3) and valid until; NaN: none cached
        self.matrix_ = None  # (n, n, 2) the pairs' values of the last matrix() and until when, unless stale
        self.changes = 0  # matrix() calls whose values differed from the previous call's (the first one counts)
        # whether items may have been added since the last matrix() (add, or arrays() handed out), and the
        # earliest time a value of it is valid until: before it, with no item added, a call changes nothing
        self._added, self._until = True, -np.inf
        self.stale = np.zeros((n, n), dtype=bool)

    def pair(self, observer: int, teammate: int) -> tuple[int, int]:
        if type(observer) is int and type(teammate) is int and 0 <= observer < self.n_agents and 0 <= teammate < self.n_agents:
            return observer, teammate  # the common case (bools and numpy integers take the checks below)
        for name, i in (("observer", observer), ("teammate", teammate)):
            if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= i < self.n_agents:
                raise ValueError(f"{name}={i!r} (must be an agent index in 0..{self.n_agents - 1})")
        return int(observer), int(teammate)

    def arrays(self, room: int) -> tuple:
        """(times, codes, values, count, cache, stale) with room for ``room`` more items in
        every pair (0: as they are, for callers that check the room themselves)."""
        if room > 0:
            self.reserve(room)
        self._added = True
        return self.times, self.codes, self.values, self.count, self.cache, self.stale

    def reserve(self, extra: int) -> None:
        """Room for ``extra`` more items in every pair (the arrays grow when needed)."""
        need = int(self.count.max()) + extra
        if need > self.times.shape[2]:
            cap = self.times.shape[2]
            while cap < need:
                cap *= 2
            grow = cap - self.times.shape[2]
            self.times = np.concatenate([self.times, np.zeros(self.times.shape[:2] + (grow,))], axis=2)
            self.codes = np.concatenate([self.codes, np.zeros(self.codes.shape[:2] + (grow,), dtype=np.int64)], axis=2)
            self.values = np.concatenate([self.values, np.zeros(self.values.shape[:2] + (grow, 3))], axis=2)

    def add(self, key: tuple[int, int], time: float, code: int, r: float, u: float = 0.0, k: float = 0.0) -> None:
        i, j = key
        if i == j:
            raise ValueError(f"observer {i} cannot assess itself")
        if not math.isfinite(time):
            raise ValueError(f"time={time!r} (must be finite)")
        c = int(self.count[i, j])
        if c == self.times.shape[2]:
            self.reserve(1)
        self.times[i, j, c], self.codes[i, j, c] = time, code
        self.values[i, j, c] = r, u, k
        self.count[i, j] = c + 1
        self.cache[i, j, 3] = np.nan
        self.stale[i, j] = True
        self._added = True

    def _args(self, time: float) -> tuple:
        if self.rule == RULE_CHI2:  # the bounds of every dof sum a pair can reach
            top = int(self.codes.sum(axis=2).max())
            if top >= len(self._bounds):
                self._bounds = np.array([0.0] + [self._bound(d) for d in range(1, top + 1)])
        return (float(time), self.window, self.times, self.codes, self.values, self.count, self.cache)

    def _params(self) -> tuple:
        return (self.rule, self._weights, self._summary, self._prior, self._bounds, self._min_samples)

    def summary(self, key: tuple[int, int], time: float) -> np.ndarray | None:
        """The pair's cached summary row (4,) (recomputed when an item was added or has
        expired), or None where the Dempster-Shafer discount made an invalid mass."""
        i, j = key
        if window_summary(i, j, *self._args(time), *self._params()):
            return self.cache[i, j]
        return None

    def matrix(self, time: float, empty: float) -> tuple[np.ndarray | None, tuple[int, int]]:
        """((n, n) the value of every pair, recomputing only the pairs that gained an item or
        lost one to expiry since the last call; ``empty`` where no item was ever added) and
        (-1, -1); or (None, the first pair whose combination is invalid). No compiled call
        when nothing was added and no value has expired since the last call."""
        if self.matrix_ is None:
            self.matrix_ = np.empty((self.n_agents, self.n_agents, 2))
            self.matrix_[..., 0], self.matrix_[..., 1] = empty, np.inf
            self.changes += 1
        if self._added or time > self._until:
            ok, i, j, changed, self._until = window_matrix(*self._args(time), self.matrix_, self.stale, *self._params())
            self.changes += bool(changed)
            if not ok:
                return None, (int(i), int(j))
            self._added = False
        return self.matrix_[..., 0].copy(), (-1, -1)


def _combine_or_vacuous(masses) -> Mass:
    """Dempster's combination, or VACUOUS when the evidence totally conflicts (it cancels out)."""
    try:
        return combine_all(masses)
    except ValueError:
        return Mass.VACUOUS



class TrustAssessor:
    """Dempster-Shafer trust of every observer in each of its teammates (all observers of both teams at once).

    Query times must not decrease between resets: evidence that has left the window is dropped.

    Args:
        n_agents: number of robots (both teams); observers and teammates are indices 0..n-1.
        params: :class:`TrustParams` (defaults if None).
        capacity: evidence items per pair the window's arrays hold before they grow (the
            same results either way; :class:`~estimators.fused.FusedEKFBelief` passes a
            bound from the window and its senders' shortest interval).
    """

    def __init__(self, n_agents: int, params: TrustParams | None = None, capacity: int = 32) -> None:
        self.params = TrustParams() if params is None else params
        if not isinstance(self.params, TrustParams):
            raise TypeError(f"TrustAssessor: params must be a TrustParams, got {type(self.params).__name__}")
        self.prior = Mass(self.params.prior_reliable, 0.0, 1.0 - self.params.prior_reliable)
        self._weights = np.array([self.params.weight(kind) for kind in EVIDENCE_KINDS], dtype=float)
        self._prior = np.array([self.prior.reliable, self.prior.unreliable, self.prior.unknown], dtype=float)
        self._windows = _PairWindows(n_agents, self.params.window, RULE_DS, self._weights, _SUMMARY_MASK.copy(),
                                     self._prior, capacity=capacity)
        self.n_agents = self._windows.n_agents
        self._empty = pignistic(self._combine([]))

    def reset(self) -> None:
        """Forget all evidence."""
        self._windows.reset()

    def add(self, observer: int, teammate: int, kind: str, mass: Mass, time: float) -> None:
        """Record evidence of ``kind`` (one of EVIDENCE_KINDS) about ``teammate``, observed at ``time`` (s)."""
        if not isinstance(mass, Mass):
            raise TypeError(f"TrustAssessor.add: mass must be a Mass, got {type(mass).__name__}")
        self._windows.add(self._windows.pair(observer, teammate), time, _KIND_INDEX[_check_kind(kind)], mass.reliable,
                          mass.unreliable, mass.unknown)

    def _combine(self, items: list[tuple[str, Mass]]) -> Mass:
        """Each kind's evidence combined by Dempster's rule in time order (only the newest of
        a summary kind; a totally conflicting kind cancels to ignorance), discounted by its
        weight (:func:`discount`), then combined with the prior: the operations of
        :func:`combine_all` and :func:`discount` in their order, compiled
        (:func:`~estimators.kernels.combine_evidence`), so the same numbers bit for bit.
        (The windows call the same kernel on their arrays,
        :func:`~estimators.report_kernels.window_matrix`.)"""
        kinds = np.array([_KIND_INDEX[kind] for kind, _ in items], dtype=np.int64)
        masses = np.array([(m.reliable, m.unreliable, m.unknown) for _, m in items], dtype=float).reshape(-1, 3)
        r, u, k, fine = combine_evidence(kinds, masses, self._weights, _SUMMARY_MASK, self._prior)
        if not fine:  # a discount left a mass that does not sum to 1 (cannot happen for valid masses)
            raise ValueError(f"TrustAssessor: a discounted combination of {items!r} is not a valid Mass")
        return Mass(r, u, k)

    def _invalid(self, key: tuple[int, int]):
        w = self._windows
        items = [(EVIDENCE_KINDS[c], Mass(*m)) for c, m in zip(w.codes[key][:w.count[key]].tolist(),
                                                               w.values[key][:w.count[key]].tolist())]
        raise ValueError(f"TrustAssessor: a discounted combination of {items!r} is not a valid Mass")

    def mass(self, observer: int, teammate: int, time: float) -> Mass:
        """The combined mass (prior included) of the evidence of the last ``window`` seconds before ``time``."""
        key = self._windows.pair(observer, teammate)
        row = self._windows.summary(key, time)
        if row is None:
            self._invalid(key)
        return Mass(float(row[0]), float(row[1]), float(row[2]))

    def trust(self, observer: int, teammate: int, time: float) -> float:
        """BetP(reliable) of :meth:`mass`; the prior trust (1 + prior_reliable) / 2 without evidence."""
        return pignistic(self.mass(observer, teammate, time))

    def trust_matrix(self, time: float) -> np.ndarray:
        """(n, n) :meth:`trust` of every (observer, teammate) pair (the prior trust where no
        evidence was added, the diagonal included), recomputing only the pairs whose
        evidence changed since the last call."""
        values, key = self._windows.matrix(time, self._empty)
        if values is None:
            self._invalid(key)
        return values

    @property
    def matrix_changes(self) -> int:
        """How many :meth:`trust_matrix` calls since the last reset returned values other than
        the call before (the first counts): equal counts, equal matrices."""
        return self._windows.changes

    def evidence_arrays(self, room: int) -> tuple:
        """The window's arrays (times, codes, values, count, cache, stale; their layout in
        :mod:`estimators.report_kernels`), with room for ``room`` more items in every pair,
        for compiled producers of evidence (:func:`~estimators.report_kernels.keep_reports`)."""
        return self._windows.arrays(room)

    def flagged(self, observer: int, teammate: int, time: float) -> bool:
        """True when the trust is below ``params.flag_threshold``."""
        return self.trust(observer, teammate, time) < self.params.flag_threshold


class ChiSquareTrust:
    """Baseline: a teammate is flagged when the average NIS of its reports over the last `window` seconds
    exceeds the chi-square bound (prob) of that average.

    With n reports of d_1..d_n degrees of freedom in the window, the sum of their NIS is
    chi-square with sum d_i dof for a consistent teammate; it is flagged when n >=
    ``min_samples`` and sum NIS > chi2.ppf(prob, sum d_i) (the average above that bound / n),
    so a consistent teammate is flagged on about 1 - prob of the checks.

    Args:
        n_agents: number of robots (both teams).
        window: s of reports kept (> 0).
        prob: chi-square probability of the bound, in (0, 1).
        min_samples: fewest reports in the window for a test (>= 1).
        capacity: reports per pair the window's arrays hold before they grow (the same
            results either way).
    """

    def __init__(self, n_agents: int, window: float = 4.0, prob: float = 0.99, min_samples: int = 3,
                 capacity: int = 32) -> None:
        if not (isinstance(window, numbers.Real) and 0 < window < math.inf):
            raise ValueError(f"invalid ChiSquareTrust: window={window!r} (must be > 0 and finite)")
        if not (isinstance(prob, numbers.Real) and 0 < prob < 1):
            raise ValueError(f"invalid ChiSquareTrust: prob={prob!r} (must lie in (0, 1))")
        self.window, self.prob = float(window), float(prob)
        self.min_samples = _count("invalid ChiSquareTrust: min_samples", min_samples)
        self._windows = _PairWindows(n_agents, self.window, RULE_CHI2, bound=self._bound, min_samples=self.min_samples,
                                     capacity=capacity)
        self.n_agents = self._windows.n_agents

    def reset(self) -> None:
        """Forget all reports."""
        self._windows.reset()

    def add(self, observer: int, teammate: int, nis: float, dof: int, time: float) -> None:
        """Record one report's NIS (>= 0, inf allowed) with ``dof`` degrees of freedom at ``time`` (s)."""
        if not (isinstance(nis, numbers.Real) and nis >= 0):
            raise ValueError(f"ChiSquareTrust.add: nis={nis!r} (must be >= 0)")
        dof = _count("ChiSquareTrust.add: dof", dof)
        self._windows.add(self._windows.pair(observer, teammate), time, dof, float(nis))

    def _bound(self, dof: int) -> float:
        """chi2(prob, dof): a window of ``min_samples`` reports or more is flagged when the sum
        of their NIS exceeds it at the sum of their dof."""
        return chi2_bound(dof, self.prob)

    def flagged(self, observer: int, teammate: int, time: float) -> bool:
        """True when the windowed test rejects the teammate's consistency."""
        return bool(self._windows.summary(self._windows.pair(observer, teammate), time)[0] > 0.5)

    def evidence_arrays(self, room: int) -> tuple:
        """The window's arrays (times, codes, values, count, cache, stale; their layout in
        :mod:`estimators.report_kernels`), with room for ``room`` more items in every pair,
        for compiled producers of evidence (:func:`~estimators.report_kernels.keep_reports`)."""
        return self._windows.arrays(room)

    def trust(self, observer: int, teammate: int, time: float) -> float:
        """1.0 when consistent (or too few reports), 0.0 when flagged."""
        return 0.0 if self.flagged(observer, teammate, time) else 1.0

    def trust_matrix(self, time: float) -> np.ndarray:
        """(n, n) :meth:`trust` of every (observer, teammate) pair (1.0 where no report was
        added), recomputing only the pairs whose reports changed since the last call."""
        return self._windows.matrix(time, 1.0)[0]

    matrix_changes = TrustAssessor.matrix_changes
