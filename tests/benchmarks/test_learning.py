"""The learning-curve report reads robocup-train outputs, finds the first reach and plots."""

from __future__ import annotations

import csv
import json

import pytest

from benchmarks.learning import first_reach, main, read_run


def write_run(path, rates, init=None, scenario="empty_goal"):
    """A run directory as robocup-train writes it: one evaluation a minute, 2 CPU-minutes each."""
    path.mkdir()
    (path / "summary.json").write_text(json.dumps({"scenario": scenario, "estimator": "oracle", "opponent": "none",
                                                   "timesteps": 1000 * (len(rates) - 1), "train_s": 60.0 * (len(rates) - 1),
                                                   "init": init}))
    with open(path / "curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timesteps", "train_s", "cpu_s", "goal_rate", "goal_rate_lo", "goal_rate_hi", "goal_difference",
                    "mean_length"])
        for k, r in enumerate(rates):
            w.writerow([1000 * k, 60.0 * k, 120.0 * k, r, max(0.0, r - 0.1), min(1.0, r + 0.1), r, 300 - 100 * r])


def test_first_reach_and_table(tmp_path, capsys):
    write_run(tmp_path / "eg", [0.0, 0.5, 0.92, 0.88])
    run = read_run(str(tmp_path / "eg"))
    assert first_reach(run["curve"], 0.9) == pytest.approx(4.0)  # CPU-minutes
    assert first_reach(run["curve"], 0.95) is None
    png = tmp_path / "curves.png"
    assert main([str(tmp_path / "eg"), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("eg "))
    assert row.split()[4:11] == ["3.0", "6.0", "3000", "0.00", "0.92", "0.88", "4.0"]
    assert row.endswith("(reached at 2.0 min wall clock)")
    import matplotlib.image

    assert matplotlib.image.imread(str(png)).ndim == 3


def test_an_interrupted_run_reads_its_last_checkpoint(tmp_path):
    import zipfile
    write_run(tmp_path / "cut", [0.0, 0.3])
    (tmp_path / "cut" / "summary.json").unlink()
    (tmp_path / "cut" / "checkpoints").mkdir()
    with zipfile.ZipFile(tmp_path / "cut" / "checkpoints" / "step_1000.zip", "w") as zf:
        zf.writestr("robocup.json", json.dumps({"config": {"scenario": "striker"}, "estimator": "estimators.ekf.EKFBelief"}))
    run = read_run(str(tmp_path / "cut"))
    assert run["interrupted"] and run["scenario"] == "striker" and run["estimator"] == "ekf"
    assert run["opponent"] == "goalie" and run["timesteps"] == 1000 and run["train_s"] == 60.0


def test_a_curriculum_run_counts_from_its_initial_run(tmp_path, capsys):
    write_run(tmp_path / "eg", [0.0, 0.5, 0.92])  # 4 CPU-minutes
    write_run(tmp_path / "st", [0.1, 0.4, 0.6], init=str(tmp_path / "eg" / "model.zip"), scenario="striker")
    run = read_run(str(tmp_path / "st"))
    assert [r["cpu_min"] for r in run["curve"]] == pytest.approx([4.0, 6.0, 8.0])
    assert first_reach(run["curve"], 0.5) == pytest.approx(8.0)
    assert main([str(tmp_path / "eg"), str(tmp_path / "st"), "--target", "0.5"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("st "))
    assert "8.0 (reached at 4.0 min wall clock) (from eg: +4.0 CPU-min)" in row


def test_a_curriculum_whose_initial_run_is_gone_warns(tmp_path, capsys):
    write_run(tmp_path / "st", [0.1, 0.4], init=str(tmp_path / "gone" / "model.zip"), scenario="striker")
    run = read_run(str(tmp_path / "st"))
    assert [r["cpu_min"] for r in run["curve"]] == pytest.approx([0.0, 2.0])
    err = capsys.readouterr().err
    assert "its initial run" in err and str(tmp_path / "gone") in err
