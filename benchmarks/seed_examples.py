"""Regenerate the source study's two worked Kalman examples as PNG figures.

Run::

    python -m benchmarks.seed_examples [--out figures] [--seed 0]

Writes ``rlc_kf.png`` and ``wheel_ekf.png`` (input, true output, noisy measurement,
filtered output) and prints each example's measurement and estimate RMSE against the
true output, plus the average NEES over 50 runs at the last step with its 95 % bounds.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from scipy.stats import chi2

from estimators.examples import ExampleRun, run_rlc, run_wheel


def plot(run: ExampleRun, title: str, output_name: str, input_name: str, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax0.plot(run.t, run.u, color="black")
    ax0.set_ylabel(input_name)
    ax0.set_title(title)
    y = run.x[:, run.output_index]
    ax1.plot(run.t, run.z, ".", ms=2, color="0.6", label="measurement")
    ax1.plot(run.t, y, color="tab:blue", label="true output")
    ax1.plot(run.t, run.xhat[:, run.output_index], color="tab:red", lw=1.2, label="filtered")
    ax1.set_ylabel(output_name)
    ax1.set_xlabel("time (s)")
    ax1.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def anees(fn, n_state: int, runs: int = 50) -> tuple[float, float, float]:
    last = np.mean([fn(seed=s).nees()[-1] for s in range(runs)])
    lo, hi = chi2.ppf([0.025, 0.975], n_state * runs) / runs
    return float(last), float(lo), float(hi)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.seed_examples", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="figures")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for name, fn, n, title, yname, uname in (
        ("rlc_kf", run_rlc, 3, "Linear KF on the third-order RLC circuit", "u_2 (V)", "u_in (V)"),
        ("wheel_ekf", run_wheel, 4, "EKF on the wheel-and-damper system", "phi' (rad/s)", "torque (N m)"),
    ):
        run = fn(seed=args.seed)
        path = os.path.join(args.out, f"{name}.png")
        plot(run, title, yname, uname, path)
        meas, est = run.rmse()
        a, lo, hi = anees(fn, n)
        rows.append((name, meas, est, a, lo, hi, path))
    print(f"{'example':<10}{'meas RMSE':>11}{'est RMSE':>10}{'ANEES(50)':>11}{'95% bounds':>17}  figure")
    for name, meas, est, a, lo, hi, path in rows:
        print(f"{name:<10}{meas:>11.4f}{est:>10.4f}{a:>11.2f}   [{lo:.2f}, {hi:.2f}]  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
