"""Env-steps per second of robocup 4 v 4 (camera mode) against PettingZoo's mpe2 simple_tag.

Run::

    python -m benchmarks.throughput [--steps 5000] [--repeats 3] [--json out.json]

It also steps the camera env wrapped in ``EKFBelief``, ``MeanFusionBelief``,
``FusedEKFBelief`` and ``CentralizedBelief`` (a fifth of the steps each), and puts the
EKF's cost in units of one small numpy call timed in the same run, next to the number of
numpy function calls the EKF makes per step (counted with ``sys.setprofile``). Both
envs step with uniformly random actions drawn in advance from one generator (so
action sampling is not timed), and each rate is the best of ``--repeats`` runs. mpe2's
``simple_tag`` (v4, or v3 in older mpe2 releases) uses 4 good agents, 4 adversaries, 2
obstacles and continuous actions. Memory is measured in fresh subprocesses: peak resident set size after the
imports, its growth while one env is built and stepped, and the growth of the resident
set per further env (1 then 5 envs kept alive, raw and ``EKFBelief``-wrapped). Cost per
step against team size: ``python -m benchmarks.scaling``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

_MEMORY_PROBE = r"""
import numpy as np, robocup_env
def status(key):  # MB; VmHWM is the peak (ru_maxrss would include the forking parent), VmRSS the current
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return float(line.split()[1]) / 1024.0
if {wrapped}:
    from estimators import EKFBelief
base = status("VmHWM")
envs, rows = [], []
rng = np.random.default_rng(0)
for total in (1, {more}):
    while len(envs) < total:
        env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9)
        env = EKFBelief(env) if {wrapped} else env
        env.reset(seed=len(envs))
        for _ in range({steps}):
            env.step({{a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}})
        envs.append(env)
    rows.append((status("VmHWM"), status("VmRSS")))
print(base, *rows[0], *rows[1])
"""


def steps_per_second(env, steps: int, repeats: int, seed: int = 0, clock=time.perf_counter) -> float:
    """Best rate of ``repeats`` runs of ``steps`` env-steps with uniformly random actions
    drawn in advance (a ParallelEnv or a belief wrapper; reset when the episode ends),
    timed by ``clock`` (wall-clock seconds by default; ``time.process_time`` for CPU time,
    :mod:`benchmarks.cputime`)."""
    agents = list(env.possible_agents)
    rng = np.random.default_rng(seed)
    lows = np.stack([env.action_space(a).low for a in agents])
    highs = np.stack([env.action_space(a).high for a in agents])
    acts = rng.uniform(lows, highs, (steps, *lows.shape)).astype(np.float32)
    best = 0.0
    for r in range(repeats):
        env.reset(seed=seed + r)
        t0 = clock()
        for k in range(steps):
            if not env.agents:
                env.reset(seed=seed + r + 1000 + k)
            env.step({a: acts[k, i] for i, a in enumerate(agents)})
        best = max(best, steps / (clock() - t0))
    return best


def robocup_rate(steps: int, repeats: int, wrapper=None, **overrides) -> float:
    import robocup_env
    env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9, **overrides)
    return steps_per_second(env if wrapper is None else wrapper(env), steps, repeats)


def simple_tag():
    """mpe2's simple_tag module: ``simple_tag_v4`` (mpe2 >= 1.2) or ``simple_tag_v3``
    (older releases), the same predator-prey task."""
    import importlib
    try:
        return importlib.import_module("mpe2.simple_tag_v4")
    except ImportError:
        return importlib.import_module("mpe2.simple_tag_v3")


def mpe2_rate(steps: int, repeats: int) -> float:
    env = simple_tag().parallel_env(num_good=4, num_adversaries=4, num_obstacles=2, max_cycles=10 ** 9,
                                     continuous_actions=True)
    return steps_per_second(env, steps, repeats)


def component_costs(steps: int = 2000) -> dict[str, float]:
    """Microseconds per step of the pymunk world and of the sensors (4 v 4, camera mode)."""
    import robocup_env
    env = robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9)
    env.reset(seed=0)
    u = env.unwrapped
    walk = np.tile([0.2, 0.0, 0.5], (len(u.possible_agents), 1))
    t0 = time.perf_counter()
    for _ in range(steps):
        u.world.step(walk)
    physics = (time.perf_counter() - t0) / steps * 1e6
    poses, _, ball = u.world.snapshot()
    heads = np.zeros(len(poses))
    walking = np.ones(len(poses), dtype=bool)
    odo = np.zeros((len(poses), 3))
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        u.sensors.observe(poses, ball, heads, walking, 0.0, odo, rng)
    sensors = (time.perf_counter() - t0) / steps * 1e6
    return {"physics_us": physics, "sensors_us": sensors}


def numpy_call_us(repeats: int = 20000) -> float:
    """Microseconds of one small numpy call in a tight loop (the mean of an (8, 3, 3) batched
    matmul and an (8,) ufunc): the unit the estimator's cost is made of."""
    rng = np.random.default_rng(0)
    P, v = rng.normal(size=(8, 3, 3)), rng.normal(size=8)
    t0 = time.perf_counter()
    for _ in range(repeats):
        P @ P
        v * v
    return (time.perf_counter() - t0) / (2 * repeats) * 1e6


EKF_STAGES = {"percepts": "percepts", "predict": "prediction", "self": "self-localisation", "ball": "ball",
              "robots": "robot tracks", "encode": "belief vectors", "other": "other"}


def ekf_stage_us(steps: int = 1000) -> dict[str, float]:
    """Microseconds per step in each stage of ``EKFBelief`` (4 v 4, camera mode, random actions)."""
    import robocup_env
    from estimators import EKFBelief
    env = EKFBelief(robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9))
    steps_per_second(env, steps, 1)
    return {stage: 1e6 * env.clock.seconds.get(stage, 0.0) / steps for stage in EKF_STAGES}


def ekf_calls_per_step(steps: int = 100) -> float:
    """C-level calls (numpy functions and methods) per step inside the public
    ``EKFBelief.estimate_step`` (the estimation and the belief vectors), counted with
    ``sys.setprofile``. A lower bound on the numpy calls: operators and indexing run
    without a profiler event."""
    import robocup_env
    from estimators import EKFBelief
    env = EKFBelief(robocup_env.parallel_env(team_size=4, max_cycles=10 ** 9))
    env.reset(seed=0)
    agents = env.possible_agents
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps + 100, len(agents), 4)).astype(np.float32)
    for k in range(100):
        env.step({a: acts[k, i] for i, a in enumerate(agents)})
    count, depth = 0, 0

    def profile(frame, event, arg):
        nonlocal count, depth
        if event in ("call", "return") and frame.f_code is EKFBelief.estimate_step.__code__:
            depth += 1 if event == "call" else -1
        elif event == "c_call" and depth:
            count += 1

    sys.setprofile(profile)
    try:
        for k in range(100, 100 + steps):
            env.step({a: acts[k, i] for i, a in enumerate(agents)})
    finally:
        sys.setprofile(None)
    return count / steps


def memory_mb(steps: int = 1000) -> tuple[float, float]:
    """(peak RSS after imports, peak RSS after one env stepped ``steps`` times), MB."""
    probe = memory_per_env(1, steps)
    return probe["imports_mb"], probe["peak_one_mb"]


def memory_per_env(more: int = 5, steps: int = 300, wrapped: bool = False) -> dict[str, float]:
    """Memory of a fresh process that builds one 4 v 4 camera env (``EKFBelief``-wrapped if
    ``wrapped``), steps it ``steps`` times, then does the same with more envs up to
    ``more`` in all (every env kept alive), MB.

    Returns:
        ``imports_mb`` (peak RSS after the imports), ``peak_one_mb`` (peak after the first
        env), ``per_env_mb`` (growth of the resident set per further env; 0 when
        ``more`` is 1).
    """
    code = _MEMORY_PROBE.format(steps=steps, more=more, wrapped=bool(wrapped))
    out = [float(v) for v in subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                            text=True).stdout.split()]
    base, (peak1, rss1), (_, rss_more) = out[0], out[1:3], out[3:5]
    return {"imports_mb": base, "peak_one_mb": peak1, "per_env_mb": (rss_more - rss1) / (more - 1) if more > 1 else 0.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.throughput", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    ours = robocup_rate(args.steps, args.repeats)
    ours_ge = robocup_rate(args.steps, args.repeats, sensor_mode="global_eye")
    from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief
    ours_ekf = robocup_rate(max(args.steps // 5, 1), args.repeats, wrapper=EKFBelief)
    ours_mean = robocup_rate(max(args.steps // 5, 1), args.repeats, wrapper=MeanFusionBelief)
    ours_fused = robocup_rate(max(args.steps // 5, 1), args.repeats, wrapper=FusedEKFBelief)
    ours_central = robocup_rate(max(args.steps // 5, 1), args.repeats, wrapper=CentralizedBelief)
    theirs = mpe2_rate(args.steps, args.repeats)
    base, peak = memory_mb()
    extra = {name: memory_per_env(5, min(args.steps, 300), wrapped=name == "EKF")["per_env_mb"] for name in ("raw", "EKF")}
    parts = component_costs()
    unit = numpy_call_us()
    calls = ekf_calls_per_step()
    stages = ekf_stage_us()
    rows = [
        ("robocup 4v4 camera", ours, ours / theirs),
        ("robocup 4v4 global_eye", ours_ge, ours_ge / theirs),
        ("robocup 4v4 camera+EKF", ours_ekf, ours_ekf / theirs),
        ("robocup 4v4 camera+mean", ours_mean, ours_mean / theirs),
        ("robocup 4v4 camera+fused", ours_fused, ours_fused / theirs),
        ("robocup 4v4 camera+central", ours_central, ours_central / theirs),
        ("mpe2 simple_tag 4+4", theirs, 1.0),
    ]
    print(f"{'env':<26}{'steps/s':>10}{'x mpe2':>9}")
    for name, rate, ratio in rows:
        print(f"{name:<26}{rate:>10.0f}{ratio:>9.2f}")
    print(f"aim: robocup camera >= 8.00 x mpe2 -> {'met' if ours / theirs >= 8 else 'not met'} ({ours / theirs:.2f} x)")
    print(f"EKFBelief adds {1e6 / ours_ekf - 1e6 / ours:.0f} us per step (aim <= 150 us; wrapped env >= 4 x mpe2 -> "
          f"{'met' if ours_ekf / theirs >= 4 else 'not met'}, {ours_ekf / theirs:.2f} x)")
    added = 1e6 / ours_ekf - 1e6 / ours
    print(f"EKFBelief's cost is {added / unit:.0f} x one small numpy call ({unit:.2f} us in this run); "
          f"the 150 us aim allows {150 / unit:.0f}; it makes at least {calls:.0f} numpy function calls per step")
    fused_added = 1e6 / ours_fused - 1e6 / ours
    print(f"FusedEKFBelief adds {fused_added:.0f} us per step, {fused_added / added:.2f} x EKFBelief's (aim <= 1.5 x -> "
          f"{'met' if fused_added <= 1.5 * added else 'not met'}); CentralizedBelief adds {1e6 / ours_central - 1e6 / ours:.0f} us")
    print(f"FusedEKFBelief: wrapped env >= 3 x mpe2 -> {'met' if ours_fused / theirs >= 3 else 'not met'} "
          f"({ours_fused / theirs:.2f} x); MeanFusionBelief at least as fast as EKFBelief -> "
          f"{'met' if ours_mean >= ours_ekf else 'not met'} ({ours_mean / ours_ekf:.2f} x)")
    print("EKFBelief per step: " + ", ".join(f"{EKF_STAGES[k]} {v:.0f} us" for k, v in stages.items()))
    print(f"per step: {1e6 / ours:.0f} us in all; pymunk world {parts['physics_us']:.0f} us, "
          f"camera for all robots {parts['sensors_us']:.0f} us")
    print(f"memory: peak RSS {peak:.1f} MB (imports alone {base:.1f} MB; one env adds {peak - base:.1f} MB); "
          f"aim < 200 MB with numba loaded -> {'met' if peak < 200 else 'not met'}")
    print(f"memory: each further env adds {extra['raw']:.1f} MB raw, {extra['EKF']:.1f} MB EKF-wrapped (1 then 5 envs in "
          f"one process); aim < 5 MB -> {'met' if max(extra.values()) < 5 else 'not met'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"robocup_camera": ours, "robocup_global_eye": ours_ge, "robocup_camera_ekf": ours_ekf,
                       "robocup_camera_mean": ours_mean, "robocup_camera_fused": ours_fused,
                       "robocup_camera_centralized": ours_central, "mpe2_simple_tag": theirs,
                       "ratio": ours / theirs, "numpy_call_us": unit, "ekf_calls_per_step": calls,
                       "ekf_stage_us": stages,
                       "rss_imports_mb": base, "rss_peak_mb": peak, "per_env_mb": extra, **parts}, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
