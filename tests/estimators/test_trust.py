import numpy as np
import pytest
from scipy.stats import chi2

from estimators.trust import (
    EVIDENCE_KINDS,
    ChiSquareTrust,
    Mass,
    TrustAssessor,
    TrustParams,
    combine,
    combine_all,
    discount,
    evidence_from_jump,
    evidence_from_localisation,
    evidence_from_nis,
    pignistic,
)

# a teammate 1 m off, seen through a combined position sigma of 0.3 m per axis: its ball
# NIS is noncentral chi-square with 2 dof and noncentrality (1 / 0.3)^2
BIASED_LAMBDA = (1.0 / 0.3) ** 2


def _close(m: Mass, r: float, u: float, t: float, tol: float = 1e-12) -> None:
    assert (m.reliable, m.unreliable, m.unknown) == pytest.approx((r, u, t), abs=tol)


# ---- masses and Dempster's rule ----

def test_mass_validation():
    with pytest.raises(ValueError, match=r"invalid Mass: reliable=0.5, unreliable=0.6, unknown=0.0 \(each must be >= 0"):
        Mass(0.5, 0.6, 0.0)
    with pytest.raises(ValueError, match=r"invalid Mass: reliable=-0.1, unreliable=0.6, unknown=0.5"):
        Mass(-0.1, 0.6, 0.5)
    _close(Mass.VACUOUS, 0.0, 0.0, 1.0)
    assert Mass(0.2, 0.3, 0.5) == Mass(0.2, 0.3, 0.5)


def test_dempster_textbook_example():
    # m1 = (R 0.6, U 0.1, Theta 0.3), m2 = (R 0.2, U 0.5, Theta 0.3):
    # K = 0.6 * 0.5 + 0.1 * 0.2 = 0.32
    # R = (0.12 + 0.18 + 0.06) / 0.68, U = (0.05 + 0.03 + 0.15) / 0.68, Theta = 0.09 / 0.68
    m = combine(Mass(0.6, 0.1, 0.3), Mass(0.2, 0.5, 0.3))
    _close(m, 0.36 / 0.68, 0.23 / 0.68, 0.09 / 0.68)
    assert m.reliable == pytest.approx(0.529412, abs=1e-6) and m.unreliable == pytest.approx(0.338235, abs=1e-6)
    _close(combine(Mass(0.2, 0.5, 0.3), Mass(0.6, 0.1, 0.3)), 0.36 / 0.68, 0.23 / 0.68, 0.09 / 0.68)  # commutative


def test_dempster_identities_and_total_conflict():
    a, b, c = Mass(0.6, 0.1, 0.3), Mass(0.2, 0.5, 0.3), Mass(0.0, 0.4, 0.6)
    _close(combine(a, Mass.VACUOUS), 0.6, 0.1, 0.3)
    left, right = combine(combine(a, b), c), combine(a, combine(b, c))
    _close(left, right.reliable, right.unreliable, right.unknown)  # associative
    _close(combine_all([a, b, c]), left.reliable, left.unreliable, left.unknown)
    _close(combine_all([]), 0.0, 0.0, 1.0)
    # two simple supports of R: 1 - (1 - 0.5)(1 - 0.4)
    _close(combine(Mass(0.5, 0.0, 0.5), Mass(0.4, 0.0, 0.6)), 0.7, 0.0, 0.3)
    with pytest.raises(ValueError, match=r"combine: total conflict \(K=1\)"):
        combine(Mass(1.0, 0.0, 0.0), Mass(0.0, 1.0, 0.0))


def test_discount_and_pignistic():
    m = Mass(0.6, 0.1, 0.3)
    _close(discount(m, 1.0), 0.6, 0.1, 0.3)
    _close(discount(m, 0.0), 0.0, 0.0, 1.0)
    _close(discount(m, 0.5), 0.3, 0.05, 0.65)
    with pytest.raises(ValueError, match=r"discount: alpha=1.5 \(must lie in \[0, 1\]\)"):
        discount(m, 1.5)
    assert pignistic(m) == pytest.approx(0.75)
    assert pignistic(Mass.VACUOUS) == 0.5
    assert pignistic(Mass(0.0, 1.0, 0.0)) == 0.0 and pignistic(Mass(1.0, 0.0, 0.0)) == 1.0


# ---- evidence mappings ----

def test_evidence_from_nis_mapping():
    at_p = lambda p: chi2.isf(p, 2)  # noqa: E731
    _close(evidence_from_nis(at_p(0.05), 2, 0.6), 0.0, 0.3, 0.7, 1e-9)  # p = low / 2: half the strength
    _close(evidence_from_nis(1e6, 2, 0.6), 0.0, 0.6, 0.4, 1e-9)  # p -> 0: full strength
    _close(evidence_from_nis(at_p(0.55), 2, 0.6), 0.6 * 0.9 * 0.5, 0.0, 1 - 0.27, 1e-9)
    _close(evidence_from_nis(0.0, 2, 0.6), 0.54, 0.0, 0.46, 1e-9)  # p = 1: strength x support
    _close(evidence_from_nis(at_p(0.1), 2, 0.6), 0.0, 0.0, 1.0, 1e-9)  # at the threshold: nothing
    _close(evidence_from_nis(float("inf"), 3, 0.5), 0.0, 0.5, 0.5)
    _close(evidence_from_nis(chi2.isf(0.01, 3), 3, 1.0, low=0.02, support=1.0), 0.0, 0.5, 0.5, 1e-9)
    with pytest.raises(ValueError, match=r"evidence_from_nis: nis=-1.0 \(must be >= 0\)"):
        evidence_from_nis(-1.0, 2, 0.5)
    with pytest.raises(ValueError, match=r"evidence_from_nis: strength=2 \(must lie in \[0, 1\]\)"):
        evidence_from_nis(1.0, 2, 2)
    with pytest.raises(ValueError, match=r"evidence_from_nis: dof=0 \(must be an integer >= 1\)"):
        evidence_from_nis(1.0, 0, 0.5)


def test_evidence_from_localisation_and_jump():
    _close(evidence_from_localisation(0.1), 0.3, 0.0, 0.7)
    _close(evidence_from_localisation(0.375), 0.0, 0.0, 1.0)  # half-way between good and bad
    _close(evidence_from_localisation(0.4875), 0.0, 0.15, 0.85)
    _close(evidence_from_localisation(2.0, strength=0.5), 0.0, 0.5, 0.5)
    with pytest.raises(ValueError, match=r"good=0.5, bad=0.2 \(need 0 <= good < bad\)"):
        evidence_from_localisation(0.3, good=0.5, bad=0.2)
    _close(evidence_from_jump(0.3, 0.4), 0.0, 0.0, 1.0)
    _close(evidence_from_jump(0.6, 0.4), 0.0, 0.3, 0.7)
    _close(evidence_from_jump(5.0, 0.4), 0.0, 0.6, 0.4)
    with pytest.raises(ValueError, match=r"evidence_from_jump: allowed=0 \(must be > 0\)"):
        evidence_from_jump(1.0, 0)


# ---- parameters ----

def test_trust_params_validation():
    with pytest.raises(ValueError, match=r"invalid TrustParams: window=0 \(must be > 0\)"):
        TrustParams(window=0)
    with pytest.raises(ValueError, match=r"invalid TrustParams: ball_weight=1.5 \(must lie in \[0, 1\]\)"):
        TrustParams(ball_weight=1.5)
    with pytest.raises(ValueError, match=r"invalid TrustParams: flag_threshold=-0.1 \(must be >= 0\)"):
        TrustParams(flag_threshold=-0.1)
    with pytest.raises(ValueError, match=r"invalid TrustParams: prior_reliable=1.0 \(must be < 1\)"):
        TrustParams(prior_reliable=1.0)
    with pytest.raises(TypeError, match=r"invalid TrustParams: window='4' \(must be a number\)"):
        TrustParams(window="4")
    p = TrustParams()
    assert [p.weight(k) for k in EVIDENCE_KINDS] == [0.9, 0.9, 0.5, 0.8, 0.6, 0.9]
    assert p.strength("ball") == 0.65 and p.strength("localisation") == 0.3
    with pytest.raises(ValueError, match=r"unknown evidence kind 'odometry' \(must be one of \('ball', 'seen'"):
        p.weight("odometry")


def test_assessor_input_errors():
    a = TrustAssessor(4)
    with pytest.raises(ValueError, match="observer 2 cannot assess itself"):
        a.add(2, 2, "ball", Mass.VACUOUS, 0.0)
    with pytest.raises(ValueError, match=r"teammate=4 \(must be an agent index in 0..3\)"):
        a.trust(0, 4, 0.0)
    with pytest.raises(ValueError, match=r"unknown evidence kind 'balls'"):
        a.add(0, 1, "balls", Mass.VACUOUS, 0.0)
    with pytest.raises(TypeError, match="mass must be a Mass, got tuple"):
        a.add(0, 1, "ball", (0.0, 0.0, 1.0), 0.0)
    with pytest.raises(ValueError, match=r"n_agents=0 \(must be an integer >= 1\)"):
        TrustAssessor(0)


# ---- the Dempster-Shafer assessor ----

def test_assessor_prior_single_and_repeated_inconsistent_reports():
    a = TrustAssessor(3)
    assert a.trust(0, 1, 0.0) == pytest.approx(0.8)  # (1 + prior_reliable) / 2
    bad = evidence_from_nis(100.0, 2, a.params.strength("ball"))  # m(U) = 0.65, discounted by 0.9: 0.585
    a.add(0, 1, "ball", bad, 1.0)
    # prior (0.6, 0, 0.4) with (0, 0.585, 0.415): BetP = (1 - u)(1 + r0) / 2 / (1 - r0 u)
    assert a.trust(0, 1, 1.0) == pytest.approx(0.415 * 1.6 / 2 / (1 - 0.6 * 0.585), abs=1e-9)
    assert not a.flagged(0, 1, 1.0)
    assert a.trust(1, 0, 1.0) == pytest.approx(0.8) and a.trust(0, 2, 1.0) == pytest.approx(0.8)  # other pairs untouched
    a.add(0, 1, "ball", bad, 2.0)
    assert a.flagged(0, 1, 2.0)
    assert a.trust(0, 1, 2.0) < 0.4
    # the first report expires at 1 + window: the pair is back to one report, then to the prior
    assert a.trust(0, 1, 5.0) < 0.5 and not a.flagged(0, 1, 5.01)
    assert a.trust(0, 1, 6.01) == pytest.approx(0.8)


def test_assessor_combines_kinds_as_documented():
    a = TrustAssessor(2)
    ball, seen, loc = Mass(0.0, 0.5, 0.5), Mass(0.0, 0.4, 0.6), Mass(0.3, 0.0, 0.7)
    a.add(0, 1, "ball", ball, 0.0)
    a.add(0, 1, "ball", ball, 0.5)
    a.add(0, 1, "seen", seen, 0.5)
    a.add(0, 1, "localisation", loc, 0.7)
    p = a.params
    expected = combine_all([a.prior, discount(combine(ball, ball), p.ball_weight), discount(seen, p.seen_weight),
                            discount(loc, p.localisation_weight)])
    got = a.mass(0, 1, 1.0)
    _close(got, expected.reliable, expected.unreliable, expected.unknown)
    # one inconsistent ball and one inconsistent sighting together flag (two independent kinds)
    b = TrustAssessor(2)
    b.add(0, 1, "ball", evidence_from_nis(50.0, 2, 0.6), 0.0)
    assert not b.flagged(0, 1, 0.0)
    b.add(0, 1, "seen", evidence_from_nis(50.0, 2, 0.6), 0.0)
    assert b.flagged(0, 1, 0.0)


def test_total_conflict_within_a_kind_cancels_to_ignorance():
    a = TrustAssessor(2)
    a.add(0, 1, "jump", Mass(1.0, 0.0, 0.0), 0.0)
    a.add(0, 1, "jump", Mass(0.0, 1.0, 0.0), 0.0)
    _close(a.mass(0, 1, 0.0), 0.6, 0.0, 0.4)  # the prior alone


def test_trust_is_cached_until_evidence_is_added_or_expires():
    """A pair's summary is recomputed only when an item was added or one left the window:
    the cached summary says until when it holds (its oldest item's time + window)."""
    a = TrustAssessor(2)
    w = a._windows
    a.add(0, 1, "ball", Mass(0.0, 0.5, 0.5), 0.0)
    values = [a.trust(0, 1, 0.1 * k) for k in range(41)]  # 0 .. 4 s: the report is inside the window
    assert len(set(values)) == 1 and w.cache[0, 1, 3] == 4.0 and w.count[0, 1] == 1
    a.add(0, 1, "ball", Mass(0.0, 0.5, 0.5), 4.0)
    assert np.isnan(w.cache[0, 1, 3])  # an added item drops the cached summary
    a.trust(0, 1, 4.0)
    assert w.cache[0, 1, 3] == 4.0 and w.count[0, 1] == 2
    a.trust(0, 1, 4.05)  # expires the first report
    assert w.cache[0, 1, 3] == 8.0 and w.count[0, 1] == 1
    a.reset()
    assert a.trust(0, 1, 4.1) == pytest.approx(0.8) and w.count[0, 1] == 0


def _window_items(a, i, j):
    """(time, kind, Mass) of the pair's items held by ``a``'s window, in insertion order."""
    w = a._windows
    c = int(w.count[i, j])
    return [(t, EVIDENCE_KINDS[k], Mass(*m)) for t, k, m in zip(w.times[i, j, :c].tolist(), w.codes[i, j, :c].tolist(),
                                                               w.values[i, j, :c].tolist())]


def _ds_stream(a, rng, times, lam):
    """Ball reports at ``times`` with NIS ~ noncentral chi2(2, lam) (central for lam = 0)."""
    for t in times:
        nis = rng.noncentral_chisquare(2, lam) if lam > 0 else rng.chisquare(2)
        a.add(0, 1, "ball", evidence_from_nis(nis, 2, a.params.ball_strength), t)


def test_consistent_stream_keeps_trust():
    rng = np.random.default_rng(2024)
    a = TrustAssessor(2)
    trust = []
    for k in range(5000):  # a report each second, a check every control step (0.1 s)
        _ds_stream(a, rng, [float(k)], 0.0)
        trust += [a.trust(0, 1, k + 0.1 * j) for j in range(10)]
    trust = np.array(trust)
    assert trust.mean() >= 0.85
    assert np.median(trust) >= 0.85
    assert (trust >= 0.8).mean() >= 0.8
    assert (trust < a.params.flag_threshold).mean() < 0.005


def test_biased_teammate_is_flagged_within_three_reports():
    rng = np.random.default_rng(7)
    first = []
    for _ in range(600):
        a = TrustAssessor(2)
        n = 0
        while not a.flagged(0, 1, float(n - 1)) and n < 10:
            _ds_stream(a, rng, [float(n)], BIASED_LAMBDA)
            n += 1
        first.append(n)
    first = np.array(first)
    assert (first == 1).sum() == 0  # never on one report
    assert (first <= 3).mean() >= 0.95
    assert (first <= 4).mean() >= 0.99


def test_fault_after_a_consistent_period_and_recovery():
    rng = np.random.default_rng(9)
    detect, held, recovered = [], [], []
    for _ in range(200):
        a = TrustAssessor(2)
        _ds_stream(a, rng, np.arange(0.0, 10.0), 0.0)  # consistent until 9 s
        n = 99
        for i, t in enumerate(np.arange(10.0, 20.0)):  # faulty from 10 to 19 s
            _ds_stream(a, rng, [t], BIASED_LAMBDA)
            n = i + 1 if n == 99 and a.flagged(0, 1, t) else n
            if t >= 14.0:  # the consistent reports have left the window
                held += [a.flagged(0, 1, t + 0.1 * j) for j in range(10)]
        detect.append(n)
        _ds_stream(a, rng, np.arange(20.0, 30.0), 0.0)  # recovered from 20 s
        # from 19 s + window on only the recovered reports count: the same as a fresh assessor fed those
        fresh = TrustAssessor(2)
        for t, kind, mass in _window_items(a, 0, 1):
            fresh.add(0, 1, kind, mass, t)
        assert a.trust(0, 1, 23.01) == fresh.trust(0, 1, 23.01)
        recovered.append([a.trust(0, 1, t) for t in np.arange(23.1, 30.0, 0.1)])
    detect, recovered = np.array(detect), np.array(recovered)
    assert (detect <= 4).mean() >= 0.95  # the window still holds about 4 consistent reports at first
    assert (detect <= 6).mean() == 1.0
    assert np.mean(held) >= 0.97  # a teammate that stays faulty stays flagged
    assert recovered.mean() >= 0.85 and (recovered < 0.5).mean() < 0.01


# ---- the chi-square baseline ----

def test_chi_square_baseline_validation():
    with pytest.raises(ValueError, match=r"invalid ChiSquareTrust: prob=1.0 \(must lie in \(0, 1\)\)"):
        ChiSquareTrust(2, prob=1.0)
    with pytest.raises(ValueError, match=r"invalid ChiSquareTrust: window=0 \(must be > 0 and finite\)"):
        ChiSquareTrust(2, window=0)
    with pytest.raises(ValueError, match=r"invalid ChiSquareTrust: min_samples=0 \(must be an integer >= 1\)"):
        ChiSquareTrust(2, min_samples=0)
    with pytest.raises(ValueError, match=r"ChiSquareTrust.add: nis=-2.0 \(must be >= 0\)"):
        ChiSquareTrust(2).add(0, 1, -2.0, 2, 0.0)


def test_chi_square_baseline_bound_and_min_samples():
    b6, b7, b8, b4 = (chi2.ppf(0.99, k) for k in (6, 7, 8, 4))  # 16.81, 18.48, 20.09, 13.28
    c = ChiSquareTrust(2, prob=0.99, min_samples=3)
    c.add(0, 1, 30.0, 2, 0.0)
    c.add(0, 1, 30.0, 2, 1.0)
    assert not c.flagged(0, 1, 1.0) and c.trust(0, 1, 1.0) == 1.0  # too few reports
    c.add(0, 1, 0.0, 2, 2.0)
    assert c.flagged(0, 1, 2.0) and c.trust(0, 1, 2.0) == 0.0  # 60 > 16.81
    assert not c.flagged(1, 0, 2.0)  # pairs are directed
    d = ChiSquareTrust(2)
    for t, v in enumerate([5.0, 5.0, b6 - 10.0 - 1e-9]):
        d.add(0, 1, v, 2, float(t))
    assert not d.flagged(0, 1, 2.0)  # just inside the bound
    d.add(0, 1, 0.5, 1, 3.0)  # mixed dof: 17.31 over 7 dof < 18.48
    assert b6 + 0.5 < b7 and not d.flagged(0, 1, 3.0)
    d.add(0, 1, 5.0, 1, 3.5)  # 22.31 over 8 dof > 20.09
    assert b6 + 5.5 > b8 and d.flagged(0, 1, 3.5)
    assert d.flagged(0, 1, 4.01)  # the report at 0 s expired: 17.31 over 6 dof > 16.81
    assert b6 + 0.5 - 5.0 < b4 and not d.flagged(0, 1, 5.01)  # and the one at 1 s: 12.31 over 4 dof < 13.28


def _chi_stream(c, rng, k, lam):
    nis = rng.noncentral_chisquare(2, lam) if lam > 0 else rng.chisquare(2)
    c.add(0, 1, nis, 2, float(k))


@pytest.mark.parametrize("prob,low,high", [(0.99, 0.004, 0.02), (0.999, 0.0, 0.005)])
def test_chi_square_baseline_false_alarms(prob, low, high):
    rng = np.random.default_rng(31)
    c = ChiSquareTrust(2, prob=prob)
    flags = []
    for k in range(3000):
        _chi_stream(c, rng, k, 0.0)
        flags += [c.flagged(0, 1, k + 0.1 * j) for j in range(10)]
    # a consistent teammate is flagged on about 1 - prob of the checks
    assert low <= np.mean(flags) <= high


def test_chi_square_baseline_detects_and_recovers():
    rng = np.random.default_rng(32)
    first, recovered = [], []
    for _ in range(300):
        c = ChiSquareTrust(2)
        n = 0
        while not c.flagged(0, 1, float(n - 1)) and n < 10:
            _chi_stream(c, rng, n, BIASED_LAMBDA)
            n += 1
        first.append(n)
        for k in range(n, n + 10):  # consistent again from the next report
            _chi_stream(c, rng, k, 0.0)
        recovered.append(c.trust(0, 1, n - 1 + c.window + 0.01))  # the last biased report has expired
    first = np.array(first)
    assert first.min() == 3  # never before min_samples reports
    assert (first <= 3).mean() >= 0.95
    assert np.mean(recovered) >= 0.97
    c = ChiSquareTrust(2)
    for k in range(5):
        _chi_stream(c, rng, k, BIASED_LAMBDA * 4)
    assert c.flagged(0, 1, 4.0)
    for k in range(5, 9):
        c.add(0, 1, 2.0, 2, float(k))
    assert c.trust(0, 1, 8.01) == 1.0  # the biased reports are older than the window


def test_shift_evidence_counts_only_its_newest_summary():
    """Each "shift" item already pools the window (estimators.shift.ShiftWindows): only the
    newest counts, so a consistent window test clears an earlier inconsistent one, and one
    strongly inconsistent window test flags (0.9 x 0.7 = 0.63 > the prior's 0.6)."""
    p = TrustParams()
    a = TrustAssessor(3, p)
    bad, good = evidence_from_nis(40.0, 2, p.shift_strength), evidence_from_nis(0.5, 2, p.shift_strength)
    a.add(0, 1, "shift", bad, 1.0)
    assert a.flagged(0, 1, 1.0)
    _close(a.mass(0, 1, 1.0), *_as_tuple(combine(a.prior, discount(bad, p.shift_weight))), tol=1e-12)
    a.add(0, 1, "shift", good, 2.0)
    assert not a.flagged(0, 1, 2.0) and a.trust(0, 1, 2.0) > pignistic(a.prior)
    a.add(0, 1, "ball", bad, 2.0)  # other kinds still add up
    a.add(0, 1, "ball", bad, 2.5)
    assert a.flagged(0, 1, 2.5)


def _as_tuple(m: Mass) -> tuple[float, float, float]:
    return m.reliable, m.unreliable, m.unknown


def test_assessor_combination_equals_the_mass_functions_bit_for_bit():
    """The assessor combines in plain floats; the result equals, bit for bit, the
    documented rule written with ``combine_all``, ``discount`` and ``Mass`` (each kind's
    evidence in time order, the newest only of a summary kind, a totally conflicting kind
    cancelled to ignorance), on random streams of every kind."""
    from estimators.trust import SUMMARY_KINDS, _combine_or_vacuous
    rng = np.random.default_rng(5)
    for trial in range(300):
        a = TrustAssessor(3)
        items = []
        for t in np.sort(rng.uniform(0, 3, rng.integers(1, 25))):
            kind = EVIDENCE_KINDS[rng.integers(len(EVIDENCE_KINDS))]
            r, u = rng.uniform(0, 1, 2) * (rng.uniform(size=2) < 0.7)
            if trial % 10 == 0 and rng.uniform() < 0.3:
                r, u = (1.0, 0.0) if rng.uniform() < 0.5 else (0.0, 1.0)  # certain evidence: total conflicts
            m = Mass(float(r), float(u) * (1 - r), 1.0 - float(r) - float(u) * (1 - r))
            a.add(0, 2, kind, m, float(t))
            items.append((kind, m))
        kinds = []
        for kind in EVIDENCE_KINDS:
            ms = [m for k, m in items if k == kind]
            ms = ms[-1:] if kind in SUMMARY_KINDS else ms
            if ms:
                kinds.append(discount(_combine_or_vacuous(ms), a.params.weight(kind)))
        want = _combine_or_vacuous([a.prior, *kinds])
        got = a.mass(0, 2, 3.0)
        assert (got.reliable, got.unreliable, got.unknown) == (want.reliable, want.unreliable, want.unknown), trial
        matrix = a.trust_matrix(3.0)
        assert matrix[0, 2] == pignistic(want) and matrix[1, 2] == a.trust(1, 2, 3.0) == 0.8


def test_trust_matrix_follows_every_pair_through_added_and_expiring_evidence():
    """``trust_matrix`` recomputes only the pairs whose evidence changed, and equals
    :meth:`trust` of every pair at every query (both assessors), as evidence arrives and
    leaves the window."""
    rng = np.random.default_rng(12)
    ds, cs = TrustAssessor(4, TrustParams(window=2.0)), ChiSquareTrust(4, window=2.0, min_samples=1)
    for step in range(300):
        now = 0.1 * step
        if rng.uniform() < 0.3:
            i, j = (int(v) for v in rng.choice(4, 2, replace=False))
            nis = float(rng.chisquare(2) * (10 if rng.uniform() < 0.3 else 1))
            ds.add(i, j, "ball", evidence_from_nis(nis, 2, 0.65), now)
            cs.add(i, j, nis, 2, now)
        for a in (ds, cs):
            m = a.trust_matrix(now)
            assert m.tolist() == [[a.trust(i, j, now) for j in range(4)] for i in range(4)], step
    assert (ds.trust_matrix(now) < 0.8).any() and (cs.trust_matrix(29.9) == 0.0).any()


@pytest.mark.parametrize("capacity", [1, 32])
def test_windows_equal_the_python_windows_bit_for_bit(capacity):
    """The array windows (compiled summaries; from one item per pair, growing) give the
    masses, trusts, flags and trust matrices of the Python windows they replaced
    (``tests/oracles.py``), on random streams of evidence of every kind, with queries
    between the additions and items leaving the window."""
    from oracles import ChiSquareTrustOracle, TrustAssessorOracle
    rng = np.random.default_rng(3)
    params = TrustParams(window=3.0)
    ds, cs = TrustAssessor(5, params, capacity=capacity), ChiSquareTrust(5, window=3.0, capacity=capacity)
    ds_o, cs_o = TrustAssessorOracle(5, params), ChiSquareTrustOracle(5, window=3.0)
    flags = 0
    for step in range(600):
        now = 0.05 * step
        for _ in range(rng.poisson(1.5)):
            i, j = (int(v) for v in rng.choice(5, 2, replace=False))
            kind = EVIDENCE_KINDS[int(rng.integers(len(EVIDENCE_KINDS)))]
            nis = float(rng.chisquare(2) * (20 if rng.uniform() < 0.3 else 1))
            mass = evidence_from_nis(nis, 2, params.strength(kind))
            dof = int(rng.integers(1, 4))
            for a in (ds, ds_o):
                a.add(i, j, kind, mass, now)
            for a in (cs, cs_o):
                a.add(i, j, nis, dof, now)
        if step % 3 == 0:
            i, j = (int(v) for v in rng.choice(5, 2, replace=False))
            assert ds.mass(i, j, now) == ds_o.mass(i, j, now)
            assert cs.flagged(i, j, now) == cs_o.flagged(i, j, now)
        if step % 2 == 0:
            assert ds.trust_matrix(now).tolist() == ds_o.trust_matrix(now).tolist()
            got = cs.trust_matrix(now)
            assert got.tolist() == cs_o.trust_matrix(now).tolist()
            flags += int((got == 0.0).sum())
    assert flags > 0 and ds._windows.times.shape[2] >= 8  # some flags, and the arrays grew past one item


def test_matrix_changes_count_the_trust_matrices_that_changed(monkeypatch):
    """``matrix_changes`` steps exactly when ``trust_matrix`` returns other values than the
    call before (the first call counts): not for a later time that expires nothing, nor
    for evidence that leaves the value as it was (a teammate the chi-square test flags
    already); and the compiled windows are asked only when evidence came or a value expired."""
    import estimators.trust as trust_module
    kernel, calls = trust_module.window_matrix, [0]

    def counted(*args):
        calls[0] += 1
        return kernel(*args)

    monkeypatch.setattr(trust_module, "window_matrix", counted)
    for a, add, want in ((TrustAssessor(3, TrustParams(window=2.0)),
                          lambda a, t: a.add(0, 1, "seen", evidence_from_nis(30.0, 2, 0.8), t), [1, 1, 2, 2, 3, 4, 4]),
                         (ChiSquareTrust(3, window=2.0, min_samples=1), lambda a, t: a.add(0, 1, 30.0, 2, t),
                          [1, 1, 2, 2, 2, 3, 3])):
        seen, asked = [], []
        calls[0] = 0
        for t, evidence in ((0.0, False), (0.5, False), (1.0, True), (1.5, False), (1.6, True), (4.0, False), (4.5, False)):
            if evidence:
                add(a, t)
            m = a.trust_matrix(t).tolist()
            seen.append((a.matrix_changes, m))
            asked.append(calls[0])
        assert [c for c, _ in seen] == want, seen
        assert all((c - b == 1) == (m != n) for (b, n), (c, m) in zip(seen, seen[1:])), seen
        assert asked == [1, 1, 2, 2, 3, 4, 4]  # 1.5: nothing new or expired (valid until 3.0); 4.5: no evidence left
        a.reset()
        assert a.matrix_changes == 0
