"""robocup-train and robocup-eval: a short run writes its curve, checkpoints and a playable model."""

from __future__ import annotations

import csv
import json

import pytest

from agents import SB3Policy, Striker
from agents.train import BUDGET_TIMESTEPS, evaluate, main_eval, main_train, run_timesteps, scenario_seeds, wilson


def test_wilson_interval_matches_the_closed_form():
    lo, hi = wilson(45, 50)
    assert lo == pytest.approx(0.7864, abs=1e-4) and hi == pytest.approx(0.9565, abs=1e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_scripted_striker_scores_on_the_empty_goal_and_random_does_not():
    seeds = scenario_seeds("empty_goal", 6)
    striker = evaluate(Striker, seeds, None, None, scenario="empty_goal")
    assert striker["episodes"] == 6 and striker["goal_rate"] >= 0.8
    assert striker["goals_against"] == 0 and striker["goal_difference"] == pytest.approx(striker["goal_rate"])
    idle = evaluate(None, seeds[:2], None, None, scenario="empty_goal")  # uniform random actions
    assert idle["goal_rate"] == 0.0 and idle["episodes"] == 2


def test_train_writes_curve_checkpoints_and_a_model_that_eval_plays(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main_train(["--scenario", "empty_goal", "--timesteps", "256", "--n-envs", "2", "--workers", "1",
                     "--eval-every", "128", "--eval-seeds", "2", "--out", str(out), "--no-progress",
                     "--ppo", "n_steps=64", "--ppo", "batch_size=64", "--ppo", "n_epochs=1"])
    assert rc == 0
    assert "empty_goal / oracle vs none: 256 timesteps" in capsys.readouterr().out
    with open(out / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["timesteps"]) for r in rows] == [0, 128, 256]
    assert all(0.0 <= float(r["goal_rate"]) <= 1.0 for r in rows)
    assert {p.name for p in (out / "checkpoints").iterdir()} == {"step_0.zip", "step_128.zip", "step_256.zip"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 256 and summary["eval"]["episodes"] == 2
    policy = SB3Policy(out / "model.zip")
    assert policy.config.scenario == "empty_goal" and policy.config.rules.reward_mode == "shaped"
    assert main_eval([str(out / "model.zip"), "--seeds", "3"]) == 0
    printed = capsys.readouterr().out
    assert "on empty_goal (oracle) vs none, 3 seeds: goal rate" in printed and "95 % CI" in printed


def test_cli_errors_name_the_value(capsys):
    assert main_train(["--scenario", "nowhere", "--no-progress"]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main_eval(["--policy", "striker"]) == 2
    assert "no scenario" in capsys.readouterr().err
    assert main_eval(["--policy", "striker", "--scenario", "empty_goal", "--opponent", "ghost"]) == 2
    assert "unknown opponent 'ghost'" in capsys.readouterr().err


def test_a_time_budget_is_not_cut_short_by_the_default_timestep_cap():
    assert run_timesteps(None, None, None) == 1_000_000
    assert run_timesteps(None, None, 20.0) == run_timesteps(None, 10.0, None) == BUDGET_TIMESTEPS
    assert run_timesteps(5000, None, 20.0) == 5000  # an explicit cap still wins
    with pytest.raises(ValueError, match="invalid timesteps=0"):
        run_timesteps(0, None, None)


def test_the_cli_leaves_the_cap_to_the_budget_and_refuses_ppo_settings_for_a_curriculum(tmp_path, monkeypatch, capsys):
    import agents.train as train_mod
    seen = {}

    def fake_train(*args, **kwargs):
        seen["timesteps"] = args[3]
        raise ValueError("stop here")

    monkeypatch.setattr(train_mod, "train", fake_train)
    assert main_train(["--scenario", "empty_goal", "--cpu-minutes", "1", "--no-progress"]) == 2
    assert seen["timesteps"] is None and "stop here" in capsys.readouterr().err
    monkeypatch.undo()
    out = tmp_path / "run"
    assert main_train(["--scenario", "empty_goal", "--timesteps", "64", "--n-envs", "1", "--workers", "1",
                       "--eval-every", "1000", "--eval-seeds", "1", "--out", str(out), "--no-progress",
                       "--ppo", "n_steps=64", "--ppo", "batch_size=64", "--ppo", "n_epochs=1"]) == 0
    capsys.readouterr()
    assert main_train(["--scenario", "striker", "--init", str(out / "model.zip"), "--timesteps", "64", "--n-envs", "1",
                       "--workers", "1", "--out", str(tmp_path / "st"), "--no-progress", "--ppo", "gamma=0.9"]) == 2
    assert "--ppo ['gamma'] with --init" in capsys.readouterr().err
