"""Score every estimator on the same fixed seeds against ground truth.

Run::

    python -m benchmarks.estimation --seeds 0-19 --steps 1000 [--scenarios nominal,biased] [--yardsticks]
        [--json estimation.json]

Each seed plays ``--steps`` steps of a 4 v 4 match on the current field with both teams
driven by :class:`~agents.scripted.RandomWalker` acting on the *truth*, so every
estimator sees exactly the same trajectory and percepts. Per estimator the table gives:
self-pose RMSE (m, deg); ball RMSE over the steps with an estimate and ball
availability (share of robot-steps with an estimate within 0.5 m of the truth); the
ball GOSPA (one target, c = 1 m, p = 2, alpha = 2; m^2 per robot-step: d^2 for an
estimate within 1 m, 1 for a farther one, 0.5 for none); other
robots as GOSPA (c = 1 m, p = 2, alpha = 2; mean of the squared distance per
robot-step, split into localisation / missed / false parts); the self-pose ANEES
(mean NEES over all robot-steps; the bounds quoted are the 95 % chi-square bounds of an
average over seeds x robots samples at one time); the median NEES of the ball position
over the robot-steps with a ball estimate (1.39 for a consistent filter; the median,
because balls kicked out of a robot's view make the errors heavy tailed); and
microseconds of estimation per env step (all robots).

Scenarios (``--scenarios``, :data:`SCENARIOS`) are env overrides: ``loss30`` is a
Gilbert-Elliott burst loss with a stationary loss of 30 % (bad state 1/3 of the time,
mean burst 1 s; :func:`stationary_loss`), ``latency500`` a 0.5 s base latency, and
``biased`` / ``mirrored`` / ``ghost`` the faults of ``blue_2`` from 10 s on.

Extra blocks: the per-seed paired difference of every other estimator against ``ekf``
(run automatically) in the same scenario, mean and 95 % t interval over seeds
(:data:`PAIRED_KEYS`); message statistics of wrappers offering ``comm_stats()``; and the
reliability decisions of estimators whose beliefs carry ``trust`` (see
:class:`~benchmarks.metrics.TrustRecorder`: detection delay from the fault's onset,
detected share, false alarms as % of healthy teammate-seconds, the ball RMSE of the
faulty robot's healthy teammates and, when ``nominal`` ran too, the ratios to it).
``--yardsticks`` adds :mod:`benchmarks.yardsticks`; ``--estimators none`` skips the table.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time

from scipy.stats import chi2

import robocup_env
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief
from estimators.ekf import ball_params_for

from .metrics import ErrorAccumulator, TrustRecorder, paired_difference, reliability_summary
from .yardsticks import format_yardsticks, truth_driven_steps, yardsticks

ESTIMATORS = {"oracle": OracleBelief, "mean": MeanFusionBelief, "ekf": EKFBelief, "centralized": CentralizedBelief,
              "fused": FusedEKFBelief,
              # the fused wrapper with the windowed chi-square baseline, and without any assessment
              "fused_chi2": functools.partial(FusedEKFBelief, assessment="chi2"),
              "fused_none": functools.partial(FusedEKFBelief, assessment="none")}

#: Gilbert-Elliott burst loss of ``loss30``: P(bad) = 0.05 / (0.05 + 0.1) = 1/3 per
#: receiver, bursts of 1 / 0.1 = 10 control periods (1 s) on average; stationary loss
#: 1/3 * 0.86 + 2/3 * 0.02 = 0.30.
LOSS30 = {"comm.p_good_to_bad": 0.05, "comm.p_bad_to_good": 0.1, "comm.loss_good": 0.02, "comm.loss_bad": 0.86}
SCENARIOS: dict[str, dict] = {
    "nominal": {},
    "loss30": LOSS30,
    "latency500": {"comm.base_latency": 0.5},
    "biased": {"faults.biased_agent": "blue_2", "faults.bias_offset": 1.0, "faults.start_time": 10.0},
    "mirrored": {"faults.biased_agent": "blue_2", "faults.bias_mode": "mirror", "faults.start_time": 10.0},
    "ghost": {"faults.ghost_agent": "blue_2", "faults.start_time": 10.0},
}
#: summary keys compared seed by seed against ``ekf``
PAIRED_KEYS = ("ball_rmse_m", "ball_gospa_m2", "ball_availability", "gospa_m2")
TEAM_SIZE = 4  # the benchmark plays 4 v 4
COMM_KEYS = ("sent", "delivered", "lost", "late", "refused", "rejected", "budget", "used")


def stationary_loss(p_good_to_bad: float, p_bad_to_good: float, loss_good: float, loss_bad: float) -> float:
    """Long-run loss rate of a two-state Gilbert-Elliott channel: pi_bad * loss_bad +
    (1 - pi_bad) * loss_good with pi_bad = p_good_to_bad / (p_good_to_bad + p_bad_to_good)."""
    pi_bad = p_good_to_bad / (p_good_to_bad + p_bad_to_good)
    return pi_bad * loss_bad + (1.0 - pi_bad) * loss_good


def scenario_overrides(names: list[str]) -> dict[str, dict]:
    """The env overrides of each named scenario (in the given order).

    Raises:
        ValueError: naming an unknown scenario and the choices.
    """
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown scenario {unknown[0]!r}; choose from {sorted(SCENARIOS)}")
    return {n: dict(SCENARIOS[n]) for n in names}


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


def _fault_of(config) -> tuple[str | None, str, float]:
    """(faulty agent or None, TrustRecorder onset mode, start time) of the config's faults."""
    faults = getattr(config, "faults", None)
    if faults is None:
        return None, "pose", 0.0
    if getattr(faults, "biased_agent", ""):
        return faults.biased_agent, "pose", float(faults.start_time)
    if getattr(faults, "ghost_agent", ""):
        return faults.ghost_agent, "start", float(faults.start_time)
    return None, "pose", float(getattr(faults, "start_time", 0.0))


def _one_seed(estimator: str, seed: int, steps: int, unseen_move_rate: float | None, overrides: dict,
              ball_max_age: float | None = None) -> dict:
    """One seed: its ErrorAccumulator, TrustRecorder, comm counts, seconds played and timing."""
    base = robocup_env.parallel_env(team_size=TEAM_SIZE, max_cycles=steps, **overrides)
    changes = {k: v for k, v in (("unseen_move_rate", unseen_move_rate), ("max_age", ball_max_age)) if v is not None}
    if ball_max_age is not None:  # a ball kept longer may also grow vaguer before it is dropped
        changes["max_sigma"] = 2.0
    if estimator == "ekf" and changes:
        env = EKFBelief(base, ball=ball_params_for(base.config, **changes))
    else:
        env = ESTIMATORS[estimator](base)
    agents = env.possible_agents
    faulty, onset, start = _fault_of(base.config)
    errors, trust = ErrorAccumulator(consistency=True), TrustRecorder(agents, faulty, start, onset)
    has_trust, n = False, 0
    for _ in truth_driven_steps(env, seed, steps):
        truth = base.truth()
        errors.add(truth, env.beliefs, agents)
        trust.add(truth, env.beliefs)
        has_trust = has_trust or any(getattr(env.beliefs[a], "trust", None) for a in agents)  # beliefs may be lazy
        n += 1
    comm = dict(env.comm_stats()) if hasattr(env, "comm_stats") else None
    return {"errors": errors, "trust": trust.result() if has_trust else None, "comm": comm, "faulty": faulty,
            "seconds": n * base.config.dt, "est_s": env.estimate_seconds, "est_calls": env.estimate_calls}


def _comm_summary(seeds: list[dict]) -> dict:
    """Counts summed over seeds (``comm_stats()`` taken as totals over both teams, with
    ``used`` and ``budget`` in the same scope), budget used in % and messages per second
    per team."""
    tot = {k: sum(int(s["comm"].get(k, 0)) for s in seeds) for k in COMM_KEYS}
    seconds = sum(s["seconds"] for s in seeds)
    return {**tot, "budget_used_pct": 100.0 * tot["used"] / tot["budget"] if tot["budget"] else float("nan"),
            "msgs_per_s_per_team": tot["sent"] / (2 * seconds) if seconds else float("nan")}


def run(estimator: str, seeds: list[int], steps: int, unseen_move_rate: float | None = None, ball_max_age: float | None = None,
        scenario: str = "nominal", **overrides) -> dict:
    """Score one estimator on ``seeds``; ``unseen_move_rate`` overrides the EKF's
    ``BallParams`` value; ``overrides`` go to ``robocup_env.parallel_env`` (``scenario``
    only labels the row).

    Returns:
        the pooled summary (:meth:`ErrorAccumulator.summary` keys), ``anees_bounds``,
        ``us_per_step``, ``ball_by_age``, ``per_seed`` (one summary per seed, with its
        ``seed``), ``ball_sq_errors_by_agent``, and when available ``comm`` (message
        statistics) and ``reliability`` (with ``faulty_agent`` and ``healthy_ball_rmse_m``).
    """
    pooled = ErrorAccumulator(consistency=True)
    per_seed = [_one_seed(estimator, s, steps, unseen_move_rate, overrides, ball_max_age) for s in seeds]
    for r in per_seed:
        pooled.merge(r["errors"])
    M = len(seeds) * 2 * TEAM_SIZE
    lo, hi = chi2.ppf([0.025, 0.975], 3 * M) / M
    row = {"estimator": estimator, "scenario": scenario, **pooled.summary(), "anees_bounds": [float(lo), float(hi)],
           "us_per_step": 1e6 * sum(r["est_s"] for r in per_seed) / max(sum(r["est_calls"] for r in per_seed), 1),
           "ball_by_age": pooled.ball_by_age(),
           "per_seed": [{"seed": s, **r["errors"].summary()} for s, r in zip(seeds, per_seed)],
           "ball_sq_errors_by_agent": pooled.ball_sq_errors_by_agent()}
    if per_seed and all(r["comm"] is not None for r in per_seed):
        row["comm"] = _comm_summary(per_seed)
    if per_seed and any(r["trust"] is not None for r in per_seed):
        faulty = per_seed[0]["faulty"]
        results = [r["trust"] for r in per_seed if r["trust"] is not None]
        for s, r in zip(row["per_seed"], per_seed):
            s["reliability"] = r["trust"]
        row["reliability"] = {"faulty_agent": faulty, **reliability_summary(results)}
        if faulty is not None:
            row["reliability"]["healthy_ball_rmse_m"] = pooled.ball_rmse_of(_healthy_mates(faulty))
    return row


def _healthy_mates(faulty: str, team_size: int = TEAM_SIZE) -> list[str]:
    team = faulty.split("_")[0]
    return [f"{team}_{k}" for k in range(team_size) if f"{team}_{k}" != faulty]


def _rmse_of(row: dict, agents: list[str]) -> float:
    sq = row["ball_sq_errors_by_agent"]
    sse, n = sum(sq.get(a, [0.0, 0])[0] for a in agents), sum(sq.get(a, [0.0, 0])[1] for a in agents)
    return (sse / n) ** 0.5 if n else float("nan")


def add_comparisons(rows: list[dict]) -> None:
    """Add ``paired_vs_ekf`` (:data:`PAIRED_KEYS` -> :func:`paired_difference`) to every
    non-ekf row with an ekf row of the same scenario and seeds, and ``vs_nominal`` (ball
    RMSE ratios, all robots and the healthy teammates) to every fault row with a nominal
    row of the same estimator."""
    by = {(r["scenario"], r["estimator"]): r for r in rows}
    for r in rows:
        ref = by.get((r["scenario"], "ekf"))
        if r["estimator"] != "ekf" and ref is not None:
            if [s["seed"] for s in ref["per_seed"]] != [s["seed"] for s in r["per_seed"]]:
                raise ValueError(f"paired differences need the same seeds: {r['estimator']} vs ekf in {r['scenario']}")
            r["paired_vs_ekf"] = {k: paired_difference([s[k] for s in r["per_seed"]], [s[k] for s in ref["per_seed"]])
                                  for k in PAIRED_KEYS}
        nominal = by.get(("nominal", r["estimator"]))
        faulty = r.get("reliability", {}).get("faulty_agent")
        if faulty and nominal is not None and r is not nominal:
            mates = _healthy_mates(faulty)
            r["vs_nominal"] = {"ball_rmse_ratio": r["ball_rmse_m"] / nominal["ball_rmse_m"],
                               "nominal_healthy_ball_rmse_m": _rmse_of(nominal, mates),
                               "healthy_ball_rmse_ratio": r["reliability"]["healthy_ball_rmse_m"] / _rmse_of(nominal, mates)}


def run_all(estimators: list[str], scenarios: dict[str, dict], seeds: list[int], steps: int,
            unseen_move_rate: float | None = None, ball_max_age: float | None = None, **overrides) -> list[dict]:
    """Every estimator in every scenario (``ekf`` added when another estimator needs it as
    the paired reference), with :func:`add_comparisons` applied."""
    names = list(estimators)
    if "ekf" not in names and names:
        names.append("ekf")
    rows = [run(n, seeds, steps, unseen_move_rate, ball_max_age, scenario=sc, **{**overrides, **ov})
            for sc, ov in scenarios.items() for n in names]
    add_comparisons(rows)
    return rows


def _fmt_diff(d: dict, scale: float = 1.0, digits: int = 3) -> str:
    lo, hi = (scale * x for x in d["ci95"])
    return f"{scale * d['mean']:+.{digits}f} [{lo:+.{digits}f}, {hi:+.{digits}f}]"


def format_table(rows: list[dict], scenarios: dict[str, dict]) -> list[str]:
    """The estimator table, one group per scenario (a scenario line before each group)."""
    lines = [f"{'estimator':<10}{'self m':>8}{'self deg':>9}{'ball m':>8}{'ball avail':>11}{'ball GOSPA':>11}{'GOSPA':>8}"
             f"{'loc':>7}{'miss':>7}{'false':>7}{'ANEES':>8}{'bounds':>15}{'ball NEES':>10}{'us/step':>9}"]
    for sc, ov in scenarios.items():
        if len(scenarios) > 1 or sc != "nominal":
            lines.append(f"-- scenario {sc}" + (": " + ", ".join(f"{k}={v}" for k, v in ov.items()) if ov else ""))
        for r in (r for r in rows if r["scenario"] == sc):
            b = r["anees_bounds"]
            lines.append(f"{r['estimator']:<10}{r['self_pos_rmse_m']:>8.3f}{r['self_heading_rmse_deg']:>9.2f}"
                         f"{r['ball_rmse_m']:>8.3f}{100 * r['ball_availability']:>10.1f}%{r['ball_gospa_m2']:>11.3f}"
                         f"{r['gospa_m2']:>8.2f}{r['gospa_localisation_m2']:>7.2f}{r['gospa_missed_m2']:>7.2f}"
                         f"{r['gospa_false_m2']:>7.2f}{r['self_anees']:>8.2f}   [{b[0]:.2f}, {b[1]:.2f}]"
                         f"{r['ball_nees_median']:>10.2f}{r['us_per_step']:>9.0f}")
    return lines


def format_blocks(rows: list[dict]) -> list[str]:
    """Paired differences, message statistics and reliability decisions (where present)."""
    lines = []
    paired = [r for r in rows if "paired_vs_ekf" in r]
    if paired:
        n = paired[0]["paired_vs_ekf"]["ball_rmse_m"]["n"]
        lines.append(f"paired difference to ekf, mean [95 % CI] over {n} seeds: ball RMSE m, ball GOSPA m^2, "
                     "ball avail (points), GOSPA m^2")
        for r in paired:
            p = r["paired_vs_ekf"]
            lines.append(f"{r['scenario']:<11}{r['estimator']:<12}{_fmt_diff(p['ball_rmse_m'])}   "
                         f"{_fmt_diff(p['ball_gospa_m2'])}   {_fmt_diff(p['ball_availability'], 100, 1)}   "
                         f"{_fmt_diff(p['gospa_m2'], 1, 2)}")
    comm = [r for r in rows if "comm" in r]
    if comm:
        lines.append("messages (all seeds): sent, lost, late, rejected, budget used, msg/s/team")
        for r in comm:
            c = r["comm"]
            lines.append(f"{r['scenario']:<11}{r['estimator']:<12}{c['sent']:>7}{c['lost']:>7}{c['late']:>7}"
                         f"{c['rejected']:>7}{c['budget_used_pct']:>8.1f}%{c['msgs_per_s_per_team']:>8.2f}")
    rel = [r for r in rows if "reliability" in r]
    if rel:
        lines.append("reliability: faulty robot, detected share, median delay s (all / detected), false alarms "
                     "% of teammate-s, healthy mates' ball RMSE m (x nominal)")
        for r in rel:
            q = r["reliability"]
            med = q["detection_delay_median_s"]
            ratio = r.get("vs_nominal", {}).get("healthy_ball_rmse_ratio")
            if q["faulty_agent"] is None:
                detection = f"{'-':<8}{'-':>7}  {'-':>6} / -  "
            else:
                detection = (f"{q['faulty_agent']:<8}{100 * q['detected_share']:>6.0f}%  "
                             f"{'never' if med is None else f'{med:.1f}':>6} / {q['detection_delay_median_detected_s']:.1f}")
            lines.append(f"{r['scenario']:<11}{r['estimator']:<12}{detection}{q['false_alarm_pct']:>8.2f}%"
                         + ("" if q["faulty_agent"] is None else f"{q['healthy_ball_rmse_m']:>8.3f}")
                         + ("" if ratio is None else f" (x{ratio:.2f})"))
    return lines


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.estimation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--estimators", default="oracle,mean,ekf,centralized,fused", help="comma-separated, or 'none' (yardsticks only)")
    ap.add_argument("--scenarios", default="nominal", help=f"comma-separated, from {', '.join(SCENARIOS)}")
    ap.add_argument("--sensor-mode", default="camera", choices=["camera", "global_eye"])
    ap.add_argument("--ball-ages", action="store_true",
                    help="also print ball RMSE and median NEES by the age of the estimate")
    ap.add_argument("--unseen-move-rate", type=float, default=None,
                    help="the EKF's BallParams.unseen_move_rate (m^2/s; default: its own)")
    ap.add_argument("--ball-max-age", type=float, default=None,
                    help="the EKF's BallParams.max_age (s an unseen ball is kept; default 2), with max_sigma 2 m")
    ap.add_argument("--yardsticks", action="store_true", help="also print the no-estimator yardsticks")
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def _choices(args: argparse.Namespace) -> tuple[list[str], dict[str, dict]]:
    """The estimator names and scenario overrides asked for.

    Raises:
        ValueError: an unknown estimator or scenario (naming the choices), or a scenario
            whose overrides this build's config rejects.
    """
    names = [] if args.estimators == "none" else args.estimators.split(",")
    for n in names:
        if n not in ESTIMATORS:
            raise ValueError(f"unknown estimator {n!r}; choose from {sorted(ESTIMATORS)}")
    scenarios = scenario_overrides(args.scenarios.split(","))
    for sc, ov in scenarios.items():
        try:
            robocup_env.make_config(team_size=TEAM_SIZE, sensor_mode=args.sensor_mode, **ov)
        except ValueError as e:
            raise ValueError(f"scenario {sc!r} cannot be built: {e}") from None
    return names, scenarios


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    seeds = parse_seeds(args.seeds)
    try:
        names, scenarios = _choices(args)
    except ValueError as e:
        print(e, file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = run_all(names, scenarios, seeds, args.steps, args.unseen_move_rate, args.ball_max_age,
                   sensor_mode=args.sensor_mode)
    out: dict = {"seeds": seeds, "steps": args.steps, "sensor_mode": args.sensor_mode, "scenarios": scenarios, "rows": rows}
    if args.yardsticks:
        out["yardsticks"] = yardsticks(seeds, args.steps, sensor_mode=args.sensor_mode)
    print(f"{len(seeds)} seeds x {args.steps} steps, 4 v 4, {args.sensor_mode} ({time.perf_counter() - t0:.0f} s)")
    if rows:
        print("\n".join(format_table(rows, scenarios) + format_blocks(rows)))
    if args.ball_ages:
        print("ball by age of the estimate (s since last seen): count, RMSE m, median NEES (1.39 if consistent)")
        for r in rows:
            if r["estimator"] == "oracle":
                continue
            cells = [f"[{b['age_from_s']:g}, {b['age_to_s']:g}): {b['count']}, {b['rmse_m']:.2f}, {b['nees_median']:.1f}"
                     for b in r["ball_by_age"]]
            label = r["estimator"] if len(scenarios) == 1 else f"{r['scenario']}/{r['estimator']}"
            print(f"{label:<10}" + "   ".join(cells))
    if args.yardsticks:
        print(format_yardsticks(out["yardsticks"]))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
