"""CPU time per step of the raw env, ``EKFBelief`` and ``FusedEKFBelief``: a steadier A/B
measure than steps per second on a shared machine.

Run::

    python -m benchmarks.cputime [--steps 1500] [--repeats 3] [--label before]

Each of the three 4 v 4 camera envs steps ``--steps`` steps with uniformly random actions
drawn in advance (one generator, seed 0), reset with seed ``r`` before repeat ``r``; its
cost is the best over ``--repeats`` of the process CPU time per step
(``time.process_time``), so time the process spends waiting for the CPU while other jobs
run is not counted. The wrappers' costs are reported as what they add to the raw env.
Run it at two commits one after the other (each from its own checkout, with a warm numba
cache) to compare them; ``--label`` starts the line with the commit's name.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from .throughput import steps_per_second


def cpu_us_per_step(wrapper=None, steps: int = 1500, repeats: int = 3) -> float:
    """Best CPU microseconds per step over ``repeats`` runs of a 4 v 4 camera env, raw or
    wrapped in ``wrapper`` (a belief-wrapper class): the loop of
    :func:`benchmarks.throughput.steps_per_second` timed by ``time.process_time``."""
    import robocup_env
    env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9)
    env = env if wrapper is None else wrapper(env)
    return 1e6 / steps_per_second(env, steps, repeats, clock=time.process_time)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.cputime", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--label", default="this commit")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    if a.steps < 1 or a.repeats < 1:
        p.error(f"--steps and --repeats must be >= 1 (got {a.steps}, {a.repeats})")
    from estimators import EKFBelief, FusedEKFBelief
    raw, ekf, fused = (cpu_us_per_step(w, a.steps, a.repeats) for w in (None, EKFBelief, FusedEKFBelief))
    row = {"label": a.label, "raw_us": raw, "ekf_adds_us": ekf - raw, "fused_adds_us": fused - raw,
           "fused_own_us": fused - ekf}
    print(f"{a.label}: raw {raw:.0f} us, EKF adds {ekf - raw:.0f} us, fused adds {fused - raw:.0f} us "
          f"({(fused - raw) / (ekf - raw):.2f} x EKF's), fused own {fused - ekf:.0f} us")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(row, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
