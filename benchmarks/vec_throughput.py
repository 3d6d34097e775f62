"""Agent-steps per second of ``TeamVecEnv`` with 1 and 2 worker processes, raw and per estimator.

Run::

    python -m benchmarks.vec_throughput [--scenario 4v4] [--n-envs 32] [--steps 200] [--repeats 3] [--ppo-steps 4096]

For each estimator (raw observations, ``oracle``, ``ekf``, ``fused``) and each worker
count it measures two rates of a :class:`agents.TeamVecEnv` of ``--n-envs`` copies of the
scenario (blue learns, red plays uniformly random actions; ``--n-envs`` defaults to
``robocup-train``'s 32 copies, ``agents.train.N_ENVS``): stepping with random
actions (the best of ``--repeats`` windows of ``--steps`` vector steps, drawn in advance;
the windows of 1 and 2 workers alternate, so both see the same stretches of the machine's
varying speed) and PPO training
(``PPO.learn(--ppo-steps)``, n_steps 128 per slot, one epoch; timed from the second
rollout on, so worker start-up and the first reset are not counted). An agent-step is
one learner robot stepped once (one PPO timestep). The ratio column is 2 workers over 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from agents.train import ESTIMATORS, N_ENVS


def step_rates(venvs: list, steps: int, repeats: int = 3) -> list[float]:
    """Agent-steps per second of each vec env of ``venvs`` over ``steps`` vector steps with
    random actions: the best of ``repeats`` windows each, the envs' windows taken in turn
    (1 worker, 2 workers, 1 worker, ...), so that every env sees the same stretches of
    this machine's varying speed."""
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, venvs[0].num_envs, venvs[0].action_space.shape[0])).astype(np.float32)
    for venv in venvs:
        venv.seed(0)
        venv.reset()
        venv.step(acts[0])  # warm-up
    best = [0.0] * len(venvs)
    for _ in range(repeats):
        for i, venv in enumerate(venvs):
            t0 = time.perf_counter()
            for k in range(1, steps):
                venv.step(acts[k])
            best[i] = max(best[i], (steps - 1) * venv.num_envs / (time.perf_counter() - t0))
    return best


def ppo_rate(venv, timesteps: int) -> float:
    """PPO timesteps per second, from the second rollout on."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    n_steps = 128
    marks: list[tuple[int, float]] = []

    class Mark(BaseCallback):
        def _on_rollout_start(self) -> None:
            marks.append((self.num_timesteps, time.perf_counter()))

        def _on_step(self) -> bool:
            return True

    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=512, n_epochs=1, seed=0, device="cpu")
    model.learn(timesteps + n_steps * venv.num_envs, callback=Mark())
    (s0, t0), end = marks[1], (model.num_timesteps, time.perf_counter())
    return (end[0] - s0) / (end[1] - t0)


def measure(scenario: str, n_envs: int, steps: int, ppo_steps: int, estimators: list[str],
            repeats: int = 3) -> list[dict]:
    from agents import TeamVecEnv
    rows = []
    for name in estimators:
        row = {"estimator": name}
        venvs = [TeamVecEnv(n_envs=n_envs, workers=w, estimator=ESTIMATORS[name], scenario=scenario, opponent=None)
                 for w in (1, 2)]
        row["step_w1"], row["step_w2"] = step_rates(venvs, steps, repeats)
        for w, venv in zip((1, 2), venvs):
            row[f"ppo_w{w}"] = ppo_rate(venv, ppo_steps)
            venv.close()
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.vec_throughput", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="4v4")
    p.add_argument("--n-envs", type=int, default=N_ENVS)
    p.add_argument("--steps", type=int, default=200, help="vector steps of the random-action rate")
    p.add_argument("--repeats", type=int, default=3, help="windows of the random-action rate (the best counts)")
    p.add_argument("--ppo-steps", type=int, default=4096, help="timed PPO timesteps")
    p.add_argument("--estimators", default="raw,oracle,ekf,fused")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    rows = measure(a.scenario, a.n_envs, a.steps, a.ppo_steps, a.estimators.split(","), a.repeats)
    print(f"TeamVecEnv, scenario {a.scenario}, {a.n_envs} copies, agent-steps/s (learner robots)")
    print(f"{'estimator':<10} {'step w1':>9} {'step w2':>9} {'x':>5}   {'PPO w1':>8} {'PPO w2':>8} {'x':>5}")
    for r in rows:
        print(f"{r['estimator']:<10} {r['step_w1']:>9.0f} {r['step_w2']:>9.0f} {r['step_w2'] / r['step_w1']:>5.2f}   "
              f"{r['ppo_w1']:>8.0f} {r['ppo_w2']:>8.0f} {r['ppo_w2'] / r['ppo_w1']:>5.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
