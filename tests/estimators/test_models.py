"""The production motion and measurement models (:mod:`estimators.models`) against the
scalar references (``tests/reference.py``) and finite differences."""

import numpy as np
import pytest
import reference as ref
from oracles import batch_ball_predict, batch_range_bearing

from estimators import models as m
from estimators.localization import LocalizerParams, SelfLocalizer
from robocup_env.camera import range_sigma
from robocup_env.config import FieldConfig
from robocup_env.field import Field


def fd(f, x, eps=1e-7):
    x = np.asarray(x, float)
    cols = []
    for i in range(len(x)):
        d = np.zeros_like(x)
        d[i] = eps
        cols.append((f(x + d) - f(x - d)) / (2 * eps))
    return np.stack(cols, axis=1)


rng = np.random.default_rng(0)
POSES = [np.array([rng.uniform(-4, 4), rng.uniform(-3, 3), rng.uniform(-3, 3)]) for _ in range(5)]


def _odometry_step(pose, odo, trans=0.2, rot=0.3, floor=1e-3):
    xo, F, Q = np.empty(3), np.eye(3), np.zeros((3, 3))
    m.odometry_step(*pose, *odo, trans ** 2, rot, np.full(3, floor ** 2), xo, F, Q)
    return xo, F, Q


def _range_bearing(pose, point):
    zh, H = np.empty(2), np.empty((2, 3))
    m.range_bearing(*pose, *point, zh, H)
    return zh, H


def _ball_roll(state, dt=0.1, decel=0.3, stop_speed=0.08, vel_var=1e-4, touched=False):
    P = np.diag([0.01, 0.01, vel_var, vel_var])
    F, xo = np.empty((4, 4)), np.empty(4)
    stopped = m.ball_roll(np.asarray(state, float), P, touched, dt, decel, stop_speed, stop_speed ** 2, F, xo)
    return xo, F, stopped


@pytest.mark.parametrize("pose", POSES)
def test_odometry_step_is_the_reference_motion_with_its_jacobian_and_noise(pose):
    odo = np.array([0.05, -0.02, 0.1])
    xo, F, Q = _odometry_step(pose, odo)
    F_ref, G = ref.odometry_jacobians(pose, odo)
    np.testing.assert_allclose(xo, ref.odometry_motion(pose, odo), atol=1e-15)
    np.testing.assert_allclose(F, F_ref, atol=1e-15)
    np.testing.assert_allclose(F, fd(lambda p: _odometry_step(p, odo)[0], pose), atol=1e-8)
    np.testing.assert_allclose(Q, G @ ref.odometry_noise(odo, 0.2, 0.3, 1e-3) @ G.T, atol=1e-15)
    # the references' own Jacobians, by finite differences
    np.testing.assert_allclose(F_ref, fd(lambda p: ref.odometry_motion(p, odo), pose), atol=1e-8)
    np.testing.assert_allclose(G, fd(lambda u: ref.odometry_motion(pose, u), odo), atol=1e-8)


@pytest.mark.parametrize("pose", POSES)
def test_range_bearing_is_the_reference_measurement_with_its_jacobian(pose):
    pt = np.array([2.5, -1.0])
    zh, H = _range_bearing(pose, pt)
    Hx, Hp = ref.range_bearing_jacobians(pose, pt)
    np.testing.assert_allclose(zh, ref.range_bearing(pose, pt), atol=1e-15)
    np.testing.assert_allclose(H, Hx, atol=1e-15)
    np.testing.assert_allclose(H, fd(lambda p: _range_bearing(p, pt)[0], pose), atol=1e-7)
    np.testing.assert_allclose(Hp, fd(lambda q: ref.range_bearing(pose, q), pt), atol=1e-7)


def test_landmark_range_sigma_is_the_camera_model():
    d = np.array([0.0, 0.2, 1.0, 3.0, 7.0, 30.0])
    sig = [m.landmark_range_sigma(float(x), 0.5, 0.02) for x in d]
    np.testing.assert_allclose(sig, range_sigma(d, 0.5, 0.02), rtol=1e-13)
    assert m.landmark_range_sigma(40.0, 0.5, 0.02) == sig[-1] > sig[-2]  # beyond 0.95 h / tan(sigma) it is capped
    assert m.landmark_range_sigma(3.0, 0.5, 0.0) == pytest.approx(0.0, abs=1e-12)  # no angle noise, no range noise


@pytest.mark.parametrize("state", [[0, 0, 1.0, 0.5], [0.2, 0.1, 0.02, -0.01], [1, 1, -2.0, 0.3]])
def test_ball_roll_is_the_reference_rolling_model_with_its_jacobian(state):
    s = np.array(state, float)
    xo, F, stopped = _ball_roll(s, stop_speed=0.0)  # the stopped model never applies
    assert not stopped
    np.testing.assert_allclose(xo, ref.ball_rolling(s, 0.1, 0.3), atol=1e-15)
    np.testing.assert_allclose(F, ref.ball_rolling_jacobian(s, 0.1, 0.3), atol=1e-12)
    np.testing.assert_allclose(F, fd(lambda q: _ball_roll(q, stop_speed=0.0)[0], s), atol=1e-6)
    np.testing.assert_allclose(ref.ball_rolling_jacobian(s, 0.1, 0.3), fd(lambda q: ref.ball_rolling(q, 0.1, 0.3), s),
                               atol=1e-6)
    v0, v1 = np.hypot(*s[2:]), np.hypot(*xo[2:])
    assert v1 == pytest.approx(max(v0 - 0.03, 0.0), abs=1e-12)


def test_ball_roll_stops_without_reversing_and_the_stopped_model_needs_a_known_untouched_ball():
    xo, _, _ = _ball_roll([0.0, 0.0, 0.1, 0.0], dt=1.0, stop_speed=0.0)
    assert xo[2] == 0.0 and xo[0] == pytest.approx(0.1 ** 2 / (2 * 0.3))
    slow = [1.0, 2.0, 0.05, 0.0]
    xo, F, stopped = _ball_roll(slow)
    assert stopped
    np.testing.assert_array_equal(xo, [1.0, 2.0, 0.0, 0.0])
    np.testing.assert_array_equal(F, np.diag([1.0, 1.0, 0.0, 0.0]))
    assert not _ball_roll(slow, vel_var=0.01)[2]  # velocity too uncertain: it may still roll
    assert not _ball_roll(slow, touched=True)[2]  # a robot within reach may push it


def test_ball_process_noise_is_white_acceleration():
    dt = 0.1
    Q_free, Q_contact, Q_stopped = m.ball_process_noise(dt, 0.1, 3.0, 0.01, 0.02)
    for Q, sa in ((Q_free, 0.1), (Q_contact, 3.0)):
        np.testing.assert_allclose(np.diag(Q), sa ** 2 * np.array([dt ** 4 / 4] * 2 + [dt ** 2] * 2), rtol=1e-12)
        assert Q[0, 2] == pytest.approx(sa ** 2 * dt ** 3 / 2) and Q[0, 1] == Q[0, 3] == 0.0
    np.testing.assert_allclose(Q_stopped, np.diag([1e-4, 1e-4, 4e-4, 4e-4]), rtol=1e-12)


def test_detection_to_field_covariance_matches_monte_carlo():
    gen = np.random.default_rng(1)
    pose, P = np.array([1.0, -0.5, 0.3]), np.diag([0.02, 0.01, 0.003])
    z, R = np.array([2.0, 0.2]), np.diag([0.04, 0.0016])
    mean, C = m.batch_detection_to_field(pose[None], P[None], z[None, None], R[None, None])
    mean, C = mean[0, 0], C[0, 0]
    poses = gen.multivariate_normal(pose, P, 200000)
    zs = gen.multivariate_normal(z, R, 200000)
    a = poses[:, 2] + zs[:, 1]
    pts = np.stack([poses[:, 0] + zs[:, 0] * np.cos(a), poses[:, 1] + zs[:, 0] * np.sin(a)], axis=1)
    np.testing.assert_allclose(pts.mean(axis=0), mean, atol=0.01)
    np.testing.assert_allclose(np.cov(pts.T), C, rtol=0.05, atol=2e-4)


def test_batched_forms_agree_with_the_references():
    """The localiser's prediction, the numpy oracles and the detections in the field frame
    against the scalar references, robot by robot."""
    gen = np.random.default_rng(7)
    poses = np.column_stack([gen.uniform(-4, 4, 6), gen.uniform(-3, 3, 6), gen.uniform(-3, 3, 6)])
    P = np.stack([np.diag(gen.uniform(0.001, 0.05, 3)) for _ in range(6)])
    # odometry prediction of the localiser
    loc = SelfLocalizer(Field(FieldConfig()), 6, LocalizerParams(process_floor=(0.0, 0.0, 0.0)))
    loc.x, loc.P = poses.copy(), P.copy()
    odo = np.column_stack([gen.uniform(0, 0.03, 6), gen.uniform(-0.01, 0.01, 6), gen.uniform(-0.1, 0.1, 6)])
    loc.predict(odo, 0.1)
    for i in range(6):
        F, G = ref.odometry_jacobians(poses[i], odo[i])
        np.testing.assert_allclose(loc.x[i], ref.odometry_motion(poses[i], odo[i]), atol=1e-12)
        np.testing.assert_allclose(loc.P[i], F @ P[i] @ F.T + G @ ref.odometry_noise(odo[i], 0.2, 0.3, 0.0) @ G.T,
                                   atol=1e-12)
    # range/bearing and its Jacobian (the numpy oracle)
    pts = gen.uniform(-4, 4, (6, 3, 2))
    zh, H = batch_range_bearing(poses, pts)
    for i in range(6):
        for k in range(3):
            np.testing.assert_allclose(zh[i, k], ref.range_bearing(poses[i], pts[i, k]), atol=1e-12)
            np.testing.assert_allclose(H[i, k], ref.range_bearing_jacobians(poses[i], pts[i, k])[0], atol=1e-12)
    # detections into the field frame
    z = np.column_stack([gen.uniform(0.5, 4, 6), gen.uniform(-0.4, 0.4, 6)])[:, None, :]
    R = np.tile(np.diag([0.04, 0.002]), (6, 1, 1, 1))
    p, C = m.batch_detection_to_field(poses, P, z, R)
    pv, Cv = m.batch_detection_to_field(poses, P, z, np.tile([0.04, 0.002], (6, 1, 1)))  # as variances
    np.testing.assert_array_equal(pv, p)
    np.testing.assert_allclose(Cv, C, atol=1e-15)
    for i in range(6):
        p1, C1 = ref.detection_to_field(poses[i], P[i], z[i, 0], R[i, 0])
        np.testing.assert_allclose(p[i, 0], p1, atol=1e-12)
        np.testing.assert_allclose(C[i, 0], C1, atol=1e-12)
    # the rolling ball (the numpy oracle), away from the stopped model
    balls = np.column_stack([gen.uniform(-3, 3, 6), gen.uniform(-2, 2, 6), gen.uniform(0.2, 2, 6), gen.uniform(-2, 2, 6)])
    balls[0, 2:] = (0.01, 0.01)  # this one stops within the step
    x_new, F, stopped = batch_ball_predict(balls, 0.1, 0.3, 0.0)
    assert not stopped.any()
    for i in range(6):
        np.testing.assert_allclose(x_new[i], ref.ball_rolling(balls[i], 0.1, 0.3), atol=1e-12)
        np.testing.assert_allclose(F[i], ref.ball_rolling_jacobian(balls[i], 0.1, 0.3), atol=1e-9)
