import numpy as np
import pytest
from oracles import batch_range_bearing
from reference import PoseEKF, odometry_jacobians, odometry_motion, odometry_noise

from estimators.bank import bank_predict, bank_update, cap_covariance
from robocup_env.geometry import wrap_angle

LANDMARKS = np.array([[4.5, 0.8], [4.5, -0.8], [3.2, 0.0], [0.0, 0.0], [0.0, 3.0], [-4.5, 3.0]])


def test_bank_matches_filterpy_on_random_sequences():
    rng = np.random.default_rng(42)
    N, T = 6, 200
    x0 = np.column_stack([rng.uniform(-3, 3, N), rng.uniform(-2, 2, N), rng.uniform(-3, 3, N)])
    P0 = np.tile(np.diag([0.04, 0.04, 0.01]), (N, 1, 1))
    refs = [PoseEKF(x0[i], P0[i]) for i in range(N)]
    x, P = x0.copy(), P0.copy()
    for _ in range(T):
        odo = np.column_stack([rng.uniform(0, 0.03, N), rng.uniform(-0.01, 0.01, N), rng.uniform(-0.1, 0.1, N)])
        Fs, Qs, xn = [], [], []
        for i in range(N):
            F, G = odometry_jacobians(x[i], odo[i])
            Qo = odometry_noise(odo[i], 0.2, 0.3)
            Fs.append(F)
            Qs.append(G @ Qo @ G.T)
            xn.append(odometry_motion(x[i], odo[i]))
            refs[i].predict_odometry(odo[i], Qo)
        x, P = bank_predict(np.array(xn), P, np.array(Fs), np.array(Qs))
        # a random subset of filters sees k random landmarks
        mask = rng.random(N) < 0.7
        k = 3
        idx = np.stack([rng.choice(len(LANDMARKS), k, replace=False) for _ in range(N)])
        pts = LANDMARKS[idx]
        zhat, H = batch_range_bearing(x, pts)
        R = np.tile(np.diag([0.05, 0.002]), (N, k, 1, 1))
        z = zhat + rng.normal(0, 1, zhat.shape) * np.sqrt([0.05, 0.002])
        y = z - zhat
        y[..., 1] = wrap_angle(y[..., 1])
        Rs = np.zeros((N, 2 * k, 2 * k))
        for j in range(k):
            Rs[:, 2 * j:2 * j + 2, 2 * j:2 * j + 2] = R[:, j]
        x, P, _ = bank_update(x, P, y.reshape(N, 2 * k), H.reshape(N, 2 * k, 3), Rs, mask)
        x[:, 2] = wrap_angle(x[:, 2])
        for i in np.flatnonzero(mask):
            refs[i].update_landmarks(z[i], R[i], pts[i])
    for i in range(N):
        np.testing.assert_allclose(x[i], refs[i].x[:, 0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(P[i], refs[i].P, atol=1e-9, rtol=0)


def test_masked_filters_are_untouched_bit_for_bit():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 3))
    P = np.tile(np.eye(3), (4, 1, 1))
    H = np.tile(np.eye(3)[:2], (4, 1, 1))
    mask = np.array([True, False, True, False])
    x2, P2, nis = bank_update(x, P, rng.normal(size=(4, 2)), H, np.tile(np.eye(2), (4, 1, 1)), mask)
    assert np.array_equal(x2[~mask], x[~mask]) and np.array_equal(P2[~mask], P[~mask])
    assert (nis[~mask] == 0).all() and (nis[mask] > 0).all()
    x3, P3 = bank_predict(x + 1, P, np.tile(np.eye(3), (4, 1, 1)), np.tile(np.eye(3), (4, 1, 1)), mask, x)
    assert np.array_equal(x3[~mask], x[~mask]) and np.array_equal(P3[mask], 2 * P[mask])


@pytest.mark.slow
def test_covariances_stay_symmetric_positive_definite_over_100000_steps():
    rng = np.random.default_rng(3)
    N = 10
    x = np.zeros((N, 3))
    P = np.tile(np.eye(3) * 0.01, (N, 1, 1))
    cap = np.array([36.0, 36.0, np.pi ** 2])
    for step in range(10000):  # 10 filters x 10,000 steps = 100,000 filter steps
        odo = np.column_stack([rng.uniform(0, 0.03, N), np.zeros(N), rng.uniform(-0.1, 0.1, N)])
        F = np.tile(np.eye(3), (N, 1, 1))
        Q = np.tile(np.diag([1e-4, 1e-4, 1e-4]), (N, 1, 1))
        x, P = bank_predict(x + odo, P, F, Q)
        P = cap_covariance(P, cap)
        if step % 3 == 0:  # a precise measurement now and then, long gaps otherwise
            seen = rng.random(N) < 0.5
            pts = LANDMARKS[rng.integers(0, len(LANDMARKS), (N, 1))]
            zhat, H = batch_range_bearing(x, pts)
            x, P, _ = bank_update(x, P, rng.normal(0, 0.01, (N, 2)), H[:, 0], np.tile(np.diag([1e-6, 1e-8]), (N, 1, 1)), seen)
    assert np.allclose(P, np.swapaxes(P, 1, 2), atol=1e-12)
    assert (np.linalg.eigvalsh(P) > 0).all()
    assert np.isfinite(P).all() and (np.diagonal(P, axis1=1, axis2=2) <= cap + 1e-9).all()


def test_cap_covariance_keeps_correlation():
    P = np.array([[[100.0, 8.0], [8.0, 1.0]]])
    C = cap_covariance(P, np.array([4.0, 4.0]))
    assert C[0, 0, 0] == pytest.approx(4.0) and C[0, 1, 1] == pytest.approx(1.0)
    corr = lambda M: M[0, 0, 1] / np.sqrt(M[0, 0, 0] * M[0, 1, 1])  # noqa: E731
    assert corr(C) == pytest.approx(corr(P))


def test_grouped_update_equals_stacked_joseph_update():
    from estimators.bank import bank_update_grouped
    rng = np.random.default_rng(5)
    N, n = 7, 3
    x = rng.normal(size=(N, n))
    A = rng.normal(size=(N, n, n))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(n)
    owner = np.sort(rng.integers(1, N, 15))  # filter 0 gets nothing and must stay unchanged
    H = rng.normal(size=(15, 2, n))
    y = rng.normal(size=(15, 2))
    r = rng.uniform(0.01, 1.0, (15, 2))
    x1, P1, nis1 = bank_update_grouped(x, P, owner, y, H, r)
    assert np.array_equal(x1[0], x[0]) and np.array_equal(P1[0], P[0]) and nis1[0] == 0
    for i in range(1, N):
        k = owner == i
        if not k.any():
            assert np.array_equal(x1[i], x[i])
            continue
        x2, P2, nis2 = bank_update(x[i:i + 1], P[i:i + 1], y[k].reshape(1, -1), H[k].reshape(1, -1, n),
                                   np.diag(r[k].ravel())[None])
        np.testing.assert_allclose(x1[i], x2[0], atol=1e-9)
        np.testing.assert_allclose(P1[i], P2[0], atol=1e-9)
        assert nis1[i] == pytest.approx(nis2[0], rel=1e-9)


@pytest.mark.parametrize("n", [2, 4])
def test_position_update_equals_the_general_update(n):
    from estimators.bank import bank_update_position, inverse2
    rng = np.random.default_rng(n)
    M = 50
    A = rng.normal(size=(M, n, n))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(n)
    B = rng.normal(size=(M, 2, 2))
    R = B @ np.swapaxes(B, 1, 2) + 0.01 * np.eye(2)
    x, z = rng.normal(size=(M, n)), rng.normal(size=(M, 2))
    H = np.broadcast_to(np.eye(n)[:2], (M, 2, n))
    x1, P1, nis1 = bank_update(x, P, z - x[:, :2], H, R)
    x2, P2, nis2 = bank_update_position(x, P, z, R)
    np.testing.assert_allclose(x2, x1, atol=1e-10, rtol=0)
    np.testing.assert_allclose(P2, P1, atol=1e-10, rtol=0)
    np.testing.assert_allclose(nis2, nis1, rtol=1e-10)
    np.testing.assert_allclose(inverse2(R) @ R, np.broadcast_to(np.eye(2), R.shape), atol=1e-9)
