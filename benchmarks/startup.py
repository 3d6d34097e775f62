"""Start-up time with an empty and with a warm numba cache.

Run::

    python -m benchmarks.startup

Each measurement is a fresh Python process that imports ``robocup_env`` and
``estimators`` and steps a 4 v 4 camera env wrapped in ``EKFBelief``,
``MeanFusionBelief`` and ``FusedEKFBelief`` five times each (so every kernel is
compiled, or loaded from the cache). The cold run points ``NUMBA_CACHE_DIR`` at an empty
directory (a fresh clone); the warm run repeats it with the cache that run wrote.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

_PROBE = r"""
import time
c0 = time.process_time()
import numpy as np, robocup_env
from estimators import EKFBelief, FusedEKFBelief, MeanFusionBelief
for wrapper in (EKFBelief, MeanFusionBelief, FusedEKFBelief):
    env = wrapper(robocup_env.parallel_env(team_size=4))
    env.reset(seed=0)
    for _ in range(5):
        env.step({a: np.array([0.5, 0.0, 0.2, 1.0], np.float32) for a in env.agents})
print(time.process_time() - c0)
"""


def startup(cache_dir: str) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one fresh process running the probe with ``cache_dir``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0, float(out.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(prog="python -m benchmarks.startup", description=__doc__.split("\n\n")[0]).parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        cold = startup(cache)
        warm = startup(cache)
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(cache) for f in files) / 2 ** 20
    print(f"start-up to 5 steps of EKF, mean and fused wrappers: empty cache {cold[0]:.1f} s ({cold[1]:.1f} s CPU), "
          f"warm cache {warm[0]:.1f} s ({warm[1]:.1f} s CPU); cache {size:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
