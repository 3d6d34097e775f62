import json

import numpy as np
import pytest

from benchmarks.estimation import main, parse_seeds
from benchmarks.metrics import gospa


def test_gospa_parts():
    t = np.array([[0.0, 0.0], [3.0, 0.0]])
    e = np.array([[0.3, 0.4], [10.0, 10.0]])
    loc, miss, false = gospa(t, e)
    assert loc == pytest.approx(0.25) and miss == pytest.approx(0.5) and false == pytest.approx(0.5)
    assert gospa(t, np.zeros((0, 2))) == (0.0, 1.0, 0.0)
    assert gospa(np.zeros((0, 2)), e) == (0.0, 0.0, 1.0)


def test_ball_nees_median_of_known_errors():
    from benchmarks.metrics import ErrorAccumulator
    from estimators.belief import Belief, Estimate
    from robocup_env import WorldState
    truth = WorldState(np.zeros((2, 3)), np.zeros((2, 3)), np.array([1.0, 0.0, 0.0, 0.0]), 0.0, (0, 0))
    acc = ErrorAccumulator(consistency=True)
    for err in (0.1, 0.2, 0.3):  # ball sigma 0.1 m per axis: NEES = (err / 0.1)^2 = 1, 4, 9
        ball = Estimate(np.array([1.0 + err, 0.0, 0.0, 0.0]), np.diag([0.01, 0.01, 1.0, 1.0]))
        beliefs = {a: Belief(a, 0.0, Estimate(np.zeros(3), np.eye(3)), ball) for a in ("blue_0", "red_0")}
        acc.add(truth, beliefs, ["blue_0", "red_0"])
    assert acc.summary()["ball_nees_median"] == pytest.approx(4.0)
    assert acc.summary()["ball_rmse_m"] == pytest.approx(np.sqrt((0.01 + 0.04 + 0.09) / 3))


def test_parse_seeds():
    assert parse_seeds("0-3,7") == [0, 1, 2, 3, 7]
    with pytest.raises(ValueError, match="no seeds"):
        parse_seeds(",")


def test_estimation_table_and_json(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert main(["--seeds", "0", "--steps", "30", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "oracle" in text and "ekf" in text and "mean" in text
    rows = {r["estimator"]: r for r in json.loads(out.read_text())["rows"]}
    assert rows["oracle"]["self_pos_rmse_m"] == 0.0 and rows["oracle"]["gospa_m2"] == 0.0
    assert 0.0 < rows["ekf"]["self_pos_rmse_m"] < 0.3
    assert "ball NEES" in text and rows["ekf"]["ball_nees_median"] > 0
    assert main(["--estimators", "magic"]) == 2


def test_ball_ages_table_and_unseen_move_rate_option(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert main(["--seeds", "0", "--steps", "60", "--estimators", "ekf", "--ball-ages", "--unseen-move-rate", "0",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ball by age of the estimate" in text and "[0, 0.05): " in text
    bins = json.loads(out.read_text())["rows"][0]["ball_by_age"]
    assert [b["age_from_s"] for b in bins] == [0.0, 0.05, 0.5, 1.0]
    assert sum(b["count"] for b in bins) > 0


def test_throughput_command_prints_ratio(capsys):
    from benchmarks.throughput import main as tmain
    assert tmain(["--steps", "50", "--repeats", "1"]) == 0
    text = capsys.readouterr().out
    assert "x mpe2" in text and "robocup 4v4 camera" in text and "peak RSS" in text
    assert "x one small numpy call" in text and "numpy function calls per step" in text
    assert "EKFBelief per step: percepts" in text and "self-localisation" in text and "belief vectors" in text


def test_ekf_stage_clock_covers_every_stage():
    from benchmarks.throughput import EKF_STAGES, ekf_stage_us
    stages = ekf_stage_us(30)
    assert list(stages) == list(EKF_STAGES) and all(v > 0 for v in stages.values())


def test_numpy_call_count_is_deterministic_and_counts_the_estimator_only():
    from benchmarks.throughput import ekf_calls_per_step
    a, b = ekf_calls_per_step(20), ekf_calls_per_step(20)
    assert a == b > 50
