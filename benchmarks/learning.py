"""Learning curves of ``robocup-train`` runs: a table and a matplotlib plot.

Run::

    python -m benchmarks.learning --plot curves.png runs/eg_oracle runs/eg_ekf ...

Each argument is the output directory of one ``robocup-train`` run (its ``curve.csv``
and ``summary.json``). The table lists, per run: scenario, estimator, opponent, training
minutes (wall clock) and CPU-minutes (the trainer and its workers), timesteps, the goal
rate of the untrained policy (the evaluation at step 0), the best and the final goal rate
on the scenario's evaluation seeds, and the CPU-minutes at which the goal rate first
reached ``--target`` (if it did; the wall-clock minutes of that evaluation follow
the row). Time is counted in CPU-minutes because the machine may
be shared: an idle 2-core machine gives 2 CPU-minutes per minute, so the aims' 10 and 30
minutes are 20 and 60 CPU-minutes. A run started from another run's model
(``--init``, a curriculum) counts from that run's CPU time, so its curve continues the
first one's. ``--scripted striker`` adds a row per scenario with the scripted policy's
goal rate on the same seeds (``robocup-eval --policy striker``). The plot shows goal
rate against CPU-minutes, one line per run.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys


def read_run(path: str) -> dict:
    """A run's summary plus its curve rows (dicts of floats). A run stopped before its end
    has no ``summary.json``: then scenario and estimator come from the model spec of its
    last checkpoint and timesteps and time from the curve's last row (``interrupted``)."""
    with open(os.path.join(path, "curve.csv")) as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    try:
        with open(os.path.join(path, "summary.json")) as fh:
            summary = json.load(fh)
    except FileNotFoundError:
        summary = _from_checkpoint(path, rows[-1])
    offset, wall = 0.0, 0.0
    init = summary.get("init")
    if init:  # a curriculum: count from the clocks of the run that wrote the initial model
        first = os.path.dirname(init if os.path.isabs(init) else os.path.join(os.getcwd(), init))
        try:
            last = read_run(first)["curve"][-1]
            offset, wall = last.get("cpu_s", last["train_s"]), last["train_s"]
        except FileNotFoundError:
            print(f"warning: {path}: its initial run {first!r} is not there; its clocks start at 0", file=sys.stderr)
    for r in rows:
        r["cpu_min"] = (offset + r.get("cpu_s", r["train_s"])) / 60
        r["wall_min"] = (wall + r["train_s"]) / 60
    return {**summary, "curve": rows, "path": path, "name": os.path.basename(os.path.normpath(path)),
            "offset_cpu_min": offset / 60}


def _from_checkpoint(path: str, last: dict) -> dict:
    import zipfile

    step = int(last["timesteps"])
    with zipfile.ZipFile(os.path.join(path, "checkpoints", f"step_{step}.zip")) as zf:
        spec = json.loads(zf.read("robocup.json"))
    est = (spec["estimator"] or "raw").rsplit(".", 1)[-1].replace("Belief", "").lower()
    from agents.train import scenario_opponent
    scenario = spec["config"]["scenario"]
    return {"scenario": scenario, "estimator": est, "opponent": scenario_opponent(scenario), "timesteps": step,
            "train_s": last["train_s"], "interrupted": True}


def first_reach(curve: list[dict], target: float, clock: str = "cpu_min") -> float | None:
    """The ``clock`` of the first evaluation with goal rate >= ``target``, or None:
    ``"cpu_min"`` (CPU-minutes) or ``"wall_min"`` (wall-clock training minutes, evaluation
    excluded); a curriculum's clocks include its initial run's (:func:`read_run`)."""
    return next((r[clock] for r in curve if r["goal_rate"] >= target), None)


def plot(runs: list[dict], path: str, scripted: dict[str, float]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for run in runs:
        xs = [r["cpu_min"] for r in run["curve"]]
        ax.plot(xs, [r["goal_rate"] for r in run["curve"]], marker="o", ms=3, label=run["name"])
    for scen, rate in scripted.items():
        ax.axhline(rate, ls="--", lw=1, color="gray")
        ax.text(0, rate + 0.01, f"scripted Striker on {scen}", fontsize=7, color="gray")
    for minutes in (20, 60):
        ax.axvline(minutes, ls=":", lw=1, color="gray")
    ax.set_xlabel("training CPU-minutes (trainer + workers, evaluation excluded; 2 per minute on 2 idle cores)")
    ax.set_ylabel("goal rate on the evaluation seeds")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.learning", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="robocup-train output directories")
    p.add_argument("--plot", default=None, help="write the plot (PNG) here")
    p.add_argument("--target", type=float, default=0.9, help="goal rate whose first reach is reported")
    p.add_argument("--scripted", default=None, help="also evaluate this scripted policy (e.g. striker) per scenario")
    a = p.parse_args(argv)
    runs = [read_run(r) for r in a.runs]
    scripted: dict[str, float] = {}
    if a.scripted:
        from agents.train import OPPONENTS, evaluate, scenario_opponent, scenario_seeds
        for scen in sorted({r["scenario"] for r in runs}):
            res = evaluate(OPPONENTS[a.scripted], scenario_seeds(scen), OPPONENTS[scenario_opponent(scen)],
                           None, scenario=scen)
            scripted[scen] = res["goal_rate"]
    print(f"{'run':<22} {'scenario':<11} {'estimator':<9} {'opponent':<8} {'min':>5} {'CPU-min':>7} {'steps':>8} "
          f"{'untrained':>9} {'best':>5} {'final':>5} {'reach':>6}")
    for r in runs:
        c = r["curve"]
        reach = first_reach(c, a.target)
        note = " interrupted" if r.get("interrupted") else ""
        if reach is not None:
            note += f" (reached at {first_reach(c, a.target, 'wall_min'):.1f} min wall clock)"
        if r["offset_cpu_min"]:
            note += f" (from {os.path.basename(os.path.dirname(os.path.abspath(r['init'])))}: +{r['offset_cpu_min']:.1f} CPU-min)"
        print(f"{r['name']:<22} {r['scenario']:<11} {r['estimator']:<9} {r['opponent']:<8} {r['train_s'] / 60:>5.1f} "
              f"{c[-1]['cpu_min']:>7.1f} {r['timesteps']:>8} {c[0]['goal_rate']:>9.2f} {max(x['goal_rate'] for x in c):>5.2f} "
              f"{c[-1]['goal_rate']:>5.2f} {'-' if reach is None else f'{reach:.1f}':>6}{note}")
    for scen, rate in scripted.items():
        print(f"scripted {a.scripted} on {scen} (truth beliefs, vs {scenario_opponent(scen)}): goal rate {rate:.2f}")
    if a.plot:
        plot(runs, a.plot, scripted)
        print(f"plot: {a.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
