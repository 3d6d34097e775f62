"""The common-shift test (estimators/shift.py): calibration, power, robustness, windows."""

import numpy as np
import pytest
from scipy.stats import chi2

from estimators.shift import ShiftWindows, common_shift_test


def _items(rng, k, shift=(0.0, 0.0), sigma=0.4):
    """k differences with per-item covariances sigma^2 * (0.5 .. 2) I, shifted by ``shift``."""
    scale = rng.uniform(0.5, 2.0, k)
    S = (sigma ** 2) * scale[:, None, None] * np.eye(2)
    d = rng.normal(size=(k, 2)) * np.sqrt(S[:, 0, 0])[:, None] + np.asarray(shift)
    return d, S


def test_shift_estimate_is_the_weighted_mean_and_its_nis_is_chi_square():
    d = np.array([[1.0, 0.0], [0.0, 1.0]])
    S = np.array([np.eye(2) * 0.1, np.eye(2) * 0.3])
    t = common_shift_test(d, S, common=np.eye(2) * 0.05)
    # t = (sum S^-1)^-1 sum S^-1 d = (0.75, 0.25); cov = (10 + 10/3)^-1 I + 0.05 I
    assert t.shift == pytest.approx([0.75, 0.25])
    assert t.cov == pytest.approx(np.eye(2) * (0.075 + 0.05))
    assert t.nis == pytest.approx((0.75 ** 2 + 0.25 ** 2) / 0.125)
    # the sum uses S + C: 1 / 0.15 + 1 / 0.35
    assert t.total == pytest.approx(1 / 0.15 + 1 / 0.35)
    assert t.items == 2
    assert t.p == pytest.approx(min(1.0, 2 * min(chi2.sf(t.nis, 2), chi2.sf(t.total, 4))))


def test_one_item_is_its_own_nis():
    t = common_shift_test(np.array([[0.3, -0.4]]), np.array([np.eye(2) * 0.04]))
    assert t.nis == pytest.approx(0.25 / 0.04) and t.p == pytest.approx(chi2.sf(0.25 / 0.04, 2))


def test_no_shift_is_rarely_rejected_and_a_shift_is_found_better_than_by_the_summed_nis():
    """Fault-free items (consistent covariances) are rejected at p < 0.01 in about 1 % of
    the draws (measured 0.65 %); five items 0.6 m off, each seen through 0.4 m (0.3 to
    0.6 m), reject in 56 % of the draws, where their plain summed NIS on 10 dof does in 35 %."""
    rng = np.random.default_rng(0)
    h0 = np.array([common_shift_test(*_items(rng, 5)).p for _ in range(2000)])
    assert np.mean(h0 < 0.01) <= 0.012
    draws = [_items(rng, 5, shift=(0.48, 0.36)) for _ in range(2000)]
    h1 = np.array([common_shift_test(d, S).p for d, S in draws])
    plain = np.array([chi2.sf(np.einsum("ki,kij,kj->", d, np.linalg.inv(S), d), 10) for d, S in draws])
    assert np.mean(h1 < 0.01) > 0.5
    assert np.mean(h1 < 0.01) > np.mean(plain < 0.01) + 0.15


def test_one_wrong_association_is_left_out():
    rng = np.random.default_rng(1)
    d, S = _items(rng, 4, sigma=0.2)
    d[2] = (3.0, -2.0)  # an item matched to the wrong robot
    t = common_shift_test(d, S)
    assert t.items == 3 and t.p > 0.01
    d[:] += (1.0, 0.0)  # all shifted: the shift survives the drop
    assert common_shift_test(d, S).p < 1e-4


def test_mirror_shows_in_the_sum():
    """A mirrored robot's items are off by -2 p_k: no common shift, but the summed NIS rejects."""
    p = np.array([[2.0, 1.0], [-2.0, -1.5], [0.5, -2.5], [-1.0, 2.5]])
    t = common_shift_test(-2 * p, np.tile(np.eye(2) * 0.09, (4, 1, 1)))
    assert t.p < 1e-10


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"common_shift_test: d must be \(k, 2\) with k >= 1 and S \(k, 2, 2\); got \(0, 2\)"):
        common_shift_test(np.zeros((0, 2)), np.zeros((0, 2, 2)))
    with pytest.raises(ValueError, match=r"common must be \(2, 2\); got \(3, 3\)"):
        common_shift_test(np.zeros((1, 2)), np.eye(2)[None], np.eye(3))
    with pytest.raises(ValueError, match=r"invalid ShiftWindows: window=0"):
        ShiftWindows(0)


def test_windows_pool_reports_and_forget_old_ones():
    w = ShiftWindows(window=10.0)
    S = np.eye(2)[None] * 0.25
    one = w.add(0, 1, 0.0, np.array([[0.8, 0.0]]), S, np.zeros((2, 2)))
    two = w.add(0, 1, 3.0, np.array([[0.9, 0.1]]), S, np.zeros((2, 2)))
    assert two.items == 2 and two.p < one.p  # the same shift twice: stronger
    assert w.add(1, 0, 3.0, np.array([[0.0, 0.0]]), S, np.zeros((2, 2))).items == 1  # pairs are apart
    late = w.add(0, 1, 12.5, np.array([[0.0, 0.0]]), S, np.zeros((2, 2)))
    assert late.items == 2  # the item of t = 0 left the window, the one of t = 3 is kept
    w.reset()
    assert w.add(0, 1, 20.0, np.array([[0.0, 0.0]]), S, np.zeros((2, 2))).items == 1


def test_windows_take_common_as_optional_and_name_themselves_in_errors():
    S = np.eye(2)[None] * 0.25
    d = np.array([[0.8, 0.1]])
    without = ShiftWindows(window=10.0).add(0, 1, 0.0, d, S)
    zero = ShiftWindows(window=10.0).add(0, 1, 0.0, d, S, np.zeros((2, 2)))
    assert without.p == zero.p == common_shift_test(d, S).p  # no common error: 0, as common_shift_test's default
    w = ShiftWindows(window=10.0, n_agents=4)
    with pytest.raises(ValueError, match=r"ShiftWindows.add: common must be \(2, 2\); got \(3, 3\)"):
        w.add(0, 1, 0.0, d, S, np.eye(3))
    with pytest.raises(ValueError, match=r"ShiftWindows.add: teammate=4 \(must be an agent index in 0..3\)"):
        w.add(0, 4, 0.0, d, S)
