import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

from estimators.examples import (
    RLCParams,
    WheelParams,
    discretize,
    rlc_continuous,
    run_rlc,
    run_wheel,
    wheel_jacobian,
    wheel_step,
)


def test_exact_discretisation_matches_fine_euler_integration():
    Ac, Bc, _ = rlc_continuous(RLCParams())
    A, B = discretize(Ac, Bc, 0.1)
    np.testing.assert_allclose(A, expm(Ac * 0.1), atol=1e-12)
    x, h = np.zeros(3), 1e-5
    for _ in range(10000):  # integrate x' = A x + B u with u = 1 over 0.1 s
        x = x + h * (Ac @ x + Bc[:, 0])
    np.testing.assert_allclose(B[:, 0], x, atol=1e-5)


def test_wheel_jacobian_matches_finite_differences():
    p = WheelParams()
    x = np.array([0.01, -0.2, 0.7, 3.0])
    F = wheel_jacobian(x, p)
    eps = 1e-7
    num = np.stack([(wheel_step(x + d, 0.1, p) - wheel_step(x - d, 0.1, p)) / (2 * eps) for d in np.eye(4) * eps], axis=1)
    np.testing.assert_allclose(F, num, atol=1e-6)


@pytest.mark.parametrize("run, n", [(run_rlc, 3), (run_wheel, 4)])
def test_filtered_rmse_well_below_measurement_rmse(run, n):
    meas, est = run(seed=0).rmse()
    assert est < 0.25 * meas


@pytest.mark.slow
@pytest.mark.parametrize("run, n", [(run_rlc, 3), (run_wheel, 4)])
def test_nees_inside_chi_square_bounds(run, n):
    M = 50
    nees = np.array([run(seed=s).nees() for s in range(M)])  # (M, T)
    lo, hi = chi2.ppf([0.025, 0.975], n * M) / M
    anees = nees.mean(axis=0)
    assert lo <= anees[-1] <= hi
    assert np.mean((anees >= lo) & (anees <= hi)) > 0.9  # at 95 % bounds, most times inside


def test_seed_examples_command_writes_figures(tmp_path, capsys):
    from benchmarks.seed_examples import main
    assert main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "rlc_kf" in out and "wheel_ekf" in out
    import imageio.v3 as iio
    for name in ("rlc_kf.png", "wheel_ekf.png"):
        img = iio.imread(tmp_path / name)
        assert img.shape[0] > 300 and img.std() > 10
