"""The estimators' numba kernels: bit for bit against their numpy oracles, and compiled
once (a match after warm-up compiles nothing new)."""

import os
import subprocess
import sys

import numpy as np
import oracles
import pytest
from numba import config, njit
from oracles import associate, ball_propagate, batch_detection_to_field, encode_picture, walk_command

import estimators.codec_kernels as codec_kernels
import estimators.mean_stages as mean_stages
import estimators.report_kernels as report_kernels
import estimators.stages as stages
import robocup_env
from estimators import BeliefArrays, BeliefLayout, EKFBelief, FusedEKFBelief, MeanFusionBelief, kernels, linalg, models, vector_kernels
from estimators.ball import BallParams, BallTracker
from estimators.bank import bank_update_grouped, bank_update_position, symmetrize
from estimators.localization import SelfLocalizer
from estimators.percepts import read_percepts
from robocup_env import RoboCupConfig
from robocup_env import kernels as env_kernels
from robocup_env.geometry import wrap_angle


def _covariances(gen, n, d, scale=1.0):
    A = gen.normal(size=(n, d, d)) * scale
    return A @ A.swapaxes(-1, -2) + 1e-3 * np.eye(d)


def test_matrix_products_reproduce_numpy_bit_for_bit():
    """numpy's @ (OpenBLAS: fused multiply-adds) for the shapes the filters use."""
    gen = np.random.default_rng(0)
    for n, k, m in [(3, 3, 3), (4, 4, 4), (2, 3, 3), (2, 3, 2), (4, 2, 2), (2, 2, 2), (4, 4, 2)]:
        A, B = gen.normal(size=(n, k)), gen.normal(size=(k, m))
        out = np.empty((n, m))
        linalg.mm(A, B, out)
        np.testing.assert_array_equal(out, A @ B)
        Bt = np.ascontiguousarray(B.T)
        linalg.mm_bt(A, Bt, out)
        np.testing.assert_array_equal(out, A @ Bt.T)
    for n in (2, 3, 4):
        A2, A3, v2, v3 = gen.normal(size=(n, 2)), gen.normal(size=(n, 3)), gen.normal(size=2), gen.normal(size=3)
        o = np.empty(n)
        linalg.mv2(A2, v2, o)
        np.testing.assert_array_equal(o, (A2 @ v2[:, None])[:, 0])
        linalg.mv3(A3, v3, o)
        np.testing.assert_array_equal(o, (A3 @ v3[:, None])[:, 0])
    v, S = gen.normal(size=2), gen.normal(size=(2, 2))
    o = np.empty(2)
    linalg.vm(v, S, o)
    np.testing.assert_array_equal(o, (v[None, :] @ S)[0])


@njit(cache=False)
def _solve_in_kernel(A, B):
    return np.linalg.solve(A, B)


def test_solve_into_is_numbas_solve_bit_for_bit_and_raises_as_it_does():
    """The team ball's and the localiser's solves into buffers: the bits of ``np.linalg.solve``
    inside a kernel (the same LAPACK gesv) for 2 x 2 to 4 x 4 systems and right-hand sides
    of 1 to 4 columns, ill-conditioned ones among them, ``out`` may be ``B``; its errors."""
    gen = np.random.default_rng(11)
    for n in (2, 3, 4):
        work, piv = np.empty((n, n)), np.empty(n, dtype=linalg.PIVOT_DTYPE)
        for m in (1, n):
            rhs = np.empty((m, n))
            for k in range(60):
                A = _covariances(gen, 1, n, 10.0 ** gen.uniform(-4, 4))[0]
                if k % 3 == 0:
                    A = gen.normal(size=(n, n))  # not symmetric: the pivoting matters
                B = gen.normal(size=(n, m))
                out = np.empty((n, m))
                linalg.solve_into(A, B, out, work, rhs, piv)
                np.testing.assert_array_equal(out, _solve_in_kernel(A, B))
                linalg.solve_into(A, B, B, work, rhs, piv)  # in place
                np.testing.assert_array_equal(B, out)
    bad = np.eye(2)
    bad[1, 0] = np.nan
    if not config.DISABLE_JIT:  # interpreted, np.linalg.solve is numpy's, which returns NaNs
        with pytest.raises(np.linalg.LinAlgError, match="Array must not contain infs or NaNs"):
            linalg.solve_into(bad, np.eye(2), np.empty((2, 2)), np.empty((2, 2)), np.empty((2, 2)),
                              np.empty(2, linalg.PIVOT_DTYPE))
    with pytest.raises(np.linalg.LinAlgError, match="[Ss]ingular"):
        linalg.solve_into(np.ones((2, 2)), np.eye(2), np.empty((2, 2)), np.empty((2, 2)), np.empty((2, 2)),
                          np.empty(2, linalg.PIVOT_DTYPE))
    if not config.DISABLE_JIT:  # LAPACK writes through the buffers: wrong ones are refused, not overrun
        piv = np.empty(3, linalg.PIVOT_DTYPE)
        with pytest.raises(ValueError, match="solve_into: A .* do not match"):
            linalg.solve_into(np.eye(3), np.eye(3), np.empty((3, 3)), np.empty((2, 2)), np.empty((3, 3)), piv)
        with pytest.raises(ValueError, match="must be C-contiguous"):
            linalg.solve_into(np.eye(3), np.eye(3), np.empty((3, 3)), np.empty((3, 6))[:, ::2], np.empty((3, 3)), piv)
        with pytest.raises(ValueError, match="inverse_into: A, out and work must all be"):
            linalg.inverse_into(np.eye(3), np.empty((2, 2)), np.empty((3, 3)), piv)


def test_detections_to_field_equal_the_numpy_form():
    gen = np.random.default_rng(1)
    poses = gen.uniform(-3, 3, (6, 3))
    P = _covariances(gen, 6, 3, 0.1)
    z = np.stack([gen.uniform(0.3, 5, (6, 4)), gen.uniform(-1, 1, (6, 4))], axis=-1)
    var = gen.uniform(1e-4, 0.05, (6, 4, 2))
    R = _covariances(gen, 24, 2, 0.1).reshape(6, 4, 2, 2)
    for noise in (var, R):
        p, C = models.detections_to_field(poses, P, z, noise if noise is var else noise.reshape(6, 4, 4))
        p0, C0 = batch_detection_to_field(poses, P, z, noise)
        np.testing.assert_array_equal(p, p0)
        np.testing.assert_array_equal(C, C0)


def test_position_update_equals_the_bank_function():
    gen = np.random.default_rng(2)
    for n in (2, 4):
        x, P = gen.normal(size=(5, n)), _covariances(gen, 5, n)
        z, R = gen.normal(size=(5, 2)), _covariances(gen, 5, 2, 0.3)
        x0, P0, nis0 = bank_update_position(x, P, z, R)
        for i in range(5):
            xo, Po = np.empty(n), np.empty((n, n))
            nis = kernels._update_position_into(x[i], P[i], z[i, 0], z[i, 1], R[i], xo, Po, False)
            np.testing.assert_array_equal(xo, x0[i])
            np.testing.assert_array_equal(Po, P0[i])
            assert nis == nis0[i]


def test_grouped_landmark_update_equals_the_bank_function():
    """Robots with 0 to 5 gated detections, some detections gated out."""
    gen = np.random.default_rng(3)
    N = 6
    x, P = gen.normal(size=(N, 3)), _covariances(gen, N, 3, 0.2)
    owner = np.sort(gen.integers(1, N, 14))  # robot 0 has none
    y, H, r = gen.normal(size=(14, 2)), gen.normal(size=(14, 2, 3)), gen.uniform(0.01, 0.2, (14, 2))
    ok = gen.random(14) < 0.8
    x0, P0, nis0 = bank_update_grouped(x, P, owner[ok], y[ok], H[ok], r[ok])
    x0[:, 2] = wrap_angle(x0[:, 2])
    x1, P1, nis1, used = kernels.localizer_update(x, P, owner, y, H, r, ok)
    np.testing.assert_array_equal(x1, x0)
    np.testing.assert_array_equal(P1, symmetrize(P0))
    np.testing.assert_array_equal(nis1, nis0)
    np.testing.assert_array_equal(used, np.bincount(owner[ok], minlength=N))


@pytest.mark.parametrize("identity", ["id", "type"])
def test_landmark_association_equals_the_numpy_form(identity):
    """Landmarks by id and by type (the nearest of its type in Mahalanobis distance)."""
    env = robocup_env.parallel_env(team_size=2, landmark_identity=identity)
    obs, _ = env.reset(seed=4)
    for _ in range(3):
        obs, *_ = env.step({a: np.array([0.5, 0.0, 0.3, 0.0], np.float32) for a in env.agents})
    u = env.unwrapped
    pc = read_percepts(np.array([obs[a] for a in u.possible_agents], dtype=float), u.layout, u.config.dt)
    assert pc.lm_seen.sum() >= 4
    loc = SelfLocalizer.for_config(u.config, u.field)
    gen = np.random.default_rng(5)
    loc.reset(u.truth().poses + gen.normal(0, 0.05, (4, 3)))
    got = loc.associate(pc)
    want = associate(loc.x, loc.P, pc, loc.lm_xy, loc.lm_type, loc.camera_range)
    for a, b in zip(got[:6], want):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(got[6], want[5] < loc.params.gate)
    if identity == "type":
        assert (pc.lm_id[pc.lm_seen] < 0).all()


def test_ball_propagation_equals_the_numpy_form():
    """Rolling, stopping within the step, stopped (slow and certain), touched, capped and
    off-carpet estimates, with and without contact flags."""
    gen = np.random.default_rng(6)
    tracker = BallTracker(4, BallParams(field_half_extent=(5.2, 3.7), max_sigma=0.5))
    x = np.column_stack([gen.uniform(-5, 5, 12), gen.uniform(-3.5, 3.5, 12), gen.normal(0, 1.5, (12, 2))])
    x[0, 2:] = 0.01  # slow
    x[1, 2:] = 0.02  # stops within the step
    x[2, :2], x[2, 2:] = (5.19, 0.0), (3.0, 0.5)  # rolls off the carpet
    P = _covariances(gen, 12, 4, 0.1)
    P[0, 2:, 2:] = np.diag([1e-6, 1e-6])  # certain: the stopped model
    P[3] *= 40  # beyond the cap
    contact = gen.random(12) < 0.4
    contact[0] = False  # the slow, certain ball stays stopped
    for touched in (None, contact):
        x1, P1 = tracker.propagate(x, P, 0.1, touched)
        x0, P0 = ball_propagate(tracker, x.copy(), P.copy(), 0.1, touched)
        np.testing.assert_array_equal(x1, x0)
        np.testing.assert_array_equal(P1, P0)
    assert x1[0, 2] == 0.0 and abs(x1[2, 0]) == 5.2 and x1[2, 2] == 0.0
    assert P1[3, 0, 0] == pytest.approx(tracker._cap[0])  # capped


def test_walk_commands_equal_the_numpy_form():
    """Standing robots (no noise), forward and backward commands, saturated ones (beyond
    the limits after the noise), with and without the commanded head's fifth column."""
    gen = np.random.default_rng(4)
    env = robocup_env.parallel_env(team_size=4, **{"noise.motion_sigma_xy": 0.05})
    u = env.unwrapped
    for width in (4, 5):
        act = np.clip(gen.uniform(-1.3, 1.3, (8, width)), -1, 1)
        act[0, :3] = 0.0
        act[1, :3] = (-0.0, 0.0, -0.0)
        z = gen.standard_normal((8, 7)) * 3
        act[2, :3], z[2, :3] = -1.0, -5.0  # beyond the lower limits
        act[3, :3], z[3, :3] = 1.0, 5.0  # beyond the upper ones
        walk, walking = u._walk_command(act, z)
        want, want_walking = walk_command(u.config, act, z)
        np.testing.assert_array_equal(walk, want)
        np.testing.assert_array_equal(walking, want_walking)
        assert not walking[:2].any() and walking[2:].all()
        assert (walk == u._walk_high).any() and (walk == u._walk_low).any()


def _picture(gen, n, m, n_agents):
    """A random snapshot of ``n`` observers with ``m`` other-robot estimates, with the
    cases the encoding distinguishes: no ball, an unknown ball velocity (infinite
    variance), zero and signed-zero covariances, more opponents than slots, equal
    distances, ages beyond saturation."""
    self_mean = np.column_stack([gen.uniform(-6, 6, (n, 2)), gen.uniform(-4, 4, n)])
    self_cov = _covariances(gen, n, 3, 0.2)
    self_cov[0] = 0.0
    self_cov[1, 0, 1] = self_cov[1, 1, 0] = self_cov[1, 2, 2] = -0.0
    ball_cov = _covariances(gen, n, 4, 0.3)
    ball_cov[2, 2:, 2:] = np.inf
    ball_cov[3] = 0.0
    ball_mean = gen.normal(size=(n, 4)) * [3, 2, 4, 4]
    owner = np.sort(gen.integers(0, n, m))
    team = gen.choice([-1, 0, 1], m)
    ident = gen.integers(0, n_agents, m)
    mean = gen.uniform(-6, 6, (m, 2))
    cov = _covariances(gen, m, 2, 0.3)
    if m >= 3:
        owner[1], team[:2], mean[1] = owner[0], -1, mean[0]  # two opponents at the same distance
        cov[2] = 0.0
    ages = gen.uniform(0, 15, (3, n))
    return BeliefArrays(1.5, self_mean, self_cov, ages[0], gen.random(n) < 0.7, ball_mean, ball_cov, ages[1], owner,
                        team, ident, mean, cov, gen.uniform(0, 15, m))


def test_localizer_prediction_in_place_equals_separate_outputs():
    """``kernels.localizer_predict`` overwrites x, P with what the step and covariance
    prediction write into separate arrays (the returning form it replaced; the caps of a
    large covariance included)."""
    gen = np.random.default_rng(11)
    x = np.column_stack([gen.uniform(-4, 4, 6), gen.uniform(-3, 3, 6), gen.uniform(-3, 3, 6)])
    P = _covariances(gen, 6, 3, 0.1)
    P[2] *= 1e4  # over the cap
    odo = gen.normal(0.0, 0.05, (6, 3))
    floor_var, max_var = np.array([1e-6, 1e-6, 1e-5]), np.array([4.0, 4.0, 2.0])
    want_x, want_P = np.empty_like(x), np.empty_like(P)
    for i in range(6):
        F, Q = np.eye(3), np.zeros((3, 3))
        models.odometry_step(x[i, 0], x[i, 1], x[i, 2], *odo[i], 0.04, 0.3, floor_var, want_x[i], F, Q)
        kernels._predict_cov(F, P[i], Q, np.empty((3, 3)), np.empty((3, 3)), want_P[i], False, 0.0)
    kernels._cap_bank(want_P, max_var)
    assert not np.array_equal(want_P[2], symmetrize(P[2]))  # the cap did act
    age = gen.uniform(0.0, 3.0, 6)
    want_age = age + 0.05
    kernels.localizer_predict(x, P, odo, 0.04, 0.3, floor_var, max_var, age, 0.05)
    np.testing.assert_array_equal(x, want_x)
    np.testing.assert_array_equal(P, want_P)
    np.testing.assert_array_equal(age, want_age)  # the ages, as SelfLocalizer.predict's numpy ``age += dt`` was


def test_camera_percepts_equal_the_returning_form():
    """``read_percepts`` (``kernels.camera_percepts_into`` on arrays it allocates) gives
    the arrays of the kernel it replaced (``oracles.camera_percepts``), on a match's
    observations and on random ones (codes off the integers, variances under the floors)."""
    from estimators.percepts import _FIELDS, _VAR_FLOOR, _sections
    from robocup_env.spaces import HEADER, SLOT_WIDTH
    env = robocup_env.parallel_env(team_size=4)
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step({a: np.full(4, 0.5, np.float32) for a in env.agents})
    layout = env.unwrapped.layout
    real = layout.to_field(np.array([obs[a] for a in env.possible_agents]))
    gen = np.random.default_rng(4)
    noisy = gen.uniform(-3.0, 3.0, real.shape) * gen.integers(0, 2, real.shape)
    noisy[:, 0] = real[0, 0]
    starts, counts = _sections(layout)
    reused = None
    for rows in (real, noisy, real):
        pc = read_percepts(rows, layout)
        # an estimator's form: the last step's percepts refilled (every array overwritten, the same object)
        again = read_percepts(rows, layout, into=reused)
        assert reused is None or again is reused
        reused = again
        want = oracles.camera_percepts(rows, len(HEADER), SLOT_WIDTH, starts, counts, *_VAR_FLOOR)
        for p in (pc, again):
            got = [getattr(p, f) for f in _FIELDS]
            assert got[0] == rows[0, 0] and got[3] == "camera" and got[17:] == [None] * 4
            for g, w in zip(got[1:3] + got[4:17], want):
                assert g.dtype == w.dtype and g.flags.c_contiguous
                np.testing.assert_array_equal(g, w)
    with pytest.raises(ValueError, match="into holds camera percepts of another shape than these 3 robots"):
        read_percepts(real[:3], layout, into=reused)
    with pytest.raises(TypeError, match="read_percepts: into must be Percepts .* got dict"):
        read_percepts(real, layout, into={})


@pytest.mark.parametrize("frame", ["field", "team", "robot"])
def test_belief_vectors_equal_the_numpy_encoding(frame):
    """``encode_picture`` (both kernels) against the numpy encoding it replaced, bit for
    bit, on random snapshots of 4 v 4 and 4 v 3 (a red observer's vectors turn by pi)."""
    gen = np.random.default_rng(5)
    for sizes, m in [((4, 4), 40), ((4, 3), 6), ((4, 4), 0)]:
        agents = [f"blue_{k}" for k in range(sizes[0])] + [f"red_{k}" for k in range(sizes[1])]
        lay = BeliefLayout(RoboCupConfig(team_size=sizes, observation_frame=frame), agents)
        for _ in range(5):
            pic = _picture(gen, len(agents), m, len(agents))
            got, want = lay.encode_picture(pic), encode_picture(lay, pic)
            assert got.dtype == np.float32 and got.shape == (len(agents), lay.size)
            np.testing.assert_array_equal(got, want)
            assert np.array_equal(np.signbit(got), np.signbit(want))  # signed zeros too
            if m:
                assert (got[:, lay.index("opp0.present")] > 0).any()


def _same(got, want):
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(np.signbit(got), np.signbit(want))  # signed zeros too


@pytest.mark.parametrize("sources", [4, 6, 9])
def test_team_ball_fusion_equals_the_numpy_form(sources):
    """``fuse_ball`` and ``ball_loo_nis`` (the fused estimator's team ball) against the
    numpy code they replaced, bit for bit: fresh rows with an outlier dropped, stale rows
    fused by covariance intersection, rows without a source; 9 sources take numpy's
    pairwise summation."""
    from estimators.fusion import fuse_ball_sources, leave_one_out_nis
    gen = np.random.default_rng(sources)
    N = 40
    x = gen.normal(size=(N, sources, 4)) * [1.0, 1.0, 0.3, 0.3]
    x[::5, 1, :2] += 3.0  # an outlier among fresh sources
    P = _covariances(gen, N * sources, 4, 0.3).reshape(N, sources, 4, 4)
    age = gen.uniform(0, 4, (N, sources))
    age[1::3] += 5.0  # no fresh source: covariance intersection
    ok = gen.uniform(size=(N, sources)) < 0.7
    ok[7] = False
    prefer = np.zeros((N, sources), dtype=bool)
    prefer[:, 0] = True
    got = fuse_ball_sources(x, P, age, ok, 2.0, 9.21, prefer=prefer)
    want = oracles.fuse_ball_sources(x, P, age, ok, 2.0, 9.21, prefer=prefer)
    for g, w in zip(got, want):
        _same(g, w)
    assert got[3][1::3].any() and got[3][::5].any() and not got[3][7]
    fresh = ok & (age <= 2.0)
    _same(leave_one_out_nis(x, P, fresh), oracles.leave_one_out_nis(x, P, fresh))


def test_extra_opponents_equal_the_numpy_form():
    """``extra_opponents`` (the teammates' reported robots a receiver adds) against the
    numpy form it replaced, bit for bit, with robots dropped by each rule."""
    gen = np.random.default_rng(5)
    N, k, M = 6, 30, 20
    src = np.sort(gen.integers(0, N, k))
    mean = gen.uniform(-3, 3, (k, 2))
    cov = _covariances(gen, k, 2, 0.2)
    age, t_ref = gen.uniform(0, 2, k), gen.uniform(0, 3, N)
    poses = np.concatenate([gen.uniform(-3, 3, (N, 2)), gen.uniform(-3, 3, (N, 1))], axis=1)
    rep_pose = gen.uniform(-3, 3, (N, N, 3))
    known = gen.uniform(size=(N, N)) < 0.5
    poses[src[0], :2] = mean[0] + 0.1  # a robot where its receiver stands
    owner, team = np.sort(gen.integers(0, N, M)), gen.integers(-1, 2, M)
    track_mean, track_cov = gen.uniform(-3, 3, (M, 2)), _covariances(gen, M, 2, 0.2)
    track_mean[0], owner[0], team[0] = mean[-1], src[-1], -1  # explained by an own track
    for a in (owner, team, track_mean, track_cov):
        a.setflags(write=False)  # as a picture's arrays are (one signature)
    args = (src, mean, cov, age, t_ref, 3.5, 0.3)
    rest = (poses, rep_pose, known, owner, team, track_mean, track_cov, 9.21)
    got = kernels.extra_opponents(*args, 2.0, 0.5, *rest)
    want = oracles.extra_opponents(*args, 0.5, *rest)
    for g, w in zip(got, want):
        _same(g, w)
    assert 0 < got[0].sum() < k - 2 and not got[0][0] and not got[0][-1]


@pytest.mark.parametrize("names_reliable", [False, True])
def test_team_picture_equals_the_numpy_form(names_reliable):
    """``team_picture`` (a fused receiver's other robots: own tracks, teammates' reports,
    reported opponents) against the numpy form it replaced, bit for bit and in order."""
    gen = np.random.default_rng(11)
    N, M, E = 6, 25, 7
    reported = gen.uniform(size=(N, N)) < 0.6
    rep_pose = gen.uniform(-3, 3, (N, N, 3))
    rep_cov = _covariances(gen, N * N, 3, 0.15).reshape(N, N, 3, 3)
    rep_time = gen.uniform(0, 4, (N, N))
    owner, team, ident = np.sort(gen.integers(0, N, M)), gen.integers(-1, 2, M), gen.integers(-1, N, M)
    mean, cov, age = gen.uniform(-3, 3, (M, 2)), _covariances(gen, M, 2, 0.2), gen.uniform(0, 1, M)
    for a in (owner, team, ident, mean, cov, age):
        a.setflags(write=False)  # as a picture's arrays are (one signature)
    ex = (np.sort(gen.integers(0, N, E)), gen.uniform(-3, 3, (E, 2)), _covariances(gen, E, 2, 0.2), gen.uniform(0, 1, E))
    args = (reported, rep_pose, rep_cov, rep_time, 4.5, 0.3, 0.6, names_reliable, owner, team, ident, mean, cov, age, *ex)
    got, want = kernels.team_picture(*args), oracles.team_picture(*args)
    for g, w in zip(got, want):
        _same(g, w)
    assert (got[1] == 1).sum() > 0 and len(got[0]) < M + E + reported.sum()


def test_inverse_into_gives_numbas_solve_bit_for_bit():
    """``linalg.inverse_into`` (the team ball's 4 x 4 inverses: LAPACK's dgesv called into
    the caller's buffers) gives numba's ``np.linalg.solve(A, I)`` bit for bit, signed zeros
    too, on covariances near and far from singular and on general matrices (4 x 4, and
    2 x 2 and 3 x 3), and raises its errors for a singular matrix and for NaN or inf
    (interpreted, both are numpy's solve, which returns NaNs for NaN input)."""

    @njit
    def both(A):
        n = A.shape[0]
        out, work, ipiv = np.empty((n, n)), np.empty((n, n)), np.empty(n, dtype=linalg.PIVOT_DTYPE)
        linalg.inverse_into(A, out, work, ipiv)
        return out, np.linalg.solve(A, np.eye(n))

    gen = np.random.default_rng(21)
    for trial in range(3000):
        n = 4 if trial < 2400 else 2 + trial % 2
        B = gen.normal(size=(n, n)) * gen.uniform(1e-3, 10)
        A = B @ B.T + gen.choice([1e-9, 1e-4, 1.0]) * np.eye(n) if trial % 3 else gen.normal(size=(n, n))
        got, want = both(A)
        _same(got, want)
    bad_inputs = [(np.zeros((4, 4)), "[Ss]ingular")]
    if not config.DISABLE_JIT:
        bad_inputs += [(np.full((4, 4), np.nan), "infs or NaNs"), (np.diag([1.0, np.inf, 1.0, 1.0]), "infs or NaNs")]
    for bad, message in bad_inputs:
        with pytest.raises(np.linalg.LinAlgError, match=message):
            both(bad)


def test_team_ball_sources_equal_the_numpy_form():
    """``team_ball`` (own ball and usable reports, covariances divided by the clipped
    trust, then ``fuse_ball``) against the numpy code of ``FusedEKFBelief._fuse`` it replaced."""
    gen = np.random.default_rng(3)
    N = 8
    own_exists, own_age = gen.uniform(size=N) < 0.8, gen.uniform(0, 3, N)
    own_x, own_P = gen.normal(size=(N, 4)) * 0.5, _covariances(gen, N, 4, 0.3)
    rep_ok, rep_seen = gen.uniform(size=(N, N)) < 0.6, gen.uniform(-1, 5, (N, N))
    rep_x, rep_P = gen.normal(size=(N, N, 4)) * 0.5, _covariances(gen, N * N, 4, 0.3).reshape(N, N, 4, 4)
    trust = np.where(gen.uniform(size=(N, N)) < 0.2, np.nan, gen.uniform(0, 1, (N, N)))
    now, keep, fresh, gate = 5.0, 4.0, 2.0, 9.21
    got = kernels.team_ball(own_exists, own_age, own_x, own_P, rep_ok, rep_seen, rep_x, rep_P, trust, now, keep, fresh, gate)
    eye = np.eye(N, dtype=bool)
    ok = np.where(eye, own_exists[:, None], rep_ok)
    age = np.where(eye, own_age[:, None], now - rep_seen)
    ok &= age <= np.where(eye, np.inf, keep)
    x = np.where(eye[..., None], own_x[:, None], rep_x)
    scale = np.where(eye, 1.0, 1.0 / np.clip(np.where(np.isnan(trust), 1.0, trust), 0.05, 1.0))
    P = np.where(eye[..., None, None], own_P[:, None], rep_P) * scale[..., None, None]
    want = (*oracles.fuse_ball_sources(x, P, age, ok, fresh, gate, prefer=eye), x, age, ok)
    for g, w in zip(got, want):
        _same(g, w)
    assert got[3].any() and ok[~eye].any() and not ok[~eye].all()


def test_propagate_reports_equals_the_numpy_form():
    """``propagate_reports`` (the reported balls one period on, with contact noise where a
    robot the receiver knows of is within reach, and the balls of the robots' last
    messages) against the numpy code of ``FusedEKFBelief._propagate_reports`` and
    ``SendPolicy.propagate`` it replaced, bit for bit, in place; balls rolling, stopping,
    at rest, touched, and pushed off the carpet."""
    gen = np.random.default_rng(8)
    N, K, dt = 8, 6, 0.1
    tracker = BallTracker(N, BallParams(field_half_extent=(2.0, 1.5)))
    f, *rest = tracker.roll_constants(dt)
    f = np.append(f, tracker.params.contact_distance)
    counts = np.zeros(3, dtype=int)  # touched, stopped, clipped to the carpet
    for _ in range(60):
        ok, known = gen.uniform(size=(N, N)) < 0.5, gen.uniform(size=(N, N)) < 0.5
        rep_ball = np.concatenate([gen.uniform(-2.1, 2.1, (N, N, 2)), gen.normal(0, 1, (N, N, 2))], axis=-1)
        rep_ball[..., 2:] *= gen.uniform(size=(N, N, 1)) < 0.7  # some at rest
        rep_P = _covariances(gen, N * N, 4, 0.3).reshape(N, N, 4, 4)
        rep_P[gen.uniform(size=(N, N)) < 0.3] *= 1e-4  # well-known velocities: the stopped model
        rep_pose, poses = gen.uniform(-2, 2, (N, N, 3)), gen.uniform(-2, 2, (N, 3))
        mean, alive = gen.uniform(-2, 2, (N, K, 2)), gen.uniform(size=(N, K)) < 0.5
        told_ok, told_ball, told_P = gen.uniform(size=N) < 0.6, rep_ball[0].copy(), rep_P[1].copy()
        want = [a.copy() for a in (rep_ball, rep_P, told_ball, told_P)]
        near = oracles.propagate_reports(tracker, ok, *want[:2], poses, rep_pose, known, mean, alive, told_ok, *want[2:], dt,
                                         tracker.params.contact_distance)
        got = [a.copy() for a in (rep_ball, rep_P, told_ball, told_P)]
        kernels.propagate_reports(ok, *got[:2], poses, rep_pose, known, mean, alive, told_ok, *got[2:], f, *rest)
        for g, w in zip(got, want):
            _same(g, w)
        moved = got[0][ok]
        counts += [near.sum(), (moved[:, 2:] == 0).all(axis=1).sum(), (np.abs(moved[:, :2]) == [2.0, 1.5]).any(axis=1).sum()]
    assert (counts > 20).all(), counts


def _signatures():
    return {f"{mod.__name__}.{name}": len(f.signatures)
            for mod in (kernels, models, vector_kernels, mean_stages, stages, env_kernels, codec_kernels, report_kernels)
            for name, f in vars(mod).items() if hasattr(f, "signatures")}


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (5, 1), (3, 3), (3, 6), (6, 3), (8, 8), (9, 4), (12, 12)])
def test_linear_assignment_finds_scipys_assignment(shape):
    """The compiled assignment (at most 8 x 8; scipy's above) returns what scipy's
    ``linear_sum_assignment`` returns: the same pairs, rows ascending, on random costs,
    on costs with gated-out (1e9) entries and on an exact tie's total."""
    from scipy.optimize import linear_sum_assignment
    gen = np.random.default_rng(sum(shape))
    for trial in range(40):
        cost = gen.uniform(0, 5, shape)
        if trial % 2:
            cost[gen.uniform(size=shape) < 0.4] = 1e9
        rows, cols = kernels.linear_assignment(cost)
        r_ref, c_ref = linear_sum_assignment(cost)
        assert rows.tolist() == r_ref.tolist() and cols.tolist() == c_ref.tolist(), (shape, trial)
    tie = np.array([[1.0, 1.0], [1.0, 1.0]])
    rows, cols = kernels.linear_assignment(tie)
    assert rows.tolist() == [0, 1] and sorted(cols.tolist()) == [0, 1] and tie[rows, cols].sum() == 2.0
    assert [len(x) for x in kernels.linear_assignment(np.zeros((0, 3)))] == [0, 0]


def _run(wrapper, seed, steps, **overrides):
    env = wrapper(robocup_env.parallel_env(team_size=4, **overrides))
    env.reset(seed=seed)
    gen = np.random.default_rng(seed)
    for _ in range(steps):
        if not env.agents:
            env.reset(seed=seed + 1)
        env.step({a: gen.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})


@pytest.mark.skipif(config.DISABLE_JIT, reason="nothing is compiled with NUMBA_DISABLE_JIT=1")
def test_a_match_compiles_nothing_after_warm_up():
    """Every stage kernel has one signature (contiguous inputs of fixed types), and a
    second match of every wrapper, in both sensor modes, compiles nothing new."""
    for wrapper in (EKFBelief, MeanFusionBelief, FusedEKFBelief):
        _run(wrapper, 0, 40)
        _run(wrapper, 0, 10, sensor_mode="global_eye")
    before = _signatures()
    # the kernels a match calls from Python (merge_reports, extra_opponents and team_picture run inside
    # merge_stale and fused_picture, merge_stale inside merge_changed, fused_picture inside stages.fused_rows,
    # report_misses inside drop_missed, drop_missed and propagate_reports inside age_reports, fuse_ball
    # inside team_ball, team_ball inside team_fusion, send_due inside send_order); localizer_associate,
    # localizer_update, ball_update, ball_predict, ball_contact, ball_expected, tracks_gate,
    # tracks_update, tracks_visible, tracks_predict, mean_fusion, models.detections_to_field, picture_slots,
    # encode_vectors, own_kicks and ball_motion are called by the stage kernels (estimators.stages, mean_stages,
    # vector_kernels.encode_snapshot), ball_loo_nis by ball_evidence, ball_propagate,
    # shift_test, report_evidence and combine_evidence by report_kernels, and from Python by other paths: their signature counts depend
    # on whether the calling kernel came from the cache, so only the final comparison holds them
    for public in ("localizer_predict", "camera_percepts_into", "age_reports", "team_fusion",
                   "send_order", "message_rows", "merge_changed", "ball_evidence"):
        assert before[f"estimators.kernels.{public}"] == 1, public
    for public in ("vector_kernels.encode_snapshot", "mean_stages.mean_rows", "mean_stages.mean_pool", "stages.localize",
                   "stages.ball_camera", "stages.tracks_camera", "stages.picture_rows", "stages.fused_rows", "stages.predict_filters",
                   "codec_kernels.encode_body", "codec_kernels.decode_body", "report_kernels.keep_reports", "report_kernels.window_matrix",
                   "report_kernels.add_evidence", "report_kernels.evidence_quantiles"):
        assert before[f"estimators.{public}"] == 1, public
    for public in ("camera_candidates_into", "camera_fill", "odometry", "walk_commands", "control_rows", "body_state",
                   "kick_impulse", "clip_cast", "clip_actions", "gilbert_elliott", "ball_distances", "global_eye_fill"):
        assert before[f"robocup_env.kernels.{public}"] == 1, public
    for wrapper in (EKFBelief, MeanFusionBelief, FusedEKFBelief):
        _run(wrapper, 7, 60)
        _run(wrapper, 7, 10, sensor_mode="global_eye")
    assert _signatures() == before


_SCRIPT = """
import hashlib, math, sys
sys.path.insert(0, {tests!r})
import numpy as np
from replay import replay_hashes
from estimators.models import ball_roll
v = np.random.default_rng(0).normal(scale=0.05, size=(4000, 2))
v = v[[math.hypot(a, b) != np.hypot(a, b) for a, b in v]]  # where Python's hypot rounds otherwise than C's
h, F, xo = hashlib.sha256(), np.empty((4, 4)), np.empty(4)
for vx, vy in v:  # the ball's speed is a hypot (CentralizedBelief's team ball differed at step 970 of seed 5)
    ball_roll(np.array([0.0, 0.0, vx, vy]), np.eye(4), True, 0.1, 0.3, 0.08, 0.0064, F, xo)
    h.update(xo.tobytes() + F.tobytes())
runs = (("ekf", 12), ("mean", 12), ("central", 12), ("fused", 60))
print(len(v), h.hexdigest(), *(replay_hashes(w, seeds=(3,), steps=s)[1] for w, s in runs))
"""


def test_interpreted_kernels_give_the_same_beliefs():
    """``NUMBA_DISABLE_JIT=1`` (debugging, coverage) runs the same kernels as Python, with
    an exact fused multiply-add and C's hypot: the same beliefs bit for bit (the EKF, the
    mean baseline, the centralized bound, and the fused estimator over its first
    messages), and the same ball motion model where Python's ``math.hypot`` would differ."""
    script = _SCRIPT.format(tests=os.path.dirname(os.path.dirname(__file__)))
    runs = []
    for disable in ("1", "0"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        runs.append(subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True,
                                   text=True).stdout.split()[-6:])
    assert int(runs[0][0]) > 10  # inputs on which Python's hypot differs from C's
    assert runs[0] == runs[1]


def test_read_percepts_refuses_rows_of_another_width():
    """The percept kernel indexes every slot of the layout: narrower (or wider) rows
    would be read out of bounds, so they are refused first, naming the shapes."""
    import re
    env = robocup_env.parallel_env(team_size=2)
    env.reset(seed=0)
    layout = env.unwrapped.layout
    rows = np.zeros((4, layout.size))
    assert read_percepts(rows, layout).time == 0.0
    for bad in (rows[:, :40], np.zeros((4, layout.size + 1)), rows[0], np.zeros((0, layout.size))):
        message = f"read_percepts: obs must be (N >= 1, layout.size={layout.size}) observations; got shape {bad.shape}"
        with pytest.raises(ValueError, match=re.escape(message)):
            read_percepts(bad, layout)


def test_snapshots_from_filters_need_every_array_field():
    gen = np.random.default_rng(0)
    kept = (gen.normal(size=(2, 3)), np.tile(np.eye(3), (2, 1, 1)), np.zeros(2))
    with pytest.raises(ValueError, match=r"BeliefArrays.from_filters: 3 kept \+ 0 fresh arrays; the snapshot has 13"):
        BeliefArrays.from_filters(0.0, kept, ())
