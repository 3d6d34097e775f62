import numpy as np
import pytest

from benchmarks.yardsticks import (
    YARDSTICK_KEYS,
    YardstickParams,
    _Memories,
    format_yardsticks,
    true_ball_sightings,
    yardsticks,
)
from estimators.percepts import Percepts


def _percepts(ball_z, ball_var, seen):
    n = len(ball_z)
    return Percepts(0.1, np.zeros((n, 3)), np.zeros(n), "camera", ball_seen=np.array(seen),
                    ball_z=np.array(ball_z, float), ball_var=np.array(ball_var, float))


def test_true_sighting_gate_is_four_sigma_in_the_field_frame():
    # robot 0 at the origin facing +y; ball at (0, 2): range 2, bearing 0
    poses = np.array([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]])
    ball = np.array([0.0, 2.0])
    var = [[[0.01, 0.0001]], [[0.01, 0.0001]]]  # sigma_r 0.1 m, sigma_b 0.01 rad: lateral sigma 0.02 m at 2 m
    for dr, db, want in [(0.39, 0.0, True), (0.41, 0.0, False), (0.0, 0.0399, True), (0.0, 0.0401, False)]:
        z = [[[2.0 + dr, db]], [[2.0, 0.0]]]  # robot 1 faces +x: its detection lies at (2, 0), far off
        assert true_ball_sightings(_percepts(z, var, [[True], [True]]), poses, ball).tolist() == [want, False]
    z = [[[2.0, 0.0]], [[2.0, 0.0]]]
    assert not true_ball_sightings(_percepts(z, var, [[False], [True]]), poses, ball)[0]  # an empty slot never counts


def test_true_sightings_agree_with_a_plain_loop_over_field_covariances():
    rng = np.random.default_rng(3)
    n, s = 6, 3
    poses = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    ball = np.array([0.5, -0.2])
    z = np.stack([rng.uniform(0.3, 5, (n, s)), rng.uniform(-0.5, 0.5, (n, s))], -1)
    var = np.stack([rng.uniform(0.01, 2, (n, s)), rng.uniform(1e-3, 0.2, (n, s))], -1)
    seen = rng.random((n, s)) < 0.8
    want = np.zeros(n, bool)
    for i in range(n):
        for k in range(s):
            r, b = z[i, k]
            phi = poses[i, 2] + b
            J = np.array([[np.cos(phi), -r * np.sin(phi)], [np.sin(phi), r * np.cos(phi)]])
            e = poses[i, :2] + r * np.array([np.cos(phi), np.sin(phi)]) - ball
            m2 = e @ np.linalg.solve(J @ np.diag(var[i, k]) @ J.T, e)  # P = J R J'
            want[i] |= bool(seen[i, k] and m2 <= 16.0)
    got = true_ball_sightings(_percepts(z, var, seen), poses, ball)
    assert got.tolist() == want.tolist() and 0 < want.sum() < n


def test_event_triggered_memory_broadcasts_on_moves_at_most_once_a_second():
    mem = _Memories(["blue_0", "blue_1", "red_0", "red_1"], YardstickParams())
    seen_b0 = np.array([True, False, False, False])
    none = np.zeros(4, bool)
    out = mem.step(0.1, seen_b0, np.array([0.0, 0.0]))  # first sighting: broadcast
    assert mem.messages == 1 and out["event_memory"].tolist() == [True, True, False, False]
    assert out["team_see"].tolist() == [True, True, False, False] and out["own_memory"].tolist() == [True] + [False] * 3
    out = mem.step(0.5, seen_b0, np.array([1.0, 0.0]))  # moved 1 m but only 0.4 s later: no message
    assert mem.messages == 1 and out["event_memory"].tolist() == [True, False, False, False]
    assert out["team_memory"].tolist() == [True, True, False, False]
    out = mem.step(1.1, none, np.array([1.0, 0.0]))  # 1 s after the first: the newer sighting goes out
    assert mem.messages == 2 and out["event_memory"].tolist() == [True, True, False, False]
    mem.step(2.5, seen_b0, np.array([1.2, 0.0]))  # moved 0.2 m <= 0.3 m: no message
    assert mem.messages == 2
    out = mem.step(2.6, none, np.array([1.2, 0.45]))  # ball rolled on; the remembered (1.2, 0) is 0.45 m off
    assert out["own_memory"][0] and out["event_memory"][1] and not out["event_memory"][2]  # b1 heard (1, 0): 0.49 m


def test_yardstick_params_are_validated():
    with pytest.raises(ValueError, match=r"invalid YardstickParams: gate_sigmas=0 \(must be a finite number > 0\)"):
        YardstickParams(gate_sigmas=0)
    with pytest.raises(ValueError, match=r"invalid YardstickParams: broadcast_interval=-1.0"):
        YardstickParams(broadcast_interval=-1.0)


def test_yardsticks_of_a_short_run_are_ordered_shares():
    y = yardsticks([0, 1], 120)
    for k in YARDSTICK_KEYS:
        assert 0.0 <= y[k] <= 1.0
    assert y["team_see"] >= y["own_see"] > 0.0
    assert y["own_memory"] >= y["own_see"] and y["team_memory"] >= y["team_see"]
    assert y["team_memory"] >= y["own_memory"] and y["team_memory"] >= y["event_memory"] >= y["own_memory"]
    assert [r["seed"] for r in y["per_seed"]] == [0, 1]
    assert y["event_msgs_per_s_per_team"] == pytest.approx(sum(r["event_messages"] for r in y["per_seed"]) / (2 * 24.0))
    assert 0 < y["event_msgs_per_s_per_team"] <= 4.0  # at most one message a second per robot
    assert "perfect memory (within 0.5 m)" in format_yardsticks(y)


def test_estimation_command_prints_yardsticks(tmp_path, capsys):
    import json

    from benchmarks.estimation import main
    out = tmp_path / "y.json"
    assert main(["--seeds", "0", "--steps", "40", "--estimators", "none", "--yardsticks", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "yardsticks (no estimator): own camera sees the ball" in text and "estimator " not in text
    data = json.loads(out.read_text())
    assert data["rows"] == [] and set(YARDSTICK_KEYS) <= set(data["yardsticks"])
