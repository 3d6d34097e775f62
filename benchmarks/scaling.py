"""Cost per env-step against team size, 1 v 1 to 7 v 7: raw camera env, EKFBelief, FusedEKFBelief.

Run::

    python -m benchmarks.scaling [--sizes 1-7] [--steps 1500] [--repeats 3] [--plot docs/figures/scaling.png]

Each row steps an n v n camera env (the current field) with uniformly random actions,
raw and wrapped (the wrapped envs step a fifth and a tenth of ``--steps``), best of
``--repeats`` runs (:func:`benchmarks.throughput.steps_per_second`). The growth with the
number of robots R = 2 n is summarised by the exponent k of a least-squares fit
cost ~ R^k over the sizes (the aim of issue 9: no worse than linear, k <= 1) and by the
ratio cost(largest) / cost(smallest) against R(largest) / R(smallest).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .throughput import steps_per_second

#: label -> (wrapper class name in ``estimators`` or None, fraction of --steps it steps)
KINDS = {"raw": (None, 1.0), "EKF": ("EKFBelief", 0.2), "fused": ("FusedEKFBelief", 0.1)}


def cost_us(n: int, kind: str, steps: int, repeats: int) -> float:
    """Microseconds per env-step of an n v n camera env, raw or wrapped (``kind`` in :data:`KINDS`)."""
    import estimators
    import robocup_env
    wrapper, share = KINDS[kind]
    env = robocup_env.parallel_env(team_size=n, max_cycles=10 ** 9)
    if wrapper is not None:
        env = getattr(estimators, wrapper)(env)
    steps_per_second(env, 20, 1)  # warm-up: kernels loaded, first-call costs paid
    return 1e6 / steps_per_second(env, max(int(steps * share), 10), repeats)


def exponent(robots: list[int], costs: list[float]) -> float:
    """k of the least-squares fit log cost = k log robots + c."""
    return float(np.polyfit(np.log(robots), np.log(costs), 1)[0])


def run(sizes: list[int], steps: int, repeats: int) -> list[dict]:
    """One row per team size: n, robots and the us per step of every kind."""
    rows = []
    for n in sizes:
        rows.append({"n": n, "robots": 2 * n, **{k: cost_us(n, k, steps, repeats) for k in KINDS}})
    return rows


def plot(rows: list[dict], path: str) -> None:
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    robots = [r["robots"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    for kind in KINDS:
        costs = [r[kind] for r in rows]
        line, = ax.plot(robots, costs, marker="o", label=f"{kind} (k = {exponent(robots, costs):.2f})")
        ax.plot(robots, [costs[0] * R / robots[0] for R in robots], ls=":", color=line.get_color(), lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xticks(robots, [str(R) for R in robots])
    ax.set_xlabel("robots on the field (n v n)")
    ax.set_ylabel("us per env-step")
    ax.set_title("Cost per step against team size\n(dotted: linear growth from the smallest)", fontsize=10)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _sizes(text: str) -> list[int]:
    if "-" in text:
        a, b = (int(v) for v in text.split("-"))
        return list(range(a, b + 1))
    return [int(v) for v in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.scaling", description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1-7", help="team sizes n: a range a-b or a comma list (default 1-7)")
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--plot", default=None, help="write the figure here (PNG)")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    sizes = _sizes(args.sizes)
    if len(sizes) < 2 or min(sizes) < 1 or max(sizes) > 7:
        p.error(f"--sizes {args.sizes!r}: at least two team sizes in 1..7")
    rows = run(sizes, args.steps, args.repeats)
    print(f"{'team':<6}{'robots':>7}" + "".join(f"{k + ' us':>12}{k + ' us/robot':>16}" for k in KINDS))
    for r in rows:
        print(f"{r['n']}v{r['n']:<4}{r['robots']:>7}" + "".join(f"{r[k]:>12.0f}{r[k] / r['robots']:>16.1f}" for k in KINDS))
    robots = [r["robots"] for r in rows]
    growth = robots[-1] / robots[0]
    for kind in KINDS:
        costs = [r[kind] for r in rows]
        k = exponent(robots, costs)
        print(f"{kind}: cost ~ robots^{k:.2f}; {rows[-1]['n']}v{rows[-1]['n']} costs {costs[-1] / costs[0]:.2f} x "
              f"{rows[0]['n']}v{rows[0]['n']} for {growth:.0f} x the robots; aim no worse than linear (k <= 1) -> "
              f"{'met' if k <= 1.0 else 'not met'}")
    if args.plot:
        plot(rows, args.plot)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
