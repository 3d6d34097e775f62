"""Policy evaluation over fixed seeds, with and without fusion.

Example::

    python -m benchmarks.policies --matchup team:fused team:ekf --seeds 0-49 --steps 2000

Each ``--matchup A B`` names two sides as ``POLICY:ESTIMATOR`` (a policy of
:data:`benchmarks.match.POLICIES` or the path of a saved stable-baselines3 model; an
estimator of :data:`benchmarks.match.ESTIMATORS`: ``oracle``, ``fused``, ``ekf``, ``mean``,
``centralized``, or ``raw`` for models on raw observations). A plays blue on even seeds and
red on odd ones (blue kicks off first), unless ``--no-swap``. Every matchup plays the same
seeds. Per matchup the report gives, from A's side: matches won, drawn and lost, goals
for and against per match, the goal difference per match with its 95 % t interval over the
seeds, A's possession share (:func:`benchmarks.match.play_match`), the estimation errors of
each side pooled over all its robot-steps, and the radio's messages per match of a side
whose estimator uses it; as a table, and all of it with the per-seed results as JSON
(``--json``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from .match import ESTIMATORS, play_match
from .metrics import ErrorAccumulator, paired_difference

__all__ = ["evaluate", "parse_side", "main"]


def parse_side(text: str) -> tuple[str, str]:
    """``"team:fused"`` -> ``("team", "fused")``; the policy part may be a file path."""
    policy, sep, estimator = text.rpartition(":")
    if not sep or not policy or estimator not in ESTIMATORS:
        raise ValueError(f"a side is POLICY:ESTIMATOR with ESTIMATOR one of {sorted(ESTIMATORS)}, got {text!r}")
    return policy, estimator


def parse_seeds(text: str) -> list[int]:
    """``"0-49"`` -> 0..49; ``"1,5,7"``; ``"0-9,20"``."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    if not out:
        raise ValueError(f"no seeds in {text!r}")
    return out


def evaluate(a: tuple[str, str], b: tuple[str, str], seeds: list[int], steps: int | None = None,
             swap: bool = True, progress: bool = False, **overrides: Any) -> dict[str, Any]:
    """Play side ``a`` against side ``b`` on every seed; see the module docstring.

    Returns:
        ``{"a", "b", "seeds", "steps", "swap", "won", "drawn", "lost", "goals_for",
        "goals_against" (means per match), "goal_difference" ({"mean", "ci95", "n"}),
        "possession" (A's mean share), "errors" ({"a", "b"}: pooled summaries, None when
        raw), "messages" ({"a", "b"}: messages sent per match, None without radio),
        "per_seed" (one dict per seed), "wall_time_s"}``.
    """
    t0 = time.perf_counter()
    pooled = {"a": ErrorAccumulator(), "b": ErrorAccumulator()}
    per_seed, sent = [], {"a": [], "b": []}
    for k, seed in enumerate(seeds):
        a_blue = not swap or seed % 2 == 0
        blue, red = (a, b) if a_blue else (b, a)
        rec = play_match(blue=blue, red=red, seed=seed, steps=steps, **overrides)
        side = {"a": "blue" if a_blue else "red", "b": "red" if a_blue else "blue"}
        t = rec.result["teams"]
        for s, team in side.items():
            if rec.errors[team] is not None:
                pooled[s].merge(rec.errors[team])
            if t[team]["comm"]:
                sent[s].append(t[team]["comm"]["sent"])
        per_seed.append({"seed": seed, "a_team": side["a"], "goals_for": t[side["a"]]["goals"],
                         "goals_against": t[side["b"]]["goals"], "possession": t[side["a"]]["possession"],
                         "errors_a": t[side["a"]]["errors"], "errors_b": t[side["b"]]["errors"]})
        if progress:
            sys.stderr.write(f"\r{a[0]}:{a[1]} vs {b[0]}:{b[1]}: seed {k + 1}/{len(seeds)}")
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    gf = np.array([r["goals_for"] for r in per_seed], dtype=float)
    ga = np.array([r["goals_against"] for r in per_seed], dtype=float)
    return {"a": list(a), "b": list(b), "seeds": list(seeds), "steps": steps, "swap": swap,
            "won": int((gf > ga).sum()), "drawn": int((gf == ga).sum()), "lost": int((gf < ga).sum()),
            "goals_for": float(gf.mean()), "goals_against": float(ga.mean()),
            "goal_difference": paired_difference(gf, ga),
            "possession": float(np.mean([r["possession"] for r in per_seed])),
            "errors": {s: (pooled[s].summary() if (a if s == "a" else b)[1] != "raw" else None) for s in ("a", "b")},
            "messages": {s: (float(np.mean(v)) if v else None) for s, v in sent.items()},
            "per_seed": per_seed, "wall_time_s": time.perf_counter() - t0}


def _err(e: dict | None, key: str, scale: float = 1.0, fmt: str = "{:.3f}") -> str:
    return "-" if e is None else fmt.format(scale * e[key])


def format_table(results: list[dict]) -> str:
    """One row per matchup, from side A's view; errors as ``A / B``."""
    head = (f"{'A':<14} {'B':<14} {'n':>3} {'W-D-L':>8} {'GF':>5} {'GA':>5} {'GD [95 % CI]':>22} {'poss A':>7} "
            f"{'ball RMSE m A / B':>18} {'ball avail % A / B':>19} {'self m A / B':>14} {'msg/match A':>12}")
    lines = [head]
    for r in results:
        gd = r["goal_difference"]
        ea, eb = r["errors"]["a"], r["errors"]["b"]
        msg = r["messages"]["a"]
        lines.append(
            f"{':'.join(r['a']):<14} {':'.join(r['b']):<14} {gd['n']:>3} {r['won']:>2}-{r['drawn']}-{r['lost']:<2} "
            f"{r['goals_for']:>5.2f} {r['goals_against']:>5.2f} "
            f"{gd['mean']:>+7.2f} [{gd['ci95'][0]:+.2f}, {gd['ci95'][1]:+.2f}] {100 * r['possession']:>6.1f}% "
            f"{_err(ea, 'ball_rmse_m') + ' / ' + _err(eb, 'ball_rmse_m'):>18} "
            f"{_err(ea, 'ball_availability', 100, '{:.1f}') + ' / ' + _err(eb, 'ball_availability', 100, '{:.1f}'):>19} "
            f"{_err(ea, 'self_pos_rmse_m') + ' / ' + _err(eb, 'self_pos_rmse_m'):>14} "
            f"{'-' if msg is None else f'{msg:.0f}':>12}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.policies", description=__doc__.split("\n\n")[0])
    p.add_argument("--matchup", nargs=2, action="append", metavar=("A", "B"),
                   help="two sides POLICY:ESTIMATOR (repeatable; default team:fused team:ekf)")
    p.add_argument("--seeds", default="0-49", help="e.g. 0-49 or 1,3,5")
    p.add_argument("--steps", type=int, default=2000, help="steps per match (dt = 0.1 s)")
    p.add_argument("--team-size", type=int, default=4)
    p.add_argument("--field", default="spl")
    p.add_argument("--no-swap", action="store_true", help="A always plays blue")
    p.add_argument("--json", default=None, help="write every result (per seed too) here")
    p.add_argument("--progress", action="store_true", help="report each seed on stderr")
    args = p.parse_args(argv)
    try:
        matchups = [(parse_side(x), parse_side(y)) for x, y in (args.matchup or [("team:fused", "team:ekf")])]
        seeds = parse_seeds(args.seeds)
        results = [evaluate(a, b, seeds, steps=args.steps, swap=not args.no_swap, progress=args.progress,
                            team_size=args.team_size, field=args.field, max_cycles=args.steps) for a, b in matchups]
    except ValueError as exc:
        print(f"benchmarks.policies: error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(seeds)} seeds x {args.steps} steps, {args.team_size} v {args.team_size} on '{args.field}'"
          f"{'' if args.no_swap else ', A blue on even seeds, red on odd'} "
          f"({sum(r['wall_time_s'] for r in results):.0f} s)")
    print(format_table(results))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
