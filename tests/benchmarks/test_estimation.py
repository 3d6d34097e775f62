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
    assert "each further env adds" in text and "EKF-wrapped" in text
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


# ---------------------------------------------------------------- issue 7: ball GOSPA, scenarios, pairs, reliability
def _world(ball_xy, n=2, time=0.0):
    from robocup_env import WorldState
    return WorldState(np.zeros((n, 3)), np.zeros((n, 3)), np.array([*ball_xy, 0.0, 0.0]), time, (0, 0))


@pytest.mark.parametrize("offset, expected", [(None, 0.5), (0.3, 0.09), (2.0, 1.0)])
def test_ball_gospa_of_hand_made_beliefs(offset, expected):
    from benchmarks.metrics import ErrorAccumulator, ball_gospa
    from estimators.belief import Belief, Estimate
    ball = None if offset is None else Estimate(np.array([1.0, offset, 0.0, 0.0]), np.eye(4))
    acc = ErrorAccumulator()
    beliefs = {a: Belief(a, 0.0, Estimate(np.zeros(3), np.eye(3)), ball) for a in ("blue_0", "red_0")}
    acc.add(_world((1.0, 0.0)), beliefs, ["blue_0", "red_0"])
    s = acc.summary()
    assert s["ball_gospa_m2"] == pytest.approx(expected)
    parts = (s["ball_gospa_localisation_m2"], s["ball_gospa_missed_m2"], s["ball_gospa_false_m2"])
    assert parts == pytest.approx({None: (0, 0.5, 0), 0.3: (0.09, 0, 0), 2.0: (0, 0.5, 0.5)}[offset])
    assert sum(ball_gospa(np.array([1.0, 0.0]), None if ball is None else ball.mean)) == pytest.approx(expected)


def test_accumulator_merge_and_ball_rmse_of_a_subset():
    from benchmarks.metrics import ErrorAccumulator
    from estimators.belief import Belief, Estimate
    a, b, pooled = ErrorAccumulator(), ErrorAccumulator(), ErrorAccumulator()
    for acc, err in ((a, 0.3), (b, 0.4)):
        beliefs = {x: Belief(x, 0.0, Estimate(np.zeros(3), np.eye(3)),
                             Estimate(np.array([err * (k + 1), 0.0, 0.0, 0.0]), np.eye(4)))
                   for k, x in enumerate(("blue_0", "red_0"))}
        acc.add(_world((0.0, 0.0)), beliefs, ["blue_0", "red_0"])
        pooled.merge(acc)
    assert pooled.ball_rmse_of(["blue_0"]) == pytest.approx(np.sqrt((0.09 + 0.16) / 2))
    assert pooled.ball_rmse_of(["red_0"]) == pytest.approx(np.sqrt((0.36 + 0.64) / 2))
    assert pooled.summary()["ball_rmse_m"] == pytest.approx(np.sqrt((0.09 + 0.16 + 0.36 + 0.64) / 4))
    assert pooled.summary()["ball_gospa_m2"] == pytest.approx((0.09 + 0.16 + 0.36 + 0.64) / 4)
    assert np.isnan(pooled.ball_rmse_of(["blue_1"]))


def test_paired_difference_t_interval():
    from scipy.stats import t

    from benchmarks.metrics import paired_difference
    a, b = [1.0, 2.0, 4.0], [0.5, 1.0, 2.0]  # differences 0.5, 1, 2: mean 7/6
    d = paired_difference(a, b)
    sd = np.std([0.5, 1.0, 2.0], ddof=1)
    assert d["mean"] == pytest.approx(7 / 6) and d["n"] == 3
    assert d["ci95"] == pytest.approx([7 / 6 - t.ppf(0.975, 2) * sd / np.sqrt(3), 7 / 6 + t.ppf(0.975, 2) * sd / np.sqrt(3)])
    assert np.isnan(paired_difference([1.0], [0.0])["ci95"]).all()
    with pytest.raises(ValueError, match="equal-length"):
        paired_difference([1.0, 2.0], [1.0])


def test_tiny_run_pairs_mean_against_ekf_seed_by_seed():
    from benchmarks.estimation import PAIRED_KEYS, run_all
    rows = run_all(["mean"], {"nominal": {}}, [0, 1], 60)
    assert [r["estimator"] for r in rows] == ["mean", "ekf"]  # ekf added as the reference
    mean, ekf = rows
    assert [s["seed"] for s in mean["per_seed"]] == [0, 1] and "paired_vs_ekf" not in ekf
    for k in PAIRED_KEYS:
        want = np.mean([s[k] for s in mean["per_seed"]]) - np.mean([s[k] for s in ekf["per_seed"]])
        got = mean["paired_vs_ekf"][k]
        assert got["mean"] == pytest.approx(want, abs=1e-12) and got["n"] == 2
        assert got["ci95"][0] <= got["mean"] <= got["ci95"][1]
    # the pooled availability is the seed average (equal steps per seed)
    assert mean["ball_availability"] == pytest.approx(np.mean([s["ball_availability"] for s in mean["per_seed"]]))


def test_scenarios_table_and_unknown_names(capsys):
    from benchmarks.estimation import LOSS30, SCENARIOS, scenario_overrides, stationary_loss
    assert list(SCENARIOS) == ["nominal", "loss30", "latency500", "biased", "mirrored", "ghost"]
    assert SCENARIOS["biased"] == {"faults.biased_agent": "blue_2", "faults.bias_offset": 1.0, "faults.start_time": 10.0}
    assert SCENARIOS["latency500"]["comm.base_latency"] == 0.5
    assert stationary_loss(*(LOSS30[f"comm.{k}"] for k in ("p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"))) \
        == pytest.approx(0.30)
    assert stationary_loss(0.02, 0.25, 0.02, 0.7) == pytest.approx(0.02 / 0.27 * 0.7 + 0.25 / 0.27 * 0.02)
    assert list(scenario_overrides(["ghost", "nominal"])) == ["ghost", "nominal"]
    with pytest.raises(ValueError, match=r"unknown scenario 'storm'; choose from \['biased', 'ghost'"):
        scenario_overrides(["nominal", "storm"])
    assert main(["--scenarios", "nominal,storm", "--steps", "5"]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'storm'" in err and "'latency500', 'loss30', 'mirrored', 'nominal'" in err


def test_detection_delays_and_false_alarms_of_a_synthetic_trust_series():
    from benchmarks.metrics import TrustRecorder, detection_delays, reliability_summary
    times = np.arange(1, 101) * 0.1  # 0.1 .. 10 s
    flags = np.stack([times >= 3.0, np.zeros(100, bool), (times >= 2.5) | (times < 1.0)], axis=1)
    assert detection_delays(times, flags, 2.0) == pytest.approx([1.0, np.inf, 0.5])
    agents = ["blue_0", "blue_1", "blue_2", "red_0", "red_1"]

    class B:  # a belief as the recorder reads it
        def __init__(self, pose, trust):
            self.self_pose, self.trust = type("E", (), {"mean": np.asarray(pose, float)})(), trust

    rec = TrustRecorder(agents, "blue_2", start_time=1.0, onset="pose")
    for t in times:
        off = 0.6 if t >= 2.0 else 0.2  # the faulty robot's self-pose error passes 0.5 m at 2 s
        beliefs = {a: B((0.0, 0.0, 0.0), {}) for a in agents}
        beliefs["blue_2"] = B((off, 0.0, 0.0), {"blue_0": 0.9})
        beliefs["blue_0"] = B((0, 0, 0), {"blue_2": 0.2 if t >= 3.0 else 0.9, "blue_1": 0.4 if t < 1.0 else 0.9})
        beliefs["blue_1"] = B((0, 0, 0), {"blue_2": 0.9})
        rec.add(_world((0.0, 0.0), n=5, time=float(t)), beliefs)
    res = rec.result()
    assert res["onset_s"] == pytest.approx(2.0) and res["delays_s"] == [pytest.approx(1.0), None]
    # triples per step: blue_0 and blue_1 each judge one healthy mate, red_0 and red_1 each other: 4
    assert res["false_triples"] == 400 and res["false_flags"] == 9  # blue_0 flags blue_1 at 0.1 .. 0.9 s
    s = reliability_summary([res, {**res, "delays_s": [0.5, 2.0]}])
    assert s["detected_share"] == pytest.approx(0.75) and s["observer_seeds"] == 4
    assert s["detection_delay_median_s"] == pytest.approx(1.5)  # of 0.5, 1, 2, never
    assert s["detection_delay_median_detected_s"] == pytest.approx(1.0)
    assert s["false_alarm_pct"] == pytest.approx(100 * 18 / 800) and s["onset_share"] == 1.0
    assert reliability_summary([res])["detection_delay_median_s"] is None  # half never: the median is never
    with pytest.raises(ValueError, match="invalid TrustRecorder: faulty='blue_9'"):
        TrustRecorder(agents, "blue_9")


def _fake_trusting_ekf():
    """An EKFBelief whose beliefs carry hand-made trust and which offers comm_stats()."""
    from dataclasses import replace

    from estimators import EKFBelief

    class TrustingEKF(EKFBelief):
        def _picture(self, time):
            pic = super()._picture(time)
            ag = self.possible_agents
            trust = np.array([[0.9 if m != a and m[:3] == a[:3] else np.nan for m in ag] for a in ag])
            if time >= 3.0 - 1e-9:
                trust[ag.index("blue_0"), ag.index("blue_2")] = trust[ag.index("blue_1"), ag.index("blue_2")] = 0.2
            trust[ag.index("red_0"), ag.index("red_1")] = 0.4
            return replace(pic, trust=trust)

        def comm_stats(self):
            return {"sent": 100, "delivered": 250, "lost": 40, "late": 10, "refused": 0, "rejected": 5,
                    "budget": 200, "used": 50}

    return TrustingEKF


def test_message_and_reliability_blocks_of_a_trusting_estimator(monkeypatch):
    import benchmarks.estimation as be
    monkeypatch.setitem(be.ESTIMATORS, "trusting", _fake_trusting_ekf())
    real = be._fault_of  # the fault is marked by a setting that leaves the trajectory unchanged
    monkeypatch.setattr(be, "_fault_of", lambda c: ("blue_2", "start", 1.0) if c.rules.progress_weight == 0.2 else real(c))
    rows = be.run_all(["trusting"], {"nominal": {}, "ghost": {"rules.progress_weight": 0.2}}, [0, 1], 60)
    by = {(r["scenario"], r["estimator"]): r for r in rows}
    nominal, fault = by["nominal", "trusting"], by["ghost", "trusting"]
    assert nominal["comm"] == {"sent": 200, "delivered": 500, "lost": 80, "late": 20, "refused": 0, "rejected": 10,
                               "budget": 400, "used": 100, "budget_used_pct": 25.0,
                               "msgs_per_s_per_team": pytest.approx(200 / (2 * 12.0))}
    assert "comm" not in by["nominal", "ekf"] and "reliability" not in by["nominal", "ekf"]
    q = fault["reliability"]
    assert q["faulty_agent"] == "blue_2" and q["onset_share"] == 1.0 and q["observer_seeds"] == 6
    assert q["detected_share"] == pytest.approx(4 / 6)  # blue_0 and blue_1 flag it 2 s after the onset, blue_3 never
    assert q["detection_delay_median_s"] == pytest.approx(2.0) and q["detection_delay_median_detected_s"] == pytest.approx(2.0)
    assert q["false_alarm_pct"] == pytest.approx(100 / 18)  # red_0 -> red_1 in 1 of 18 healthy triples per step
    assert q["healthy_ball_rmse_m"] == pytest.approx(be._rmse_of(fault, ["blue_0", "blue_1", "blue_3"]))
    # fault-free: 24 triples per step; flagged: blue_0, blue_1 -> blue_2 in 31 of 60 steps, red_0 -> red_1 in all
    assert nominal["reliability"]["false_alarm_pct"] == pytest.approx(100 * (2 * 31 + 60) / (24 * 60))
    assert nominal["reliability"]["faulty_agent"] is None and "vs_nominal" not in nominal
    assert fault["vs_nominal"]["healthy_ball_rmse_ratio"] == pytest.approx(1.0)  # same trajectory, same filter
    assert fault["paired_vs_ekf"]["ball_rmse_m"]["mean"] == 0.0
    text = "\n".join(be.format_blocks(rows))
    assert "ghost      trusting    blue_2      67%     2.0 / 2.0    5.56%" in text and "(x1.00)" in text
    assert "nominal    trusting    -             -       - / -      8.47%" in text
    assert "nominal    trusting        200     80     20     10    25.0%    8.33" in text
    assert "ghost      trusting    +0.000 [+0.000, +0.000]" in text
