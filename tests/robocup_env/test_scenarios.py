"""Unequal team sizes and named scenarios (issue 8)."""

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import robocup_env
from robocup_env import RoboCupConfig, make_config
from robocup_env.scenarios import EVAL_SEEDS, SCENARIOS, Scenario


@pytest.mark.parametrize("sizes", [(1, 0), (2, 1)])
def test_pettingzoo_parallel_api_unequal_sides(sizes):
    parallel_api_test(robocup_env.parallel_env(team_size=sizes, max_cycles=60), num_cycles=80)


def test_team_sizes_agents_and_formation_of_unequal_sides():
    env = robocup_env.parallel_env(team_size=[2, 1])
    cfg = env.config
    assert cfg.team_size == (2, 1) and cfg.team_sizes == (2, 1) and cfg.n_agents == 3
    assert env.possible_agents == ["blue_0", "blue_1", "red_0"]
    assert cfg.team_signs.tolist() == [1, 1, -1]
    assert cfg.max_robot_detections == 5  # n_agents + 2
    env.reset(seed=0)
    poses = env.truth().poses
    hl = cfg.field.half_length
    # index 0 of each team keeps its own goal; blue_1 is a defender in blue's half
    assert poses[0, 0] == pytest.approx(-0.93 * hl) and poses[2, 0] == pytest.approx(0.93 * hl)
    assert poses[2, 2] == pytest.approx(math.pi) and -hl < poses[1, 0] < 0
    assert make_config(team_size=(3, 3)).team_size == 3  # equal sides are stored as one int
    red_only = robocup_env.parallel_env(team_size=(0, 2))
    assert red_only.possible_agents == ["red_0", "red_1"]


@pytest.mark.parametrize("bad, why", [((0, 0), "at least one side"), ((-1, 2), "0..7"), ((8, 1), "0..7"),
                                      ((1, 2, 3), "pair"), (0, "1..7"), ((1.0, 1), "pair")])
def test_team_size_errors_name_the_field_and_value(bad, why):
    with pytest.raises(ValueError, match=rf"team_size={bad!r}".replace("(", r"\(").replace(")", r"\)")) as exc:
        make_config(team_size=bad)
    assert why in str(exc.value)


def test_faults_name_agents_of_unequal_sides():
    with pytest.raises(ValueError, match=r"faults.biased_agent='red_1'.*2 v 1.*'red_0'"):
        make_config(team_size=(2, 1), biased_agent="red_1")


def test_scenario_table_and_overrides():
    assert {"empty_goal", "striker", "1v1", "2v1", "4v4"} <= set(SCENARIOS)
    expected = {"empty_goal": ((1, 0), 300, True), "striker": ((1, 1), 400, True), "1v1": ((1, 1), 6000, False),
                "2v1": ((2, 1), 6000, False), "4v4": ((4, 4), 6000, False)}
    for name, (sizes, cycles, end) in expected.items():
        sc = SCENARIOS[name]
        assert isinstance(sc, Scenario) and sc.name == name and sc.description
        env = robocup_env.parallel_env(scenario=name)
        cfg = env.config
        assert (cfg.scenario, cfg.team_sizes, cfg.max_cycles, cfg.rules.end_on_goal) == (name, sizes, cycles, end)
        assert sc.eval_seeds == EVAL_SEEDS
    assert EVAL_SEEDS == tuple(range(10_000, 10_050))
    # the caller's overrides win over the scenario's
    cfg = make_config(scenario="empty_goal", max_cycles=50, **{"rules.end_on_goal": False}, reward_mode="shaped")
    assert (cfg.max_cycles, cfg.rules.end_on_goal, cfg.rules.reward_mode, cfg.team_sizes) == (50, False, "shaped", (1, 0))


def test_unknown_or_mismatched_scenario_raises():
    with pytest.raises(ValueError, match=r"scenario='penalty' \(unknown; choose one of \['1v1', '2v1', '4v4'"):
        robocup_env.parallel_env(scenario="penalty")
    with pytest.raises(ValueError, match=r"scenario='striker' with team_size=4 \(the scenario is 1 v 1"):
        RoboCupConfig(scenario="striker")


def _spawn(env, seed=None, options=None):
    env.reset(seed=seed, options=options)
    t = env.truth()
    return t.poses.copy(), t.ball.copy()


def test_striker_spawn_follows_the_documented_distribution():
    env = robocup_env.parallel_env(scenario="striker")
    fc, rc, bc = env.config.field, env.config.robot, env.config.ball
    hl, hw = fc.half_length, fc.half_width
    balls, strikers = [], []
    for seed in range(60):
        poses, ball = _spawn(env, seed)
        balls.append(ball)
        strikers.append(poses[0])
        assert poses[1].tolist() == pytest.approx([0.93 * hl, 0.0, math.pi])  # the keeper in front of its goal
        assert math.hypot(*(poses[0, :2] - ball[:2])) >= rc.radius + bc.radius + 0.05
    balls, strikers = np.array(balls), np.array(strikers)
    assert np.all(balls[:, 2:] == 0)
    assert 0.15 * hl <= balls[:, 0].min() and balls[:, 0].max() <= 0.65 * hl
    assert np.abs(balls[:, 1]).max() <= 0.5 * hw
    assert 0.05 * hl <= strikers[:, 0].min() and strikers[:, 0].max() <= 0.75 * hl
    assert np.abs(strikers[:, 1]).max() <= 0.7 * hw
    # spread over the documented ranges, not stuck in a corner of them
    assert np.ptp(balls[:, 0]) > 0.35 * hl and np.ptp(strikers[:, 2]) > 4.0


def test_spawn_is_seeded_continues_the_stream_and_yields_to_options():
    a, b = robocup_env.parallel_env(scenario="empty_goal"), robocup_env.parallel_env(scenario="empty_goal")
    pa, ba = _spawn(a, 5)
    pb, bb = _spawn(b, 5)
    assert np.array_equal(pa, pb) and np.array_equal(ba, bb)
    na, nb = _spawn(a), _spawn(b)  # reset(seed=None) continues the seeded stream
    assert np.array_equal(na[0], nb[0]) and np.array_equal(na[1], nb[1])
    assert not np.array_equal(na[1], ba)
    # explicit options win object by object; the rest is the seed's spawn
    p, bl = _spawn(a, 5, {"poses": {"blue_0": (-1.0, 0.5, 0.0)}})
    assert p[0].tolist() == [-1.0, 0.5, 0.0] and np.array_equal(bl, ba)
    far = (-pa[0, 0], -pa[0, 1])  # the point mirrored through the centre spot: clear of the striker
    p, bl = _spawn(a, 5, {"ball": far})
    assert np.array_equal(p, pa) and bl[:2].tolist() == list(far)


def test_ordinary_kickoff_scenarios_start_from_the_formation():
    for name in ("1v1", "2v1", "4v4"):
        env = robocup_env.parallel_env(scenario=name)
        plain = robocup_env.parallel_env(team_size=env.config.team_size)
        assert np.array_equal(_spawn(env, 3)[0], _spawn(plain, 3)[0])


def test_kickoff_formation_is_a_pure_rule_of_the_config():
    """The formation the env resets to, the referee's after a goal and the scenarios' red
    keeper come from one function of the configuration alone."""
    from robocup_env.rules import kickoff_formation

    cfg = make_config(team_size=(3, 2))
    env = robocup_env.parallel_env(config=cfg)
    env.reset(seed=1)
    poses, ball = kickoff_formation(cfg, "blue")
    np.testing.assert_array_equal(env.truth().poses, poses)
    np.testing.assert_array_equal(ball, np.zeros(4))
    red = kickoff_formation(cfg, "red")[0]
    np.testing.assert_array_equal(env.unwrapped.referee.kickoff("red")[0], red)
    np.testing.assert_array_equal(red, poses)  # no striker (index 3) at these sizes: who kicks off changes nothing
    four = make_config(team_size=4)
    blue4, red4 = kickoff_formation(four, "blue")[0], kickoff_formation(four, "red")[0]
    changed = np.flatnonzero((blue4 != red4).any(axis=1)).tolist()
    assert changed == [3, 7]  # the two strikers: the kicking one at the ball, the other outside the circle
    assert math.hypot(*blue4[3, :2]) < four.field.center_circle_radius < math.hypot(*blue4[7, :2])
    striker = robocup_env.parallel_env(scenario="striker")
    keeper = striker.possible_agents.index("red_0")
    np.testing.assert_array_equal(_spawn(striker, 2)[0][keeper], kickoff_formation(striker.config, "blue")[0][keeper])
    with pytest.raises(ValueError, match="kicking team must be 'blue' or 'red', got 'green'"):
        kickoff_formation(cfg, "green")


def _striker_goals(scenario, seeds):
    from agents.roles import Goalie, Striker
    from estimators import OracleBelief

    env = OracleBelief(robocup_env.parallel_env(scenario=scenario))
    policies = {"blue_0": Striker(env.config), "red_0": Goalie(env.config)}
    goals = []
    for seed in seeds:
        env.reset(seed=seed)
        while env.agents:
            _, _, term, trunc, infos = env.step({a: policies[a].act(env.belief(a)) for a in env.agents})
        assert term["blue_0"] == (infos["blue_0"]["goal"] is not None)  # ends at the goal, else truncated
        goals.append(infos["blue_0"]["team_episode"]["goals_for"])
    return goals


@pytest.mark.slow
def test_scripted_striker_scores_against_the_empty_goal_and_less_against_the_keeper():
    seeds = SCENARIOS["empty_goal"].eval_seeds[:8]
    assert sum(_striker_goals("empty_goal", seeds)) == 8
    against_keeper = sum(_striker_goals("striker", seeds))
    assert 2 <= against_keeper <= 7, against_keeper  # 5 of 8 when written


def test_pettingzoo_seed_test_on_a_scenario_with_commanded_heads():
    from pettingzoo.test import parallel_seed_test
    parallel_seed_test(lambda: robocup_env.parallel_env(scenario="striker", head_mode="commanded", max_cycles=50))
