"""The fused wrapper's receive-side kernels (estimators/report_kernels.py) against the Python
forms they replaced (tests/oracles.py), bit for bit."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest
from oracles import ShiftWindowsOracle, keep_report, row_message
from scipy.special import chdtrc, chdtri

import robocup_env
from estimators import FusedEKFBelief
from estimators.fusion import chi2_isf as py_isf
from estimators.report_kernels import EV_COLUMNS, EV_MASS, EV_NIS, EV_SHIFT, add_evidence, evidence_quantiles, jump_mass, localisation_mass
from estimators.shift import ShiftWindows, _shift_p
from estimators.trust import EVIDENCE_KINDS, TrustAssessor, evidence_from_jump, evidence_from_localisation, evidence_from_nis


def _triple(m):
    return m.reliable, m.unreliable, m.unknown


def test_evidence_masses_equal_the_python_functions():
    """The compiled localisation and jump masses, and the NIS and common-shift records
    turned into masses (scipy's tails around evidence_quantiles and add_evidence, as
    FusedEKFBelief._add_evidence does), are the floats of the one-at-a-time Python
    functions, in the windows in the records' order."""
    rng = np.random.default_rng(0)
    n = 2000
    kinds = rng.choice([EV_MASS, EV_NIS, EV_SHIFT], n)
    values = np.zeros((n, EV_COLUMNS))
    want = []
    for e, kind in enumerate(kinds):
        dof, items = int(rng.integers(1, 40)), int(rng.integers(1, 4))
        nis, total = rng.chisquare(dof) * rng.choice([0.1, 1.0, 10.0, 100.0]), rng.chisquare(2 * items) * rng.choice([1, 30])
        s, low = float(rng.uniform()), float(rng.choice([0.1, 0.01, 1e-9]))
        if kind == EV_MASS:
            m = evidence_from_jump(float(rng.uniform(0, 5)), 1.0, s)
            values[e, 1] = values[e, 3] = 1.0
            values[e, 7:] = _triple(m)
        elif kind == EV_NIS:
            m = evidence_from_nis(float(nis), dof, s, low=low)
            values[e, :7] = nis, dof, 0.0, 1.0, s, low, 0.0
        else:
            m = evidence_from_nis(py_isf(max(_shift_p(float(nis), float(total), items), 1e-300), 2), 2, s, low=low)
            values[e, :7] = nis, 2.0, total, 2.0 * items, s, low, items
        want.append(list(_triple(m)))
    a = TrustAssessor(2, capacity=4)
    win = a.evidence_arrays(n)
    tails = np.stack([chdtrc(values[:, 1], values[:, 0]), chdtrc(values[:, 3], values[:, 2])], axis=1)
    c = chdtri(2.0, evidence_quantiles(kinds, values, tails))
    args = (np.tile([0, 1], (n, 1)), np.zeros(n, dtype=np.int64), kinds, values, tails, c, chdtrc(2.0, c), 1.5)
    small = TrustAssessor(2, capacity=4).evidence_arrays(0)
    assert not add_evidence(*args, small) and not small[3].any()  # no room: nothing added
    assert add_evidence(*args, win)
    assert win[3][0, 1] == n and win[2][0, 1, :n].tolist() == want and (win[0][0, 1, :n] == 1.5).all()
    for _ in range(1000):
        s = float(rng.uniform())
        sigma = float(rng.uniform(0.0, 1.0))
        assert localisation_mass(sigma, 0.15, 0.6, s) == _triple(evidence_from_localisation(sigma, strength=s))
        dist, allowed = float(rng.uniform(0, 5)), float(rng.uniform(0.3, 2))
        assert jump_mass(dist, allowed, s) == _triple(evidence_from_jump(dist, allowed, s))


def test_shift_windows_equal_the_python_windows():
    """The array windows (from one item per pair, growing) test the same items as the
    Python lists they replaced, as reports arrive and leave the window."""
    rng = np.random.default_rng(1)
    w, o = ShiftWindows(3.0, n_agents=4, capacity=1), ShiftWindowsOracle(3.0)
    for step in range(300):
        i, j = (int(v) for v in rng.choice(4, 2, replace=False))
        k = int(rng.integers(1, 6))
        d = rng.normal(size=(k, 2)) + (1.0 if i == 0 else 0.0)
        S = rng.uniform(0.05, 0.3, k)[:, None, None] * np.eye(2)
        C = np.diag(rng.uniform(0.01, 0.1, 2))
        got, want = w.add(i, j, 0.1 * step, d, S, C), o.add(i, j, 0.1 * step, d, S, C)
        assert got.shift.tolist() == want.shift.tolist() and got.cov.tolist() == want.cov.tolist()
        assert (got.nis, got.total, got.items, got.p) == (want.nis, want.total, want.items, want.p)
    with pytest.raises(ValueError, match=r"ShiftWindows.add: observer=4 \(must be an agent index in 0..3\)"):
        w.add(4, 0, 0.0, d, S, C)


_STATE = ("rep_ok", "rep_time", "rep_pose", "rep_pose_cov", "rep_ball_ok", "rep_ball", "rep_ball_P", "rep_ball_seen",
          "rep_opp_n", "rep_opp_x", "rep_opp_P")


def _state(w):
    st = SimpleNamespace(**{k: getattr(w, k).copy() for k in _STATE})
    st.miss, st.new, st.opp_valid = w._miss.copy(), w._new.copy(), w._opp_valid.copy()
    st.prev = tuple(a.copy() for a in w._prev)
    st.assessor, st.shifts, st.evidence_added = copy.deepcopy(w.assessor), copy.deepcopy(w.shifts), w._evidence_added
    return st


def _window_items(arrays, count):
    """Each pair's items, as lists, of window arrays whose first axes are (n, n, capacity)."""
    return [[a[i, j, :count[i, j]].tolist() for a in arrays] for i in range(len(count)) for j in range(len(count))]


@pytest.mark.parametrize("overrides, kwargs", [({"faults.biased_agent": "blue_1", "faults.start_time": 2.0}, {}),
                                               ({}, {"assessment": "chi2"}), ({}, {"assessment": "none"})])
def test_keep_reports_equals_the_python_calls(overrides, kwargs):
    """Every step's reports kept and assessed in one compiled call leave the report arrays,
    the previous poses, the trust's and the common-shift windows and the evidence flag
    exactly as the per-report Python calls did (tests/oracles.py: keep_report), over a
    match with a biased robot (every kind of evidence of a report, the shift included)."""
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4, max_cycles=10 ** 6, **overrides), **kwargs)
    real, kinds, reports = w._keep_reports, set(), [0]

    def checked(kept, now):
        st = _state(w)
        for i, _, row in kept:
            keep_report(w, st, i, row_message(row), now)
        real(kept, now)
        got = _state(w)
        for k in (*_STATE, "miss", "new", "opp_valid"):
            assert np.array_equal(getattr(got, k), getattr(st, k)), k
        assert all(np.array_equal(a, b) for a, b in zip(got.prev, st.prev))
        assert got.evidence_added == st.evidence_added
        g, o = got.assessor.evidence_arrays(0), st.assessor.evidence_arrays(0)
        assert np.array_equal(g[3], o[3]) and np.array_equal(g[5], o[5]) and np.array_equal(g[4], o[4], equal_nan=True)
        assert _window_items(g[:3], g[3]) == _window_items(o[:3], o[3])
        g, o = got.shifts.arrays(0), st.shifts.arrays(0)
        assert np.array_equal(g[3], o[3]) and _window_items(g[:3], g[3]) == _window_items(o[:3], o[3])
        if w.assessment == "ds":
            codes, count = w.assessor.evidence_arrays(0)[1], w.assessor.evidence_arrays(0)[3]
            kinds.update(EVIDENCE_KINDS[c] for i in range(len(count)) for j in range(len(count))
                         for c in codes[i, j, :count[i, j]].tolist())
        reports[0] += len(kept)

    w._keep_reports = checked
    w.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(500):
        w.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in w.agents})
    assert reports[0] > 150
    if w.assessment == "ds":
        assert {"jump", "seen", "tracks", "shift"} <= kinds  # (no robot of this match is unsure enough for "localisation")


def test_full_windows_grow_with_the_same_results():
    """Trust and common-shift windows that start small fill up in a match: keep_reports
    and add_evidence then leave them to grow (doing nothing first), and every step's
    beliefs and trust equal those of windows started large enough."""
    import hashlib

    from replay import hash_beliefs

    def run(capacity):
        w = FusedEKFBelief(robocup_env.parallel_env(team_size=4, max_cycles=10 ** 6, **{"faults.biased_agent": "red_1"}))
        n = len(w.possible_agents)
        w.assessor = TrustAssessor(n, w.trust_params, capacity=capacity)
        w.shifts = ShiftWindows(w.shifts.window, n_agents=n, capacity=capacity)
        w.reset(seed=6)
        rng, out = np.random.default_rng(6), []
        for _ in range(300):
            w.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in w.agents})
            h = hashlib.sha256()
            hash_beliefs(h, w)
            out.append((h.hexdigest(), w.belief(w.possible_agents[5]).trust))
        return out, (w.assessor.evidence_arrays(0)[0].shape[2], w.shifts.arrays(0)[0].shape[2])

    small, grown = run(2)
    assert grown[0] > 2 and grown[1] > 17, grown
    large, kept = run(4096)
    assert kept == (4096, 4096)
    assert small == large
