import json

import pytest

from benchmarks.policies import evaluate, main, parse_seeds, parse_side


def test_evaluate_swaps_sides_and_sums_up():
    r = evaluate(("team", "oracle"), ("random", "oracle"), [0, 1, 2, 3], steps=300, team_size=2)
    assert [s["a_team"] for s in r["per_seed"]] == ["blue", "red", "blue", "red"]
    assert r["won"] + r["drawn"] + r["lost"] == 4
    gd = r["goal_difference"]
    assert gd["n"] == 4 and gd["mean"] == pytest.approx(r["goals_for"] - r["goals_against"])
    assert gd["ci95"][0] <= gd["mean"] <= gd["ci95"][1]
    assert r["errors"]["a"]["ball_rmse_m"] == 0.0 and r["messages"] == {"a": None, "b": None}
    assert r["possession"] == pytest.approx(sum(s["possession"] for s in r["per_seed"]) / 4)


def test_cli_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["--matchup", "team:fused", "team:ekf", "--seeds", "0-1", "--steps", "60", "--team-size", "2",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 seeds x 60 steps, 2 v 2 on 'spl', A blue on even seeds, red on odd" in text
    assert "team:fused     team:ekf" in text
    (r,) = json.loads(out.read_text())
    assert r["a"] == ["team", "fused"] and len(r["per_seed"]) == 2 and r["messages"]["a"] > 0
    assert r["errors"]["a"]["ball_availability"] != r["errors"]["b"]["ball_availability"]


def test_parsing_and_errors(capsys):
    assert parse_side("models/m.zip:raw") == ("models/m.zip", "raw")
    assert parse_seeds("0-2,7") == [0, 1, 2, 7]
    with pytest.raises(ValueError, match="a side is POLICY:ESTIMATOR"):
        parse_side("team")
    assert main(["--matchup", "team:fused", "team:kalman", "--seeds", "0"]) == 2
    assert "got 'team:kalman'" in capsys.readouterr().err
