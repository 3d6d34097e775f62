"""What a second process gets from this machine's second core: the same work in one
process alone, then in two at once.

Run::

    python -m benchmarks.cores [--steps 1500] [--estimators raw,ekf,fused]

For each workload (a 4 v 4 camera env stepped with random actions, raw or wrapped in an
estimator) it times ``--steps`` steps in one fresh process, then in two fresh processes
started together, and prints the combined rate of the two over the rate of one. A
machine with two independent cores gives about 2.0; two hardware threads of one core, or
cores that share a saturated cache or memory bus, give less. This is the ceiling of
``TeamVecEnv(workers=2)`` over one worker for that workload (``benchmarks.vec_throughput``),
before any cost of the pipes or of the trainer's process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

_PROBE = r"""
import time, numpy as np, robocup_env
from agents.train import ESTIMATORS
est = ESTIMATORS[{name!r}]
env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9)
env = env if est is None else est(env)
rng = np.random.default_rng(0)
acts = rng.uniform(-1, 1, ({steps} + 50, 8, 4)).astype(np.float32)
env.reset(seed=0)
agents = env.possible_agents
for k in range(50):  # warm-up: every kernel loaded from the cache
    env.step({{a: acts[k, i] for i, a in enumerate(agents)}})
t0 = time.perf_counter()
for k in range(50, 50 + {steps}):
    env.step({{a: acts[k, i] for i, a in enumerate(agents)}})
print({steps} / (time.perf_counter() - t0))
"""


def rates(name: str, steps: int, processes: int) -> list[float]:
    """Steps per second of each of ``processes`` fresh processes stepping at once."""
    code = _PROBE.format(name=name, steps=steps)
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
             for _ in range(processes)]
    out = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError(f"a probe of {name!r} failed")
    return [float(o.split()[-1]) for o in out]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.cores", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--estimators", default="raw,ekf,fused")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    rows = []
    print(f"{'workload':<10}{'1 process':>12}{'2 at once, each':>20}{'2 / 1':>8}")
    for name in a.estimators.split(","):
        rates(name, 50, 1)  # load (or compile) the kernels once before timing
        one = rates(name, a.steps, 1)[0]
        time.sleep(1.0)
        two = rates(name, a.steps, 2)
        rows.append({"workload": name, "one": one, "two": two, "ratio": sum(two) / one})
        print(f"{name:<10}{one:>12.0f}{two[0]:>12.0f}{two[1]:>8.0f}{sum(two) / one:>8.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
