"""Score every estimator on the same fixed seeds against ground truth.

Run::

    python -m benchmarks.estimation --seeds 0-19 --steps 1000 [--json estimation.json]

Each seed plays ``--steps`` steps of a 4 v 4 match on the current field with both teams
driven by :class:`~agents.scripted.RandomWalker` acting on the *truth*, so every
estimator sees exactly the same trajectory and percepts. Per estimator the table gives:
self-pose RMSE (m, deg); ball RMSE over the steps with an estimate and ball
availability (share of robot-steps with an estimate within 0.5 m of the truth); other
robots as GOSPA (c = 1 m, p = 2, alpha = 2; mean of the squared distance per
robot-step, split into localisation / missed / false parts); the self-pose ANEES
(mean NEES over all robot-steps; the bounds quoted are the 95 % chi-square bounds of an
average over seeds x robots samples at one time); the median NEES of the ball position
over the robot-steps with a ball estimate (1.39 for a consistent filter; the median,
because balls kicked out of a robot's view make the errors heavy tailed); and
microseconds of estimation per env step (all robots).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from scipy.stats import chi2

import robocup_env
from agents.scripted import RandomWalker
from estimators import EKFBelief, MeanFusionBelief, OracleBelief
from estimators.ekf import ball_params_for
from estimators.wrappers import truth_beliefs

from .metrics import ErrorAccumulator

ESTIMATORS = {"oracle": OracleBelief, "mean": MeanFusionBelief, "ekf": EKFBelief}


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    if not out:
        raise ValueError(f"no seeds in {text!r}")
    return out


def run(estimator: str, seeds: list[int], steps: int, unseen_move_rate: float | None = None, **overrides) -> dict:
    """Score one estimator; ``unseen_move_rate`` overrides the EKF's ``BallParams`` value."""
    errors = ErrorAccumulator(consistency=True)
    est_s, est_calls = 0.0, 0
    for seed in seeds:
        base = robocup_env.parallel_env(team_size=4, max_cycles=steps, **overrides)
        if estimator == "ekf" and unseen_move_rate is not None:
            env = EKFBelief(base, ball=ball_params_for(base.config, unseen_move_rate=unseen_move_rate))
        else:
            env = ESTIMATORS[estimator](base)
        agents = env.possible_agents
        walkers = {a: RandomWalker(base.config) for a in agents}
        for i, a in enumerate(agents):
            walkers[a].reset(seed * 100 + i)
        env.reset(seed=seed)
        for _ in range(steps):
            tb = truth_beliefs(base.truth(), agents, 4)
            env.step({a: walkers[a].act(tb[a]) for a in env.agents})
            errors.add(base.truth(), env.beliefs, agents)
            if not env.agents:
                break
        est_s += env.estimate_seconds
        est_calls += env.estimate_calls
    M = len(seeds) * 8
    lo, hi = chi2.ppf([0.025, 0.975], 3 * M) / M
    return {"estimator": estimator, **errors.summary(), "anees_bounds": [float(lo), float(hi)],
            "us_per_step": 1e6 * est_s / max(est_calls, 1), "ball_by_age": errors.ball_by_age()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.estimation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--estimators", default="oracle,mean,ekf")
    ap.add_argument("--sensor-mode", default="camera", choices=["camera", "global_eye"])
    ap.add_argument("--ball-ages", action="store_true",
                    help="also print ball RMSE and median NEES by the age of the estimate")
    ap.add_argument("--unseen-move-rate", type=float, default=None,
                    help="the EKF's BallParams.unseen_move_rate (m^2/s; default: its own)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    names = args.estimators.split(",")
    for n in names:
        if n not in ESTIMATORS:
            print(f"unknown estimator {n!r}; choose from {sorted(ESTIMATORS)}", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    rows = [run(n, seeds, args.steps, args.unseen_move_rate, sensor_mode=args.sensor_mode) for n in names]
    print(f"{len(seeds)} seeds x {args.steps} steps, 4 v 4, {args.sensor_mode} ({time.perf_counter() - t0:.0f} s)")
    print(f"{'estimator':<10}{'self m':>8}{'self deg':>9}{'ball m':>8}{'ball avail':>11}{'GOSPA':>8}"
          f"{'loc':>7}{'miss':>7}{'false':>7}{'ANEES':>8}{'bounds':>15}{'ball NEES':>10}{'us/step':>9}")
    for r in rows:
        b = r["anees_bounds"]
        print(f"{r['estimator']:<10}{r['self_pos_rmse_m']:>8.3f}{r['self_heading_rmse_deg']:>9.2f}"
              f"{r['ball_rmse_m']:>8.3f}{100 * r['ball_availability']:>10.1f}%{r['gospa_m2']:>8.2f}"
              f"{r['gospa_localisation_m2']:>7.2f}{r['gospa_missed_m2']:>7.2f}{r['gospa_false_m2']:>7.2f}"
              f"{r['self_anees']:>8.2f}   [{b[0]:.2f}, {b[1]:.2f}]{r['ball_nees_median']:>10.2f}{r['us_per_step']:>9.0f}")
    if args.ball_ages:
        print("ball by age of the estimate (s since last seen): count, RMSE m, median NEES (1.39 if consistent)")
        for r in rows:
            if r["estimator"] == "oracle":
                continue
            cells = [f"[{b['age_from_s']:g}, {b['age_to_s']:g}): {b['count']}, {b['rmse_m']:.2f}, {b['nees_median']:.1f}"
                     for b in r["ball_by_age"]]
            print(f"{r['estimator']:<10}" + "   ".join(cells))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"seeds": seeds, "steps": args.steps, "sensor_mode": args.sensor_mode, "rows": rows}, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
