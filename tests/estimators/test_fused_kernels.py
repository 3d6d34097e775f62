"""The fused wrapper's own kernels (radio, trust, assessment): bit for bit against their
numpy / Python forms (``tests/oracles.py``)."""

import numpy as np
import oracles

import robocup_env
from estimators import FusedEKFBelief, encode_message, kernels
from estimators.messages import encode_arrays


def test_send_due_equals_the_numpy_form():
    """``send_due`` (the send rule's priorities: ball events, pose events, heartbeats, the
    minimum interval) against the numpy code of ``SendPolicy.due`` it replaced, on random
    states with every priority present; NaN last times are set in place as numpy set them."""
    gen = np.random.default_rng(11)
    seen = set()
    for trial in range(200):
        N = 8
        last = np.where(gen.uniform(size=N) < 0.2, np.nan, gen.uniform(0, 12, N))
        told_pose, told_ok, told_ball = gen.uniform(-1, 1, (N, 2)), gen.uniform(size=N) < 0.7, gen.uniform(-1, 1, (N, 4))
        pose, ball_ok, ball = told_pose + gen.normal(0, 0.5, (N, 2)), gen.uniform(size=N) < 0.7, gen.uniform(-1, 1, (N, 4))
        pose = np.concatenate([pose, gen.uniform(-3, 3, (N, 1))], axis=1)
        A = gen.normal(0, 0.2, (N, 4, 4))
        ball_P = A @ A.swapaxes(1, 2)
        remaining = gen.integers(-2, 400, N)
        now = float(gen.uniform(5, 30))
        args = (told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, remaining, 4, 600.0, 1.0, 10.0, 0.6, 0.3)
        want, want_last = oracles.send_due(now, last, *args)
        got_last = last.copy()
        got = kernels.send_due(now, got_last, *args)
        assert got.tolist() == want.tolist() and np.array_equal(got_last, want_last), trial
        seen.update(got.tolist())
    assert seen == {0, 1, 2, 3}


def test_send_order_equals_the_python_loop():
    """``send_order`` (one call: the priorities, then who sends in which order within the
    budget and the pacing allowance) against ``send_due``'s numpy form and the Python loop
    of ``FusedEKFBelief._send`` it replaced, on random states where budgets run out and
    the pace holds robots back; ``SendPolicy.senders`` gives the same."""
    from estimators.sending import FusionParams, SendPolicy
    gen = np.random.default_rng(13)
    counts = np.zeros(3, dtype=int)  # trials with senders, with a due robot held back, with a team out of budget
    for trial in range(300):
        N, budget = 8, int(gen.integers(5, 60))
        policy = SendPolicy(N, FusionParams(), budget, 600.0)
        now = float(gen.uniform(1, 600))
        last = np.where(gen.uniform(size=N) < 0.2, np.nan, now - gen.uniform(0, 12, N))
        policy.last_time[:] = last
        policy.pose[:] = gen.uniform(-1, 1, (N, 2))
        policy.ball_ok[:] = gen.uniform(size=N) < 0.7
        policy.ball[:] = gen.uniform(-1, 1, (N, 4))
        pose = np.concatenate([policy.pose + gen.normal(0, 0.5, (N, 2)), gen.uniform(-3, 3, (N, 1))], axis=1)
        ball_ok, ball = gen.uniform(size=N) < 0.7, gen.uniform(-1, 1, (N, 4))
        ball_P = _covariances(gen, (N,), 4, 0.2)
        team = (np.arange(N) >= 4).astype(np.int64)
        left = gen.integers(-1, budget + 1, 2)
        radio = budget + int(gen.integers(0, 2))
        prio, want_last = oracles.send_due(now, last, policy.pose, policy.ball_ok, policy.ball, pose, ball_ok, ball, ball_P,
                                           left[team], 4, 600.0, 1.0, 10.0, 0.6, 0.3)
        want_left = left.copy()
        want = oracles.send_order(policy, now, prio, team, want_left, radio)
        got_left = left.copy()
        got = policy.senders(now, pose, ball_ok, ball, ball_P, team, got_left, radio)
        assert got.tolist() == want and got_left.tolist() == want_left.tolist(), trial
        assert np.array_equal(policy.last_time, want_last)
        counts += [len(want) > 0, len(want) < (prio > 0).sum(), (want_left <= 0).any()]
    assert (counts > 30).all(), counts


def _covariances(gen, shape, d, scale=1.0):
    A = gen.normal(size=(*shape, d, d)) * scale
    return A @ np.swapaxes(A, -1, -2) + 1e-3 * np.eye(d)


def _same(got, want):
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(np.signbit(got), np.signbit(want))  # signed zeros too


def test_shift_test_equals_the_numpy_form():
    """``shift_test`` (the common-shift test's statistics, with the robust drop of
    outliers) against the numpy code of ``common_shift_test`` it replaced, bit for bit,
    from 1 to 40 items (numpy's einsum and pairwise sums change order at 2 and 8 items),
    with outliers dropped, diagonal covariances (exact zeros) and scaled items."""
    from estimators.shift import OUTLIER_GATE
    gen = np.random.default_rng(4)
    drops = 0
    for trial in range(600):
        k = int(gen.integers(1, 41))
        S = _covariances(gen, (k,), 2, 10.0 ** gen.uniform(-2, 0))
        if trial % 5 == 0:
            S[:, 0, 1] = S[:, 1, 0] = 0.0
        d = gen.normal(size=(k, 2)) * np.sqrt(S[:, [0, 1], [0, 1]]) + gen.normal(size=2) * (trial % 3)
        d[gen.uniform(size=k) < 0.15] += gen.normal(0, 3, 2)  # wrong associations
        C = _covariances(gen, (), 2, 0.1)
        got = kernels.shift_test(d, S, C, OUTLIER_GATE)
        want = oracles.shift_test(d, S, C, OUTLIER_GATE)
        for g, w in zip(got, want):
            _same(g, w)
        drops += got[4] < k
    assert drops > 50


def test_report_evidence_equals_the_numpy_form():
    """``report_evidence`` (the checks of one report: "seen", "tracks" and the common-shift
    items) against the numpy code of ``FusedEKFBelief._assess_seen``, ``_assess_mates_seen``
    and ``_assess_shift`` it replaced, bit for bit, on random scenes where every check and
    every kind of item occurs."""
    gen = np.random.default_rng(6)
    N, K = 8, 7
    counts = np.zeros(4, dtype=int)  # seen asked, mates compared, items, ball items
    for trial in range(400):
        i, j = (int(v) for v in gen.choice(N, 2, replace=False))
        M = int(gen.integers(0, 7))
        loc_x = np.concatenate([gen.uniform(-2, 2, (N, 2)), gen.uniform(-np.pi, np.pi, (N, 1))], axis=1)
        centre = loc_x[i, :2].copy()

        def near(n, centre=centre):
            return centre + gen.uniform(-2.5, 2.5, (n, 2))

        pose = np.concatenate([near(1)[0], gen.uniform(-np.pi, np.pi, 1)])
        args = (i, j, 10.0, float(gen.uniform(8, 10)), pose, _covariances(gen, (), 3, 0.2), near(M),
                _covariances(gen, (M,), 2, 0.2), gen.integers(-1, 2, M).astype(np.int64), loc_x,
                _covariances(gen, (N,), 3, 0.1), gen.uniform(-1, 1, N), gen.uniform(size=(N, N)) < 0.7,
                gen.uniform(size=(N, N)) < 0.7, gen.uniform(size=(N, N)) < 0.8,
                np.concatenate([near(N * N).reshape(N, N, 2), np.zeros((N, N, 1))], axis=2),
                _covariances(gen, (N, N), 3, 0.2), gen.uniform(7, 10, (N, N)),
                gen.uniform(size=(N, K)) < 0.8, gen.uniform(size=(N, K)) < 0.8, gen.integers(-1, 2, (N, K)),
                gen.uniform(0, 1.5, (N, K)), near(N * K).reshape(N, K, 2), _covariances(gen, (N, K), 2, 0.2),
                bool(gen.uniform() < 0.7), float(gen.uniform(8.5, 10)),
                np.concatenate([near(1)[0], gen.normal(0, 0.3, 2)]), _covariances(gen, (), 4, 0.2),
                bool(gen.uniform() < 0.8), np.concatenate([near(1)[0], gen.normal(0, 0.3, 2)]),
                _covariances(gen, (), 4, 0.2), 0.25, 1.0, 0.35 * 1.04, 0.7 * 5.0, 1.5, bool(gen.uniform() < 0.9),
                bool(gen.uniform() < 0.9), 2.0, 0.15 ** 2, 2.0)
        got = kernels.report_evidence(*args)
        want = oracles.report_evidence(*args)
        assert got[:4] == want[:4], trial
        for g, w in zip(got[4:], want[4:]):
            _same(g, w)
        counts += [got[0] >= 0, got[2] > 0, len(got[4]) > 0, len(got[4]) > 0 and args[24]]
    assert (counts > 40).all(), counts


def test_merge_reports_equals_the_numpy_form():
    """``merge_reports`` (each teammate's reported robots predicted as a random walk, then
    merged by gated assignment and covariance intersection) against the numpy code of
    ``FusedEKFBelief._reported_opponents`` (``random_walk_position``, ``merge_track_sets``),
    bit for bit, with clusters of one to four sources; a set beyond the compiled
    assignment's size is refused (the wrapper then uses scipy's)."""
    from estimators.fusion import merge_track_sets, random_walk_position
    gen = np.random.default_rng(9)
    merged = 0
    for _ in range(300):
        S = int(gen.integers(1, 5))
        truth = gen.uniform(-3, 3, (int(gen.integers(1, 6)), 2))
        sizes = gen.integers(0, len(truth) + 2, S)
        sizes[0] = max(sizes[0], 1)
        x = np.concatenate([truth[gen.integers(0, len(truth), k)] + gen.normal(0, 0.3, (k, 2)) for k in sizes])
        P = _covariances(gen, (len(x),), 2, 0.25)
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        dt = gen.uniform(0, 2, S)
        got = kernels.merge_reports(x, P, start, dt, 0.25, 9.21)
        sets = [(*random_walk_position(x[a:b], P[a:b], float(t), 0.25), np.full(b - a, float(t)))
                for a, b, t in zip(start[:-1], start[1:], dt)]
        want = merge_track_sets(sets, rule="ci")[:3] if S > 1 else sets[0]
        assert got[3]
        for g, w in zip(got[:3], want):
            _same(g, w)
        merged += len(got[0]) < len(x)
    assert merged > 100
    big = np.tile(np.arange(9.0)[:, None], (2, 2))
    assert not kernels.merge_reports(big, np.tile(np.eye(2), (18, 1, 1)), np.array([0, 9, 18]), np.zeros(2), 0.25, 9.21)[3]


def test_large_reported_sets_are_merged_by_scipys_assignment():
    """A receiver whose teammates report more robots than the compiled assignment takes
    (two sets of 10) gets the merge of ``merge_track_sets`` (scipy's assignment)."""
    import robocup_env
    from estimators import FusedEKFBelief
    from estimators.fusion import merge_track_sets, random_walk_position
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4))
    w.reset(seed=0)
    gen = np.random.default_rng(2)
    truth = gen.uniform(-4, 4, (10, 2))
    sets = []
    for j, t in ((1, 3.0), (2, 3.4)):
        x, P = truth + gen.normal(0, 0.1, (10, 2)), _covariances(gen, (10,), 2, 0.1)
        w.rep_ok[0, j], w.rep_time[0, j], w.rep_opp_n[0, j] = True, t, 10
        w.rep_opp_x[0, j, :10], w.rep_opp_P[0, j, :10] = x, P
        sets.append((*random_walk_position(x, P, 3.4 - t, w.fusion_params.walk_sigma), np.full(10, 3.4 - t)))
    w._opp_valid[:] = False
    w._merge_reported(w._mate)
    want = merge_track_sets(sets, rule="ci")
    k = w._set_n[0]
    assert k == len(want[0]) and 10 <= k < 20 and w._set_t[0] == 3.4
    for got, ref in zip((w._set_x[0, :k], w._set_P[0, :k], w._set_age[0, :k]), want):
        _same(got, ref)


def test_ball_evidence_equals_the_numpy_form():
    """``ball_evidence`` (the leave-one-out NIS of the new reports of a slow, recently seen
    ball) against the numpy code of ``FusedEKFBelief._assess_balls`` it replaced, bit for bit."""
    gen = np.random.default_rng(13)
    N, used = 8, 0
    for _ in range(100):
        x = np.concatenate([gen.normal(0, 0.5, (N, N, 2)), gen.normal(0, 0.4, (N, N, 2))], axis=2)
        age, ok = gen.uniform(0, 1.5, (N, N)), gen.uniform(size=(N, N)) < 0.6
        own_P, rep_P = _covariances(gen, (N,), 4, 0.3), _covariances(gen, (N, N), 4, 0.3)
        new, rep_ok = gen.uniform(size=(N, N)) < 0.3, gen.uniform(size=(N, N)) < 0.7
        args = (x, age, ok, own_P, rep_P, new, rep_ok, 0.5, 1.0)
        got, want = kernels.ball_evidence(*args), oracles.ball_evidence(*args)
        _same(got[0], want[0])
        assert got[1].tolist() == want[1].tolist()
        used += got[1].sum()
    assert used > 50


def test_team_fusion_equals_team_ball_and_the_numpy_masks():
    """``team_fusion`` (the held and usable reports, ``team_ball``, its sources written in
    place, whether the team ball is precise enough for the belief) against the numpy lines
    of ``FusedEKFBelief._fuse`` around ``team_ball`` it replaced, bit for bit."""
    gen = np.random.default_rng(14)
    N = 8
    counts = np.zeros(3, dtype=int)  # balls in the belief, balls existing but too vague, steps with a new report
    for _ in range(100):
        own_exists, own_age = gen.uniform(size=N) < 0.6, gen.uniform(0, 3, N)
        own_x, own_P = gen.normal(size=(N, 4)) * 0.5, _covariances(gen, (N,), 4, 0.3)
        rep_ok, usable, rep_seen = gen.uniform(size=(N, N)) < 0.5, gen.uniform(size=(N, N)) < 0.8, gen.uniform(-1, 5, (N, N))
        rep_x, rep_P = gen.normal(size=(N, N, 4)) * 0.5, _covariances(gen, (N, N), 4, 0.3)
        trust = np.where(gen.uniform(size=(N, N)) < 0.2, np.nan, gen.uniform(0, 1, (N, N)))
        new = gen.uniform(size=(N, N)) < 0.02
        floats = np.array([5.0, 4.0, 2.0, 9.21, float(gen.uniform(0.3, 1.2))])
        want, want_src = oracles.team_fusion(own_exists, own_age, own_x, own_P, rep_ok, usable, rep_seen, rep_x, rep_P, trust,
                                             new, floats)
        src = (np.full((N, N, 4), np.nan), np.full((N, N), np.nan), np.zeros((N, N), dtype=bool))
        got = kernels.team_fusion(own_exists, own_age, own_x, own_P, rep_ok, usable, rep_seen, rep_x, rep_P, trust, new,
                                  floats, *src)
        for g, w in zip((*got[:4], *src), (*want[:4], *want_src)):
            _same(g, w)
        assert got[4] == want[4]
        exists = kernels.team_ball(own_exists, own_age, own_x, own_P, rep_ok & usable, rep_seen, rep_x, rep_P, trust,
                                   *floats[:4])[3]
        counts += [got[0].sum(), (exists & ~got[0]).sum(), got[4]]
    assert (counts > 20).all(), counts


def test_message_fields_give_the_bytes_of_the_python_message():
    """Every robot's message at every step of a 4 v 4 match (``_message_fields``: the
    compiled ``message_rows`` picks and orders the reported robots, ``encode_arrays``
    packs them) against the TeamMessage the Python code built and ``encode_message``:
    the same robots in the same order, the same bytes."""
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4))
    gen = np.random.default_rng(3)
    w.reset(seed=3)
    robots = 0
    for step in range(120):
        w.step({a: gen.uniform(-1, 1, 4).astype(np.float32) for a in w.agents})
        now = float(w.picture.time)
        for i in range(len(w.possible_agents)):
            fields = w._message_fields(i, now)
            msg = oracles.fused_message(w, i, now)
            pos, cov, team, ident = fields[-4:]
            assert pos.tolist() == [r.position.tolist() for r in msg.robots] and team.tolist() == [r.team for r in msg.robots]
            assert cov.tolist() == [r.cov.tolist() for r in msg.robots] and ident.tolist() == [r.ident for r in msg.robots]
            assert encode_arrays(*fields) == encode_message(msg), (step, i)
            robots += len(msg.robots)
    assert robots > 1500


def test_fused_rows_equal_picture_rows_then_fused_picture():
    """``fused_rows`` (one call: the receivers' track rows, the masks of the reports held
    and used, the team picture's other robots) against the two calls and numpy masks of
    ``FusedEKFBelief._picture`` it replaced, at every step of a 4 v 4 match with a biased
    robot (reports distrusted) and a ghost."""
    from estimators.fusion import chi2_bound
    from estimators.stages import fused_rows, picture_rows
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4, **{"faults.biased_agent": "blue_1", "faults.ghost_agent": "red_0"}))
    gen = np.random.default_rng(5)
    w.reset(seed=5)
    fp, rows = w.fusion_params, 0
    for step in range(150):
        w.step({a: gen.uniform(-1, 1, 4).astype(np.float32) for a in w.agents})
        usable, tb, t = w._team["usable"], w.tracks, float(w.picture.time)
        known = w._mate & w.rep_ok
        own = picture_rows(tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, tb.age)
        want = kernels.fused_picture(known & usable, w.rep_pose, w.rep_pose_cov, w.rep_time, t, fp.walk_sigma,
                                     fp.track_sigma ** 2, w._names_reliable, *own, w._set_n, w._set_x, w._set_P, w._set_age,
                                     w._set_t, w.localizer.x, known, 2.0, chi2_bound(2, fp.gate_prob))
        f = np.array([t, fp.walk_sigma, fp.track_sigma ** 2, float(w._names_reliable), 2.0, chi2_bound(2, fp.gate_prob)])
        got = fused_rows(w._mate, w.rep_ok, usable, tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, tb.age,
                         w.rep_pose, w.rep_pose_cov, w.rep_time, w._set_n, w._set_x, w._set_P, w._set_age, w._set_t,
                         w.localizer.x, f)
        for g, x in zip(got, want):
            _same(g, x)
        assert np.array_equal(got[0], w.picture.owner) and np.array_equal(got[3], w.picture.mean), step
        rows += len(got[0]) - len(own[0])
    assert rows > 500  # reported robots added to the receivers' own


def test_drop_missed_equals_the_python_loop():
    """``drop_missed`` (the "should have seen it" check, then the reports missed too often
    dropped in place) against the Python loop of ``FusedEKFBelief._report_misses`` around
    ``report_misses`` it replaced: the same misses, the same reports dropped and the same
    evidence rows in the same order, on random scenes where balls are seen, missed, hidden
    and dropped with and without a recent sighting."""
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4))
    cols, N, K = w._mate_cols, 8, 6
    gen = np.random.default_rng(9)
    counts = np.zeros(3, dtype=int)  # rows dropped, of them recent, misses counted up
    for _ in range(300):
        poses = np.concatenate([gen.uniform(-2, 2, (N, 2)), gen.uniform(-np.pi, np.pi, (N, 1))], axis=1)
        heads = gen.uniform(-0.5, 0.5, N)
        ahead = poses[:, None, 2:] + heads[:, None, None] + gen.normal(0, 0.4, (N, N, 1))
        dist = gen.uniform(0.3, 3.5, (N, N, 1))
        rep_ball = np.concatenate([poses[:, None, :2] + dist * np.concatenate([np.cos(ahead), np.sin(ahead)], axis=-1),
                                   gen.normal(0, 0.3, (N, N, 2))], axis=-1)
        rep_P = np.tile(np.eye(4), (N, N, 1, 1)) * gen.uniform(0.001, 0.2, (N, N, 1, 1))
        rep_ok, rep_seen = gen.uniform(size=(N, N)) < 0.6, gen.uniform(0, 10, (N, N))
        own_x = rep_ball[np.arange(N), cols[:, 0]] + gen.normal(0, 0.3, (N, 4))
        own_P, updated, exists = np.tile(np.eye(4), (N, 1, 1)) * 0.01, gen.uniform(size=N) < 0.5, gen.uniform(size=N) < 0.7
        miss = gen.integers(0, 4, (N, N))
        mean, alive = gen.uniform(-3, 3, (N, K, 2)), gen.uniform(size=(N, K)) < 0.4
        floats = np.array([*w._expected_view(), 9.21, 8.0, 1.5])
        want_ok, want_miss = rep_ok.copy(), miss.copy()
        want = oracles.drop_missed(want_ok, rep_ball, rep_P, rep_seen, cols, own_x, own_P, updated, exists, want_miss, poses,
                                   heads, mean, alive, floats, 4)
        got = kernels.drop_missed(rep_ok, rep_ball, rep_P, rep_seen, cols, own_x, own_P, updated, exists, miss, poses, heads,
                                  mean, alive, floats, 4)
        assert [tuple(r) for r in got.tolist()] == want
        assert np.array_equal(rep_ok, want_ok) and np.array_equal(miss, want_miss)
        counts += [len(want), sum(r[2] for r in want), (want_miss > 0).sum()]
    assert (counts > 100).all(), counts


def test_age_reports_equals_drop_missed_then_propagate_reports():
    """``age_reports`` (``FusedEKFBelief._age_reports``: the "should have seen it" drop on
    camera frames, then the reported and told balls propagated) against the two compiled
    calls of ``_report_misses`` and ``_propagate_reports`` it replaced, bit for bit and in
    place, at every step of a 4 v 4 match with a ghost (reports dropped), again with the
    frames and the first step left out, and with the reports held (whose senders may
    touch a ball) inverted, which changes the result at times."""
    w = FusedEKFBelief(robocup_env.parallel_env(team_size=4, **{"faults.ghost_agent": "red_0"}))
    gen = np.random.default_rng(15)
    w.reset(seed=15)
    state = ("rep_ball_ok", "rep_ball", "rep_ball_P", "_miss")
    counts = np.zeros(3, dtype=int)  # reports dropped, reports propagated, results changed by the reports held
    for step in range(400):
        w.step({a: gen.uniform(-1, 1, 4).astype(np.float32) for a in w.agents})
        t = float(w.picture.time) + w.config.dt
        before = {k: getattr(w, k).copy() for k in state}
        told = [a.copy() for a in (w.sender.ball, w.sender.ball_P)]
        results = []
        for check, time, known in ((True, t, w.rep_ok), (False, t, w.rep_ok), (True, 0.0, w.rep_ok), (True, t, ~w.rep_ok)):
            want = oracles.age_reports(w, time, check, w.config.dt, known)
            want_state = [getattr(w, k).copy() for k in state] + [w.sender.ball.copy(), w.sender.ball_P.copy()]
            for k in state:
                getattr(w, k)[:] = before[k]
            w.sender.ball[:], w.sender.ball_P[:] = told
            f, ints = w._age_floats, w._age_ints
            f[4], ints[1], ints[2] = time, check, time > 0
            got = kernels.age_reports(w.rep_ball_ok, w.rep_ball, w.rep_ball_P, w.rep_ball_seen, w.rep_pose, known,
                                      w._mate_cols, w.balls.x, w.balls.P, w.balls.updated, w.balls.exists, w._miss,
                                      w.localizer.x, w._heads, w.tracks.mean, w.tracks.alive, w.sender.ball_ok,
                                      w.sender.ball, w.sender.ball_P, f, *w._roll, ints)
            assert got.tolist() == want.tolist(), step
            for g, x in zip([getattr(w, k) for k in state] + [w.sender.ball, w.sender.ball_P], want_state):
                _same(g, x)
            results.append((got, want_state))
            for k in state:  # leave the wrapper as its own step left it
                getattr(w, k)[:] = before[k]
            w.sender.ball[:], w.sender.ball_P[:] = told
        counts += [len(results[0][0]), before["rep_ball_ok"].sum(),
                   any(not np.array_equal(a, b) for a, b in zip(results[0][1], results[3][1]))]
    assert counts[0] > 5 and counts[1] > 1000 and counts[2] > 1, counts


def test_merge_changed_equals_the_numpy_masks_around_merge_stale():
    """``merge_changed`` (which receivers' merged reported robots are stale, their merge,
    the bookkeeping of what they were merged from) against the numpy masks of
    ``FusedEKFBelief._merge_reported`` around ``merge_stale`` it replaced, in place and bit
    for bit: receivers invalidated by a report, by a change of trust, or neither."""
    gen = np.random.default_rng(12)
    N, R = 8, 15
    mate = (np.arange(N)[:, None] < 4) == (np.arange(N)[None, :] < 4)
    np.fill_diagonal(mate, False)
    rep_n = gen.integers(0, 4, (N, N))
    rep_x, rep_P = gen.uniform(-3, 3, (N, N, R, 2)), _covariances(gen, (N, N, R), 2, 0.2)
    rep_time = gen.uniform(0, 5, (N, N))
    state = [np.zeros(N, dtype=np.int64), np.zeros((N, R * N, 2)), np.zeros((N, R * N, 2, 2)), np.zeros((N, R * N)), np.zeros(N)]
    valid, opp_mates = np.zeros(N, dtype=bool), np.zeros((N, N), dtype=bool)
    merged = 0
    for _ in range(200):
        usable = gen.uniform(size=(N, N)) < 0.85
        valid &= gen.uniform(size=N) < 0.7
        want = [a.copy() for a in (valid, opp_mates, *state)]
        left_want = oracles.merge_changed(mate, usable, want[0], want[1], rep_n, rep_x, rep_P, rep_time, 0.25, 9.21, *want[2:])
        got = [a.copy() for a in (valid, opp_mates, *state)]
        left = kernels.merge_changed(mate, usable, got[0], got[1], rep_n, rep_x, rep_P, rep_time, 0.25, 9.21, *got[2:])
        assert left.tolist() == left_want.tolist()
        for g, w in zip(got, want):
            _same(g, w)
        merged += int((got[2] != state[0]).any())
        valid, opp_mates, state = got[0], got[1], got[2:]
    assert merged > 100
