"""Long runs keep the memory flat (pymunk 7.4 leaks every ``pymunk.batch.Buffer``)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: run in a fresh interpreter, so the test process's own allocations do not count
_SOAK = """
import numpy as np
import robocup_env

def rss_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])

env = robocup_env.parallel_env(max_cycles=10**6)
env.reset(seed=0)
act = {a: np.array([0.5, 0.0, 0.3, 1.0], np.float32) for a in env.possible_agents}
for _ in range(5_000):
    env.step(act)
before = rss_kb()
for _ in range(50_000):
    env.step(act)
print(robocup_env.__file__, before, rss_kb())
"""


@pytest.mark.slow
def test_raw_env_rss_grows_by_less_than_1_mb_over_50k_steps():
    # before the buffers were reused this grew by about 7.9 MB (160 B per step)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", _SOAK], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=600, check=True).stdout.split()
    module, before, after = out[0], int(out[1]), int(out[2])
    assert Path(module).resolve().is_relative_to(ROOT)  # measured this checkout's code
    assert before > 10_000  # a real RSS reading in kB
    assert after - before < 1024, f"RSS grew by {after - before} kB over 50k steps"
