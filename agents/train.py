"""``robocup-train`` (PPO on a named scenario) and ``robocup-eval`` (a saved model over seeds).

Examples::

    robocup-train --scenario empty_goal --estimator oracle --seed 0 --minutes 10 --out runs/eg
    robocup-eval runs/eg/model.zip --scenario empty_goal

``robocup-train`` trains one shared PPO policy for the learner team (blue) of
:class:`~agents.sb3.TeamVecEnv` copies of the scenario (``robocup_env.scenarios``),
against the scenario's default opponent (``empty_goal``: none, ``striker``: the scripted
:class:`~agents.roles.Goalie`, ``1v1`` / ``2v1`` / ``4v4``: :class:`~agents.roles.TeamPolicy`)
or ``--opponent``. Every ``--eval-every`` timesteps it plays the scenario's fixed
evaluation seeds deterministically, appends a row to ``OUT/curve.csv`` and saves
``OUT/checkpoints/step_N.zip``; at the end ``OUT/model.zip`` (with its model spec, so
:class:`~agents.sb3_policy.SB3Policy` plays it in matches) and ``OUT/summary.json``.
Training time (``train_s``) excludes evaluation. ``--init MODEL`` starts from a saved
model (a curriculum, e.g. ``striker`` from an ``empty_goal`` model).

``robocup-eval`` plays a model (or a scripted policy: ``--policy striker``) over seeds
against an opponent and prints the goal rate (episodes with a goal for the learner, with
a 95 % Wilson interval) and the mean goal difference per episode (95 % normal interval).
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief
from estimators.compile_cache import say_if_compiling

from .copies import team_agents
from .drivers import Drivers, make_env
from .roles import BallChaser, Goalie, Striker, TeamPolicy
from .scripted import RandomWalker

__all__ = ["ESTIMATORS", "OPPONENTS", "evaluate", "train", "main_train", "main_eval", "scenario_opponent"]

ESTIMATORS = {"raw": None, "oracle": OracleBelief, "ekf": EKFBelief, "fused": FusedEKFBelief,
              "mean": MeanFusionBelief, "centralized": CentralizedBelief}
OPPONENTS = {"none": None, "random": RandomWalker, "goalie": Goalie, "striker": Striker, "chaser": BallChaser,
             "team": TeamPolicy}
_DEFAULT_OPPONENT = {"empty_goal": "none", "striker": "goalie"}


def scenario_opponent(scenario: str) -> str:
    """The default opponent key of ``scenario`` (``"team"`` for the full matches)."""
    return _DEFAULT_OPPONENT.get(scenario, "team")


def _opponent(name: str) -> Any:
    """An opponent spec from a key of :data:`OPPONENTS` or the path of a saved model."""
    if name in OPPONENTS:
        return OPPONENTS[name]
    if os.path.exists(name):
        from .sb3_policy import SB3Policy
        return SB3Policy(name)
    raise ValueError(f"unknown opponent {name!r}; choose one of {sorted(OPPONENTS)} or a saved model path")


def _estimator(name: str) -> Any:
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}; choose one of {sorted(ESTIMATORS)}")
    return ESTIMATORS[name]


def scenario_seeds(scenario: str, count: int | None = None) -> tuple[int, ...]:
    """The first ``count`` (default all) evaluation seeds of ``scenario``."""
    from robocup_env.scenarios import SCENARIOS
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {sorted(SCENARIOS)}")
    seeds = SCENARIOS[scenario].eval_seeds
    return tuple(seeds if count is None else seeds[:count])


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a rate ``k / n``."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def evaluate(policy: Any, seeds: tuple[int, ...], opponent: Any = None, estimator: Any = None,
             learner: str = "blue", **env_overrides: Any) -> dict[str, Any]:
    """Play one episode per seed: the learner team driven by ``policy``, the rest by
    ``opponent`` (both as :mod:`agents.drivers` specs: an ``SB3Policy`` acts on the
    observation vectors, a scripted class on beliefs).

    Returns:
        ``episodes``, ``goal_rate`` and its 95 % Wilson interval ``goal_rate_ci``,
        ``goal_difference`` (mean per episode) and ``goal_difference_ci`` (95 %, normal),
        ``goals_for`` / ``goals_against`` (totals), ``mean_length`` (steps), and
        ``per_seed`` (seed, goals for, goals against, length).
    """
    from .sb3 import learner_overrides
    overrides = learner_overrides(env_overrides)
    rows = []
    for seed in seeds:
        env = make_env(estimator, overrides)
        mine = team_agents(env, learner)
        rest = [a for a in env.possible_agents if a not in mine]
        drive_me, drive_rest = Drivers(env, mine, policy, "policy"), Drivers(env, rest, opponent, "opponent")
        obs, _ = env.reset(seed=int(seed))
        rng = np.random.default_rng([int(seed), 1])
        drive_me.reset(rng)
        drive_rest.reset(rng)
        goals, length = [0, 0], 0
        while env.agents:
            act = {**drive_rest.act(obs), **drive_me.act(obs)}
            obs, _, _, _, infos = env.step(act)
            length += 1
            goal = infos[mine[0]].get("goal")
            if goal is not None:
                goals[0 if goal == learner else 1] += 1
        env.close()
        rows.append((int(seed), goals[0], goals[1], length))
    n = len(rows)
    scored = sum(1 for r in rows if r[1] > 0)
    diff = np.array([r[1] - r[2] for r in rows], dtype=float)
    half = 1.96 * diff.std(ddof=1) / math.sqrt(n) if n > 1 else float("nan")
    return {"episodes": n, "goal_rate": scored / n, "goal_rate_ci": wilson(scored, n),
            "goal_difference": float(diff.mean()), "goal_difference_ci": (float(diff.mean() - half), float(diff.mean() + half)),
            "goals_for": sum(r[1] for r in rows), "goals_against": sum(r[2] for r in rows),
            "mean_length": float(np.mean([r[3] for r in rows])), "per_seed": rows}


def _parse_set(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` config overrides; values parsed as JSON where they parse."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set needs KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


class _Progress:
    """A one-line text progress bar on stderr (``\\r``-updated): the fraction of the
    timesteps, or of the time budget when that ends the run first (``budget``: a callable
    giving the fraction of the time budget used, or None)."""

    def __init__(self, total: int, enabled: bool, budget=None) -> None:
        self.total, self.enabled, self.last, self.budget = total, enabled, 0.0, budget

    def update(self, done: int, seconds: float, note: str = "") -> None:
        now = time.perf_counter()
        if not self.enabled or (now - self.last < 0.5 and done < self.total):
            return
        self.last = now
        frac = min(1.0, max(done / self.total, self.budget() if self.budget else 0.0))
        bar = "#" * int(30 * frac)
        rate = done / max(seconds, 1e-9)
        of = "" if self.total == BUDGET_TIMESTEPS else f"/{self.total}"
        sys.stderr.write(f"\r[{bar:<30}] {done}{of} steps, {rate:.0f} steps/s {note}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


#: match copies a run steps by default (in 2 workers). Part of the cost of a vec-env step
#: does not grow with the copies (presumably the trainer's forward pass, VecNormalize, the
#: rollout buffer and the pipes, while the workers wait; not profiled further), so 32
#: copies (with n_steps 128, the same 4096-step rollouts as 16 x 256) trained 1.5 x more
#: timesteps per wall-clock second; see the README, "Learning curves"
N_ENVS = 32

#: PPO's settings unless ``--ppo`` overrides them (a curriculum keeps its model's)
PPO_DEFAULTS: dict[str, Any] = {"n_steps": 128, "batch_size": 512, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.99,
                                "gae_lambda": 0.95, "ent_coef": 0.0, "policy_kwargs": {"net_arch": [64, 64]}}

#: the timestep cap of a run given a time budget (``--minutes`` / ``--cpu-minutes``) and no ``--timesteps``
BUDGET_TIMESTEPS = 1_000_000_000


def run_timesteps(timesteps: int | None, minutes: float | None, cpu_minutes: float | None) -> int:
    """The timesteps a run may take: ``timesteps`` when given; else 1M, or, when a time
    budget is given, :data:`BUDGET_TIMESTEPS` (so that the budget, not the cap, ends it)."""
    if timesteps is not None:
        if timesteps <= 0:
            raise ValueError(f"invalid timesteps={timesteps!r} (must be > 0)")
        return int(timesteps)
    return BUDGET_TIMESTEPS if (minutes is not None or cpu_minutes is not None) else 1_000_000


def train(scenario: str, estimator: str = "oracle", seed: int = 0, timesteps: int | None = None,
          minutes: float | None = None, cpu_minutes: float | None = None, n_envs: int = N_ENVS, workers: int = 2,
          opponent: str | None = None,
          out: str = "runs/train", eval_every: int = 50_000, eval_seeds: int | None = None,
          init: str | None = None, tensorboard: str | None = None, progress: bool = True,
          ppo: dict[str, Any] | None = None, normalize: bool = True, **env_overrides: Any) -> dict[str, Any]:
    """Train PPO on ``scenario`` (see the module docstring); returns the summary dict."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from .sb3 import TeamVecEnv
    from .sb3_policy import SB3Policy, floored_variance, load_model, save_model, spec_of

    torch.set_num_threads(1)  # small MLPs: threads only contend with the env workers
    timesteps = run_timesteps(timesteps, minutes, cpu_minutes)
    for name, value in (("minutes", minutes), ("cpu_minutes", cpu_minutes)):
        if value is not None and not value > 0:
            raise ValueError(f"invalid {name}={value!r} (must be > 0)")
    if init and ppo:
        raise ValueError(f"--ppo {sorted(ppo)} with --init {init!r}: a curriculum keeps the saved model's "
                         f"PPO settings; drop --ppo")
    opp_name = opponent or scenario_opponent(scenario)
    est = _estimator(estimator)
    overrides = {"scenario": scenario, "reward_mode": "shaped", **env_overrides}
    seeds = scenario_seeds(scenario, eval_seeds)
    opp = _opponent(opp_name)
    raw = TeamVecEnv(n_envs=n_envs, workers=workers, opponent=opp, estimator=est, **overrides)
    kwargs = {**copy.deepcopy(PPO_DEFAULTS), **(ppo or {})}  # SB3 may write into policy_kwargs
    gamma = kwargs["gamma"]
    init_spec: dict[str, Any] = {}
    if init:
        init_model, init_spec = load_model(init)
        gamma = init_model.gamma
    venv = raw
    if normalize:
        norm = init_spec.get("obs_norm")
        venv = VecNormalize(raw, norm_obs=True, norm_reward=True, gamma=gamma,
                            clip_obs=norm["clip"] if norm else 10.0, epsilon=norm["epsilon"] if norm else 1e-8)
        if norm:  # a curriculum goes on from the statistics its model learned with, ...
            venv.obs_rms.mean = np.asarray(norm["mean"], dtype=np.float64)
            # ... features it never saw vary (var 1 instead of 0: a keeper's slot not blown up to the clip) ...
            venv.obs_rms.var = floored_variance(norm["var"])
            # ... and they adapt to the new scenario within a rollout or two
            venv.obs_rms.count = min(float(norm["count"]), float(raw.num_envs * init_model.n_steps))
    if init:
        model = PPO.load(init, env=venv, device="cpu", tensorboard_log=tensorboard)  # its own hyper-parameters
        model.set_random_seed(seed)
    else:
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", tensorboard_log=tensorboard, **kwargs)
    os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
    curve_path = os.path.join(out, "curve.csv")
    fields = ["timesteps", "train_s", "cpu_s", "goal_rate", "goal_rate_lo", "goal_rate_hi", "goal_difference", "mean_length"]
    def budget_used() -> float:  # fraction of the time budget, from the clock of the last step
        wall = clock["train"] + time.perf_counter() - clock["since"]
        return max(wall / (60 * minutes) if minutes else 0.0, clock["cpu_now"] / (60 * cpu_minutes) if cpu_minutes else 0.0)

    bar = _Progress(timesteps, progress, budget_used)
    clock: dict[str, Any] = {"train": 0.0, "since": time.perf_counter(), "cpu": 0.0, "cpu_since": raw.cpu_seconds(), "cpu_now": 0.0,
                             "last": (-1, None)}

    def run_eval(step: int, log: bool = False) -> dict[str, Any]:
        clock["train"] += time.perf_counter() - clock["since"]
        clock["cpu"] += raw.cpu_seconds() - clock["cpu_since"]
        res = evaluate(SB3Policy(model, spec=spec_of(venv)), seeds, opp, est, **overrides)
        row = [step, round(clock["train"], 2), round(clock["cpu"], 2), res["goal_rate"], *res["goal_rate_ci"], res["goal_difference"],
               res["mean_length"]]
        with open(curve_path, "a", newline="") as fh:
            csv.writer(fh).writerow(row)
        save_model(model, os.path.join(out, "checkpoints", f"step_{step}.zip"), venv)
        if log:  # inside learn(): the model's logger exists (TensorBoard too when enabled)
            model.logger.record("eval/goal_rate", res["goal_rate"])
            model.logger.record("eval/goal_difference", res["goal_difference"])
        clock["since"], clock["cpu_since"] = time.perf_counter(), raw.cpu_seconds()
        clock["last"] = (step, res)
        return res

    class Callback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = eval_every

        def _on_step(self) -> bool:
            n = self.num_timesteps
            elapsed = clock["train"] + time.perf_counter() - clock["since"]
            bar.update(n, elapsed, f"({elapsed / 60:.1f} min)")
            if n >= self.next_eval:
                res = run_eval(n, log=True)
                self.next_eval += eval_every
                bar.update(n, elapsed, f"goal rate {res['goal_rate']:.2f}")
            if cpu_minutes is not None and self.n_calls % 32 == 0:  # reading /proc costs a little
                cpu = clock["cpu_now"] = clock["cpu"] + raw.cpu_seconds() - clock["cpu_since"]
                if cpu >= 60 * cpu_minutes:
                    return False
            return minutes is None or elapsed < 60 * minutes

    with open(curve_path, "w", newline="") as fh:
        csv.writer(fh).writerow(fields)
    run_eval(0)
    try:
        model.learn(timesteps, callback=Callback(), reset_num_timesteps=True)
    finally:
        bar.close()
    step, final = clock["last"]
    if step != model.num_timesteps:
        final = run_eval(model.num_timesteps)
    path = save_model(model, os.path.join(out, "model.zip"), venv)
    venv.close()
    summary = {"scenario": scenario, "estimator": estimator, "opponent": opp_name, "seed": seed, "normalize": normalize,
               "init": os.path.abspath(init) if init else None,
               "timesteps": model.num_timesteps, "train_s": clock["train"], "cpu_s": clock["cpu"], "model": path,
               "eval": {k: v for k, v in final.items() if k != "per_seed"}, "overrides": overrides}
    with open(os.path.join(out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    return summary


def main_train(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="robocup-train", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="striker", help="a key of robocup_env.scenarios.SCENARIOS")
    p.add_argument("--estimator", default="oracle", choices=sorted(ESTIMATORS))
    p.add_argument("--opponent", default=None, help=f"{sorted(OPPONENTS)} or a saved model (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timesteps", type=int, default=None,
                   help="PPO timesteps (learner-robot steps); default 1M, or no cap below the time budget when "
                        "--minutes or --cpu-minutes is given")
    p.add_argument("--minutes", type=float, default=None, help="stop after this much training time (wall clock)")
    p.add_argument("--cpu-minutes", type=float, default=None,
                   help="stop after this much CPU time of the trainer and its workers (2 per wall minute on an idle 2-core machine)")
    p.add_argument("--n-envs", type=int, default=N_ENVS, help="match copies")
    p.add_argument("--workers", type=int, default=2, help="processes stepping the copies, this one included (TeamVecEnv)")
    p.add_argument("--eval-every", type=int, default=50_000, help="timesteps between evaluations")
    p.add_argument("--eval-seeds", type=int, default=None, help="use the first N evaluation seeds (default all)")
    p.add_argument("--init", default=None, help="start from this saved model (curriculum)")
    p.add_argument("--out", default="runs/train", help="output directory")
    p.add_argument("--tensorboard", default=None, help="TensorBoard log directory (needs tensorboard)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    p.add_argument("--ppo", action="append", default=[], metavar="KEY=VALUE", help="PPO argument (repeatable)")
    p.add_argument("--no-normalize", action="store_true",
                   help="train on the vectors as they are (default: through SB3's VecNormalize, observations and rewards)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    say_if_compiling("robocup-train")
    try:
        s = train(a.scenario, a.estimator, a.seed, a.timesteps, a.minutes, a.cpu_minutes, a.n_envs, a.workers, a.opponent, a.out,
                  a.eval_every, a.eval_seeds, a.init, a.tensorboard, not a.no_progress, _parse_set(a.ppo),
                  not a.no_normalize, **_parse_set(a.set))
    except (ValueError, ImportError) as exc:
        print(f"robocup-train: error: {exc}", file=sys.stderr)
        return 2
    e = s["eval"]
    print(f"{s['scenario']} / {s['estimator']} vs {s['opponent']}: {s['timesteps']} timesteps in "
          f"{s['train_s'] / 60:.1f} min ({s['cpu_s'] / 60:.1f} CPU-min); goal rate {e['goal_rate']:.2f} over "
          f"{e['episodes']} seeds; model {s['model']}")
    return 0


def main_eval(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="robocup-eval", description="Play a saved model over seeds; goal rate and difference.")
    p.add_argument("model", nargs="?", default=None, help="a model saved by robocup-train (or agents.save_model)")
    p.add_argument("--policy", default=None, choices=sorted(set(OPPONENTS) - {"none"}),
                   help="evaluate a scripted policy instead of a model")
    p.add_argument("--scenario", default=None, help="default: the model's training scenario")
    p.add_argument("--estimator", default=None, choices=sorted(ESTIMATORS), help="default: the model's")
    p.add_argument("--opponent", default=None, help=f"{sorted(OPPONENTS)} or a saved model (default: the scenario's)")
    p.add_argument("--seeds", type=int, default=None, help="the first N evaluation seeds (default all)")
    p.add_argument("--json", default=None, help="also write the result as JSON here")
    a = p.parse_args(argv)
    say_if_compiling("robocup-eval")
    try:
        if (a.model is None) == (a.policy is None):
            raise ValueError("give either MODEL or --policy")
        overrides: dict[str, Any] = {}
        if a.model is not None:
            from .sb3_policy import SB3Policy
            policy = SB3Policy(a.model)
            scenario = a.scenario or policy.config.scenario
            est_name = a.estimator or next((k for k, v in ESTIMATORS.items() if v is policy.estimator), "raw")
            if scenario == policy.config.scenario:
                overrides["config"] = policy.config  # exactly what it was trained on
            else:
                overrides.update(scenario=scenario, observation_frame=policy.config.observation_frame)
        else:
            policy, scenario, est_name = OPPONENTS[a.policy], a.scenario, a.estimator or "oracle"
        if not scenario:
            raise ValueError("no scenario: pass --scenario")
        opp = a.opponent or scenario_opponent(scenario)
        overrides.setdefault("config", None)
        if overrides["config"] is None:
            overrides["scenario"] = scenario
        res = evaluate(policy, scenario_seeds(scenario, a.seeds), _opponent(opp), _estimator(est_name), **overrides)
    except (ValueError, TypeError) as exc:
        print(f"robocup-eval: error: {exc}", file=sys.stderr)
        return 2
    lo, hi = res["goal_rate_ci"]
    dlo, dhi = res["goal_difference_ci"]
    print(f"{a.model or a.policy} on {scenario} ({est_name}) vs {opp}, {res['episodes']} seeds: goal rate "
          f"{res['goal_rate']:.2f} (95 % CI {lo:.2f}..{hi:.2f}), goal difference {res['goal_difference']:+.2f} per "
          f"episode (95 % CI {dlo:+.2f}..{dhi:+.2f}), {res['goals_for']} for / {res['goals_against']} against")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return 0
