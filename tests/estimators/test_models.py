import numpy as np
import pytest

from estimators import models as m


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


@pytest.mark.parametrize("pose", POSES)
def test_odometry_jacobians_match_finite_differences(pose):
    odo = np.array([0.05, -0.02, 0.1])
    F, G = m.odometry_jacobians(pose, odo)
    np.testing.assert_allclose(F, fd(lambda p: m.odometry_motion(p, odo), pose), atol=1e-8)
    np.testing.assert_allclose(G, fd(lambda u: m.odometry_motion(pose, u), odo), atol=1e-8)


def test_unicycle_is_the_special_case():
    pose = np.array([1.0, 2.0, 0.5])
    odo = m.unicycle_to_odometry(0.2, 0.4, 0.1)
    out = m.odometry_motion(pose, odo)
    np.testing.assert_allclose(out, [1 + 0.02 * np.cos(0.5), 2 + 0.02 * np.sin(0.5), 0.54])


@pytest.mark.parametrize("pose", POSES)
def test_range_bearing_jacobians_match_finite_differences(pose):
    pt = np.array([2.5, -1.0])
    Hx, Hp = m.range_bearing_jacobians(pose, pt)
    np.testing.assert_allclose(Hx, fd(lambda p: m.range_bearing(p, pt), pose), atol=1e-7)
    np.testing.assert_allclose(Hp, fd(lambda q: m.range_bearing(pose, q), pt), atol=1e-7)


def test_residual_wraps_bearing():
    np.testing.assert_allclose(m.residual_rb([1.0, 3.1], [0.5, -3.1]), [0.5, 6.2 - 2 * np.pi])
    col = m.residual_rb(np.array([[1.0], [3.1]]), np.array([[0.5], [-3.1]]))
    assert col.shape == (2, 1) and col[1, 0] == pytest.approx(6.2 - 2 * np.pi)


@pytest.mark.parametrize("state", [[0, 0, 1.0, 0.5], [0.2, 0.1, 0.02, -0.01], [1, 1, -2.0, 0.3]])
def test_ball_rolling_model_and_jacobian(state):
    s = np.array(state, float)
    F = m.ball_rolling_jacobian(s, 0.1, 0.3)
    np.testing.assert_allclose(F, fd(lambda q: m.ball_rolling(q, 0.1, 0.3), s), atol=1e-6)
    out = m.ball_rolling(s, 0.1, 0.3)
    v0, v1 = np.hypot(*s[2:]), np.hypot(*out[2:])
    assert v1 == pytest.approx(max(v0 - 0.03, 0.0), abs=1e-12)


def test_ball_stops_and_does_not_reverse():
    s = np.array([0.0, 0.0, 0.1, 0.0])
    out = m.ball_rolling(s, 1.0, 0.3)
    assert out[2] == 0.0 and out[0] == pytest.approx(0.1 ** 2 / (2 * 0.3))
    np.testing.assert_array_equal(m.ball_stopped(np.array([1.0, 2.0, 3.0, 4.0])), [1, 2, 0, 0])


def test_detection_to_field_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    pose, P = np.array([1.0, -0.5, 0.3]), np.diag([0.02, 0.01, 0.003])
    z, R = np.array([2.0, 0.2]), np.diag([0.04, 0.0016])
    mean, C = m.detection_to_field(pose, P, z, R)
    poses = rng.multivariate_normal(pose, P, 200000)
    zs = rng.multivariate_normal(z, R, 200000)
    a = poses[:, 2] + zs[:, 1]
    pts = np.stack([poses[:, 0] + zs[:, 0] * np.cos(a), poses[:, 1] + zs[:, 0] * np.sin(a)], axis=1)
    np.testing.assert_allclose(pts.mean(axis=0), mean, atol=0.01)
    np.testing.assert_allclose(np.cov(pts.T), C, rtol=0.05, atol=2e-4)


def test_batched_models_agree_with_the_scalar_ones():
    """The batched forms used by the estimators against the reference functions above."""
    from oracles import batch_ball_predict, batch_range_bearing

    from estimators.ball import batch_detection_to_field
    from estimators.localization import LocalizerParams, SelfLocalizer
    from robocup_env.config import FieldConfig
    from robocup_env.field import Field

    gen = np.random.default_rng(7)
    poses = np.column_stack([gen.uniform(-4, 4, 6), gen.uniform(-3, 3, 6), gen.uniform(-3, 3, 6)])
    P = np.stack([np.diag(gen.uniform(0.001, 0.05, 3)) for _ in range(6)])
    # odometry prediction of the localiser
    loc = SelfLocalizer(Field(FieldConfig()), 6, LocalizerParams(process_floor=(0.0, 0.0, 0.0)))
    loc.x, loc.P = poses.copy(), P.copy()
    odo = np.column_stack([gen.uniform(0, 0.03, 6), gen.uniform(-0.01, 0.01, 6), gen.uniform(-0.1, 0.1, 6)])
    loc.predict(odo, 0.1)
    for i in range(6):
        F, G = m.odometry_jacobians(poses[i], odo[i])
        np.testing.assert_allclose(loc.x[i], m.odometry_motion(poses[i], odo[i]), atol=1e-12)
        np.testing.assert_allclose(loc.P[i], F @ P[i] @ F.T + G @ m.odometry_noise(odo[i], 0.2, 0.3, 0.0) @ G.T,
                                   atol=1e-12)
    # range/bearing and its Jacobian
    pts = gen.uniform(-4, 4, (6, 3, 2))
    zh, H = batch_range_bearing(poses, pts)
    for i in range(6):
        for k in range(3):
            np.testing.assert_allclose(zh[i, k], m.range_bearing(poses[i], pts[i, k]), atol=1e-12)
            np.testing.assert_allclose(H[i, k], m.range_bearing_jacobians(poses[i], pts[i, k])[0], atol=1e-12)
    # detections into the field frame
    z = np.column_stack([gen.uniform(0.5, 4, 6), gen.uniform(-0.4, 0.4, 6)])[:, None, :]
    R = np.tile(np.diag([0.04, 0.002]), (6, 1, 1, 1))
    p, C = batch_detection_to_field(poses, P, z, R)
    pv, Cv = batch_detection_to_field(poses, P, z, np.tile([0.04, 0.002], (6, 1, 1)))  # as variances
    np.testing.assert_array_equal(pv, p)
    np.testing.assert_allclose(Cv, C, atol=1e-15)
    for i in range(6):
        p1, C1 = m.detection_to_field(poses[i], P[i], z[i, 0], R[i, 0])
        np.testing.assert_allclose(p[i, 0], p1, atol=1e-12)
        np.testing.assert_allclose(C[i, 0], C1, atol=1e-12)
    # the rolling ball, away from the stopped model
    balls = np.column_stack([gen.uniform(-3, 3, 6), gen.uniform(-2, 2, 6), gen.uniform(0.2, 2, 6), gen.uniform(-2, 2, 6)])
    balls[0, 2:] = (0.01, 0.01)  # this one stops within the step
    x_new, F, stopped = batch_ball_predict(balls, 0.1, 0.3, 0.0)
    assert not stopped.any()
    for i in range(6):
        np.testing.assert_allclose(x_new[i], m.ball_rolling(balls[i], 0.1, 0.3), atol=1e-12)
        np.testing.assert_allclose(F[i], m.ball_rolling_jacobian(balls[i], 0.1, 0.3), atol=1e-9)
