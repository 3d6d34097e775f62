import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from estimators.fusion import (
    associate,
    chi2_bound,
    chi2_gate,
    chi2_isf,
    chi2_sf,
    covariance_intersection,
    information_fusion,
    merge_track_sets,
    nis,
    random_walk_position,
)

P1 = np.array([[0.09, 0.03], [0.03, 0.04]])
P2 = np.array([[0.02, -0.01], [-0.01, 0.12]])


def _spd(rng, d):
    A = rng.normal(size=(d, d))
    return A @ A.T + 0.1 * np.eye(d)


@pytest.mark.parametrize("d", [2, 4])
def test_information_fusion_equals_kalman_update(d):
    rng = np.random.default_rng(0)
    x1, x2 = rng.normal(size=d), rng.normal(size=d)
    Pa, Pb = _spd(rng, d), _spd(rng, d)
    kf = KalmanFilter(dim_x=d, dim_z=d)
    kf.x, kf.P, kf.H, kf.R = x1.copy(), Pa.copy(), np.eye(d), Pb.copy()
    kf.update(x2)
    x, P = information_fusion(np.array([x1, x2]), np.array([Pa, Pb]))
    np.testing.assert_allclose(x, kf.x, atol=1e-9)
    np.testing.assert_allclose(P, kf.P, atol=1e-9)


def test_information_fusion_of_equal_sources_divides_covariance():
    x, P = information_fusion(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 3.0]]), np.array([P1] * 3))
    np.testing.assert_allclose(P, P1 / 3, atol=1e-12)
    np.testing.assert_allclose(x, [2.0, 1.0], atol=1e-12)


def test_information_fusion_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"information_fusion: means must be \(k, d\).*got \(2, 2\) and \(2, 3, 3\)"):
        information_fusion(np.zeros((2, 2)), np.zeros((2, 3, 3)))


def test_ci_with_one_weight_one_is_that_source():
    xs = np.array([[1.0, 2.0], [-1.0, 0.5]])
    for i, w in enumerate(([1.0, 0.0], [0.0, 1.0])):
        x, P, weights = covariance_intersection(xs, np.array([P1, P2]), weights=np.array(w))
        np.testing.assert_allclose(x, xs[i], atol=1e-12)
        np.testing.assert_allclose(P, [P1, P2][i], atol=1e-12)
        np.testing.assert_array_equal(weights, w)


def test_ci_default_weights_are_inverse_trace():
    _, _, w = covariance_intersection(np.zeros((3, 2)), np.array([np.eye(2), 4 * np.eye(2), 0.5 * np.diag([1.0, 3.0])]))
    # traces 2, 8, 2 -> 1/2 : 1/8 : 1/2
    np.testing.assert_allclose(w, [4 / 9, 1 / 9, 4 / 9], atol=1e-12)


def test_ci_of_identical_sources_is_that_source():
    x, P, _ = covariance_intersection(np.array([[0.5, 0.5]] * 3), np.array([P1] * 3))
    np.testing.assert_allclose(P, P1, atol=1e-12)  # no information is gained from correlated copies
    np.testing.assert_allclose(x, [0.5, 0.5], atol=1e-12)


def test_ci_optimal_minimises_trace():
    rng = np.random.default_rng(3)
    covs2 = np.array([P1, P2])
    _, P_opt, w_opt = covariance_intersection(np.zeros((2, 2)), covs2, optimal=True)
    grid = [np.trace(covariance_intersection(np.zeros((2, 2)), covs2, weights=np.array([a, 1 - a]))[1])
            for a in np.linspace(0, 1, 1001)]
    assert np.trace(P_opt) <= min(grid) + 1e-9
    assert 0 < w_opt[0] < 1 and abs(w_opt.sum() - 1) < 1e-12
    covs3 = np.array([_spd(rng, 2) for _ in range(3)])
    _, P3, w3 = covariance_intersection(np.zeros((3, 2)), covs3, optimal=True)
    sample = rng.dirichlet(np.ones(3), 2000)
    best = min(np.trace(covariance_intersection(np.zeros((3, 2)), covs3, weights=w)[1]) for w in sample)
    assert np.trace(P3) <= best + 1e-9
    assert (w3 >= 0).all() and abs(w3.sum() - 1) < 1e-12


def test_ci_optimal_picks_the_end_when_one_source_dominates():
    _, P, w = covariance_intersection(np.zeros((2, 2)), np.array([0.01 * np.eye(2), np.eye(2)]), optimal=True)
    np.testing.assert_allclose(w, [1.0, 0.0])
    np.testing.assert_allclose(P, 0.01 * np.eye(2), atol=1e-14)


def _correlated_errors(rng, Pa, Pb, rho, n):
    """n samples of jointly Gaussian errors (e1, e2) with covs Pa, Pb and cross-covariance rho La Lb'."""
    La, Lb = np.linalg.cholesky(Pa), np.linalg.cholesky(Pb)
    z1, z2 = rng.normal(size=(2, n, 2))
    e1 = z1 @ La.T
    e2 = (rho * z1 + np.sqrt(1 - rho ** 2) * z2) @ Lb.T
    return e1, e2


def _fused_errors(e1, e2, Pa, Pb, w):
    """Errors of the (linear) CI estimate x = P (w1 Pa^-1 e1 + w2 Pb^-1 e2), which does not depend on the errors."""
    Ia, Ib = np.linalg.inv(Pa), np.linalg.inv(Pb)
    P = np.linalg.inv(w[0] * Ia + w[1] * Ib)
    return e1 @ (P @ (w[0] * Ia)).T + e2 @ (P @ (w[1] * Ib)).T


@pytest.mark.parametrize("rho", [-0.9, 0.0, 0.6, 0.99])
@pytest.mark.parametrize("optimal", [False, True])
def test_ci_is_consistent_for_correlated_sources(rho, optimal):
    rng = np.random.default_rng(11)
    n = 40_000
    e1, e2 = _correlated_errors(rng, P1, P2, rho, n)
    truth = np.array([1.0, -2.0])
    x, P_ci, w = covariance_intersection(np.array([truth + e1[0], truth + e2[0]]), np.array([P1, P2]), optimal=optimal)
    np.testing.assert_allclose(x - truth, _fused_errors(e1[:1], e2[:1], P1, P2, w)[0], atol=1e-12)
    err = _fused_errors(e1, e2, P1, P2, w)
    P_emp = err.T @ err / n
    # sampling error of a covariance entry is about sqrt(2 / n) (1.7 %) of its scale
    assert np.linalg.eigvalsh(P_ci - P_emp).min() >= -0.03 * np.trace(P_ci)


def test_information_fusion_is_overconfident_for_correlated_sources():
    # the counterpart of the CI test: the same check fails for the independent-errors rule
    rng = np.random.default_rng(11)
    n = 40_000
    e1, e2 = _correlated_errors(rng, P1, P2, 0.99, n)
    _, P_info = information_fusion(np.zeros((2, 2)), np.array([P1, P2]))
    Ia, Ib = np.linalg.inv(P1), np.linalg.inv(P2)
    err = (e1 @ Ia.T + e2 @ Ib.T) @ P_info.T
    P_emp = err.T @ err / n
    assert np.linalg.eigvalsh(P_info - P_emp).min() < -0.1 * np.trace(P_info)


def test_ci_rejects_bad_weights():
    covs = np.array([P1, P2])
    with pytest.raises(ValueError, match=r"covariance_intersection: weights=\[0.5, 0.6\] \(must be 2 numbers >= 0 summing to 1\)"):
        covariance_intersection(np.zeros((2, 2)), covs, weights=np.array([0.5, 0.6]))
    with pytest.raises(ValueError, match=r"weights=\[1.5, -0.5\]"):
        covariance_intersection(np.zeros((2, 2)), covs, weights=np.array([1.5, -0.5]))
    with pytest.raises(ValueError, match="give weights or optimal=True, not both"):
        covariance_intersection(np.zeros((2, 2)), covs, weights=np.array([0.5, 0.5]), optimal=True)


def test_nis_and_gate():
    assert nis([1.0, 0.0], 0.5 * np.eye(2), [0.0, 0.0], 0.5 * np.eye(2)) == pytest.approx(1.0, abs=1e-12)
    assert nis([0.0, 3.0], np.diag([1.0, 4.0]), [0.0, 0.0], np.diag([1.0, 5.0])) == pytest.approx(1.0, abs=1e-12)
    assert chi2_bound(2) == pytest.approx(9.2103404, abs=1e-6)
    assert chi2_bound(3, 0.95) == pytest.approx(7.8147279, abs=1e-6)
    assert chi2_gate(9.21, 2) and not chi2_gate(9.211, 2)
    assert chi2_gate(7.81, 3, prob=0.95) and not chi2_gate(7.82, 3, prob=0.95)
    with pytest.raises(ValueError, match=r"chi2_bound: dof=0 \(must be an integer >= 1\)"):
        chi2_gate(1.0, 0)


def test_chi2_tails_equal_scipy_stats_bit_for_bit():
    """The trust and shift tests' p-values: the same floats as ``scipy.stats.chi2``,
    including 0, negative and infinite values and NaN."""
    gen = np.random.default_rng(3)
    xs = np.concatenate([gen.exponential(4.0, 300) * 10.0 ** gen.uniform(-3, 2, 300), [0.0, -0.0, -1e-12, np.inf, np.nan]])
    for x in xs:
        for dof in (1, 2, 4, 10):
            np.testing.assert_array_equal(chi2_sf(float(x), dof), float(chi2.sf(x, dof)))
    for p in np.concatenate([10.0 ** gen.uniform(-300, 0, 200), [0.0, 1.0, 0.5]]):
        np.testing.assert_array_equal(chi2_isf(float(p), 2), float(chi2.isf(p, 2)))
    assert chi2_sf(chi2_bound(2), 2) == pytest.approx(0.01, abs=1e-12)


def test_random_walk_position_single_and_batched():
    mean, cov = random_walk_position(np.array([1.0, 2.0]), P1, dt=2.0, speed_sigma=0.3)
    np.testing.assert_array_equal(mean, [1.0, 2.0])
    np.testing.assert_allclose(cov, P1 + 0.36 * np.eye(2), atol=1e-15)
    means, covs = random_walk_position(np.zeros((3, 2)), np.array([P1, P2, P1]), dt=0.5, speed_sigma=0.2)
    assert means.shape == (3, 2) and covs.shape == (3, 2, 2)
    np.testing.assert_allclose(covs[1], P2 + 0.01 * np.eye(2), atol=1e-15)
    np.testing.assert_allclose(random_walk_position(np.zeros(2), P1, -2.0, 0.3)[1], cov, atol=1e-15)
    with pytest.raises(ValueError, match=r"random_walk_position: speed_sigma=-0.1 \(must be finite and >= 0\)"):
        random_walk_position(np.zeros(2), P1, 1.0, -0.1)


def test_associate_planted_permutation_with_outlier():
    rng = np.random.default_rng(5)
    a = np.array([[0.0, 0.0], [1.5, 0.5], [-2.0, 1.0], [3.0, -1.5], [0.5, 2.5]])
    perm = np.array([3, 0, 4, 1, 2])  # b[j] is a noisy copy of a[perm[j]]
    b = a[perm] + rng.normal(0, 0.05, (5, 2))
    b[2] += [2.0, 0.0]  # the copy of a[4] moved 2 m: beyond the gate of every point
    covs_a, covs_b = np.tile(0.01 * np.eye(2), (5, 1, 1)), np.tile(0.01 * np.eye(2), (5, 1, 1))
    ia, ib = associate(a, covs_a, b, covs_b)
    np.testing.assert_array_equal(ia, [0, 1, 2, 3])
    np.testing.assert_array_equal(ib, [1, 3, 4, 0])  # a[i] with b[j] where perm[j] == i; a[4] unmatched
    assert ia.dtype.kind == "i" and ib.dtype.kind == "i"
    # a larger gate lets the outlier in (its cost: 2 m at sigma 0.14 m, about 200)
    assert len(associate(a, covs_a, b, covs_b, gate=400.0)[0]) == 5
    empty = associate(np.zeros((0, 2)), np.zeros((0, 2, 2)), b, covs_b)
    assert empty[0].shape == (0,) and empty[1].shape == (0,)


def test_associate_prefers_more_pairs_then_lower_cost():
    # a0 is nearest b0, but taking that pair would leave a1 unmatched: two gated pairs win
    a = np.array([[0.0, 0.0], [0.6, 0.0]])
    b = np.array([[0.1, 0.0], [-0.5, 0.0]])
    covs = np.tile(0.05 * np.eye(2), (2, 1, 1))
    ia, ib = associate(a, covs, b, covs, gate=9.21)
    np.testing.assert_array_equal(ia, [0, 1])
    np.testing.assert_array_equal(ib, [1, 0])


def _track_set(truth, idx, rng, sigma, age):
    means = truth[idx] + rng.normal(0, sigma, (len(idx), 2))
    return means, np.tile(sigma ** 2 * np.eye(2), (len(idx), 1, 1)), np.full(len(idx), age)


def test_merge_track_sets_three_overlapping_sources():
    rng = np.random.default_rng(8)
    truth = np.array([[-3.0, 0.0], [-1.0, 1.0], [0.0, -1.0], [2.0, 2.0], [3.5, -2.0]])
    sets = [_track_set(truth, [0, 1, 2], rng, 0.1, 0.5),
            _track_set(truth, [2, 3, 1], rng, 0.1, 0.2),
            _track_set(truth, [4, 2], rng, 0.1, 1.0)]
    for rule in ("ci", "information"):
        means, covs, ages, support = merge_track_sets(sets, rule=rule)
        assert means.shape == (5, 2) and covs.shape == (5, 2, 2)
        # clusters in order of creation: source 0's robots 0-2, then robot 3 (source 1), then robot 4 (source 2)
        np.testing.assert_array_equal(support, [1, 2, 3, 1, 1])
        np.testing.assert_allclose(ages, [0.5, 0.2, 0.2, 0.2, 1.0])
        assert np.abs(means - truth).max() < 0.4
        assert support.dtype.kind == "i"
    _, covs_ci, _, _ = merge_track_sets(sets, rule="ci")
    _, covs_info, _, _ = merge_track_sets(sets, rule="information")
    np.testing.assert_allclose(covs_ci[2], 0.01 * np.eye(2), atol=1e-12)  # CI of equal covariances
    np.testing.assert_allclose(covs_info[2], 0.01 / 3 * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(covs_ci[0], sets[0][1][0])  # a single track is kept as it is


def test_merge_never_puts_two_tracks_of_one_source_in_a_cluster():
    close = np.array([[0.0, 0.0], [0.1, 0.0]])  # both gate with the single track of source 1
    covs = np.tile(0.04 * np.eye(2), (2, 1, 1))
    sets = [(close, covs, np.zeros(2)), (np.array([[0.05, 0.0]]), covs[:1], np.zeros(1))]
    means, _, _, support = merge_track_sets(sets)
    np.testing.assert_array_equal(support, [2, 1])
    empty = merge_track_sets([(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0))])
    assert [e.shape for e in empty] == [(0, 2), (0, 2, 2), (0,), (0,)]


def test_merge_rejects_bad_input():
    with pytest.raises(ValueError, match=r"merge_track_sets: rule='mean' \(must be 'ci' or 'information'\)"):
        merge_track_sets([], rule="mean")
    with pytest.raises(ValueError, match=r"source 0 must give means \(k, 2\), covs \(k, 2, 2\) and ages \(k,\); got \(2, 2\)"):
        merge_track_sets([(np.zeros((2, 2)), np.zeros((2, 2, 2)), np.zeros(3))])
