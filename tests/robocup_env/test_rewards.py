"""Rewards (sparse and shaped) and the per-step play infos (issue 8)."""

import math

import numpy as np
import pytest
from helpers import NO_MOTION_NOISE

import robocup_env
from robocup_env import make_config
from robocup_env.rewards import kick_on_target

ONLY = {f"rules.{w}": 0.0 for w in ("goal_weight", "approach_weight", "progress_weight", "kick_weight",
                                   "possession_weight")}


def _kick_setup(heading=0.0, **overrides):
    """blue_0 1.5 m before red's goal, facing ``heading``, the ball at its feet in that
    direction; red_0 out of the way."""
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE, **overrides)
    hl = env.config.field.half_length
    x = hl - 1.5
    ball = (x + 0.27 * math.cos(heading), 0.27 * math.sin(heading))
    obs, infos = env.reset(seed=0, options={"poses": {"blue_0": (x, 0.0, heading), "red_0": (0.0, 2.0, 0.0)},
                                            "ball": ball})
    return env, infos


def _act(kick):
    return {"blue_0": np.array([0, 0, 0, kick], np.float32), "red_0": np.zeros(4, np.float32)}


def test_scripted_kick_into_the_goal_sets_the_play_infos():
    env, infos = _kick_setup()
    for a in env.agents:
        assert infos[a]["kicked"] is False and infos[a]["kick_on_target"] is False
        assert infos[a]["last_touch"] is None
        assert infos[a]["team_episode"] == {"return": 0.0, "goals_for": 0, "goals_against": 0,
                                            "goal_difference": 0, "length": 0}
    _, rewards, _, _, infos = env.step(_act(1.0))
    b, r = infos["blue_0"], infos["red_0"]
    assert b["kicked"] and b["kick_on_target"] and not r["kicked"] and not r["kick_on_target"]
    assert b["last_touch"] == r["last_touch"] == "blue_0"
    returns = {"blue": rewards["blue_0"], "red": rewards["red_0"]}
    steps = 1
    while infos["blue_0"]["goal"] is None:
        _, rewards, _, _, infos = env.step(_act(-1.0))
        returns = {"blue": returns["blue"] + rewards["blue_0"], "red": returns["red"] + rewards["red_0"]}
        steps += 1
        assert not infos["blue_0"]["kicked"] and steps < 20
    assert infos["blue_0"]["goal"] == "blue" and rewards == {"blue_0": 1.0, "red_0": -1.0}  # sparse
    assert infos["blue_0"]["last_touch"] == "blue_0"  # the scorer is named in the goal's step
    be, re_ = infos["blue_0"]["team_episode"], infos["red_0"]["team_episode"]
    assert be == {"return": returns["blue"], "goals_for": 1, "goals_against": 0, "goal_difference": 1, "length": steps}
    assert re_ == {"return": returns["red"], "goals_for": 0, "goals_against": 1, "goal_difference": -1,
                   "length": steps}
    _, _, _, _, infos = env.step(_act(-1.0))  # the kick-off restarts play: nobody has touched the ball since
    assert infos["blue_0"]["last_touch"] is None and infos["blue_0"]["team_episode"]["goals_for"] == 1


def test_kicks_off_target_or_too_weak_are_not_on_target():
    env, _ = _kick_setup(heading=math.pi / 2)  # along the goal line's direction: wide
    _, _, _, _, infos = env.step(_act(1.0))
    assert infos["blue_0"]["kicked"] and not infos["blue_0"]["kick_on_target"]
    env, _ = _kick_setup()
    _, _, _, _, infos = env.step(_act(0.1))  # 0.3 m/s rolls 0.15 m, not to the goal line
    assert infos["blue_0"]["kicked"] and not infos["blue_0"]["kick_on_target"]
    cfg = make_config()
    hl = cfg.field.half_length
    assert kick_on_target(cfg, (0.0, 0.0), (3.0, 0.0), 1.0) and not kick_on_target(cfg, (0.0, 0.0), (3.0, 0.0), -1.0)
    assert not kick_on_target(cfg, (hl - 1.0, 0.0), (3.0, 3.0 * 0.8), 1.0)  # aimed past the post at 0.8 m
    assert kick_on_target(cfg, (hl - 1.0, 0.0), (3.0, 3.0 * 0.6), 1.0)


def test_kick_reward_is_paid_once_per_kick_on_target():
    env, _ = _kick_setup(**{**ONLY, "rules.kick_weight": 0.25, "reward_mode": "shaped"})
    _, rewards, _, _, _ = env.step(_act(1.0))
    assert rewards == {"blue_0": 0.25, "red_0": 0.0}
    _, rewards, _, _, _ = env.step(_act(-1.0))
    assert rewards == {"blue_0": 0.0, "red_0": 0.0}


def test_approach_is_potential_based_on_the_nearest_robot():
    cfg = {**ONLY, "rules.approach_weight": 0.5, "rules.shaping_gamma": 1.0, "reward_mode": "shaped"}
    env = robocup_env.parallel_env(team_size=(2, 1), **NO_MOTION_NOISE, **cfg)
    poses = {"blue_0": (-2.0, 0.0, 0.0), "blue_1": (-1.0, 1.0, 0.0), "red_0": (2.0, 0.0, math.pi)}
    env.reset(seed=0, options={"poses": poses, "ball": (0.0, 1.0)})
    walk = {"blue_0": np.zeros(4, np.float32), "blue_1": np.array([1, 0, 0, -1], np.float32),
            "red_0": np.zeros(4, np.float32)}
    for _ in range(5):
        before = env.truth()
        _, rewards, _, _, _ = env.step(walk)
        after = env.truth()
        d0 = math.hypot(*(before.poses[1, :2] - before.ball[:2]))
        d1 = math.hypot(*(after.poses[1, :2] - after.ball[:2]))
        assert rewards["blue_0"] == rewards["blue_1"] == pytest.approx(0.5 * (d0 - d1), abs=1e-12)
        assert rewards["blue_1"] > 0 and rewards["red_0"] == 0.0  # red stands still, gamma = 1
    # gamma < 1 pays (1 - gamma) * distance to a standing team
    env = robocup_env.parallel_env(team_size=(1, 1), **NO_MOTION_NOISE, **{**cfg, "rules.shaping_gamma": 0.9})
    env.reset(seed=0, options={"poses": {"blue_0": (-2.0, 0.0, 0.0), "red_0": (2.0, 1.0, math.pi)},
                               "ball": (0.0, 0.0)})
    _, rewards, _, _, _ = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    assert rewards["blue_0"] == pytest.approx(0.5 * 0.1 * 2.0)
    assert rewards["red_0"] == pytest.approx(0.5 * 0.1 * math.sqrt(5.0))


def _goal_distance(xy, gx):
    return math.hypot(gx - xy[0], xy[1])


def test_progress_is_the_ball_approaching_the_opponent_goal_and_possession_is_zero_sum():
    cfg = {**ONLY, "rules.progress_weight": 2.0, "rules.possession_weight": 0.01, "reward_mode": "shaped"}
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE, **cfg)
    hl = env.config.field.half_length
    env.reset(seed=0, options={"poses": {"blue_0": (-3.0, 0.0, 0.0), "red_0": (0.27, 0.0, math.pi)},
                               "ball": (0.0, 0.0, -1.0, 0.0)})
    before = env.truth().ball[:2].copy()
    _, rewards, _, _, _ = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    after = env.truth().ball[:2]
    assert after[0] < before[0]  # rolling toward blue's goal, red at the ball
    blue = 2.0 * (_goal_distance(before, hl) - _goal_distance(after, hl)) / hl
    red = 2.0 * (_goal_distance(before, -hl) - _goal_distance(after, -hl)) / hl
    assert blue < 0 < red
    assert rewards["blue_0"] == pytest.approx(blue - 0.01, abs=1e-12)
    assert rewards["red_0"] == pytest.approx(red + 0.01, abs=1e-12)
    assert rewards["red_0"] == pytest.approx(-rewards["blue_0"], abs=1e-9)  # on the centre line: it cancels
    # near red's goal line, a ball rolling along the line toward the goal's centre is progress; away is not
    for vy, sign in ((1.0, 1), (-1.0, -1)):
        env.reset(seed=0, options={"poses": {"blue_0": (-3.0, 0.0, 0.0), "red_0": (-3.0, 2.0, 0.0)},
                                   "ball": (hl - 0.4, -1.5, 0.0, vy)})
        before = env.truth().ball[:2].copy()
        _, rewards, _, _, _ = env.step({a: np.zeros(4, np.float32) for a in env.agents})
        after = env.truth().ball[:2]
        assert after[0] == pytest.approx(before[0])
        blue = 2.0 * (_goal_distance(before, hl) - _goal_distance(after, hl)) / hl
        assert sign * rewards["blue_0"] > 0 and rewards["blue_0"] == pytest.approx(blue, abs=1e-12)


def test_a_goal_is_terminal_for_the_approach_so_a_shot_is_not_fined():
    """The approach paid from the start to a goal sums to the start's distance, however far
    the shot left the kicker behind (phi = 0 after a goal)."""
    w = 0.5
    env, _ = _kick_setup(**{**ONLY, "rules.approach_weight": w, "reward_mode": "shaped", "rules.end_on_goal": True})
    start = env.truth()
    d0 = {t: min(math.hypot(*(start.poses[i, :2] - start.ball[:2])) for i in idx)
          for t, idx in (("blue", [0]), ("red", [1]))}
    total, gap = {"blue": 0.0, "red": 0.0}, 0.0
    infos = {"blue_0": {"goal": None}}
    act = _act(1.0)
    while infos["blue_0"]["goal"] is None:
        before = env.truth()
        _, rewards, _, _, infos = env.step(act)
        act = _act(-1.0)
        total = {"blue": total["blue"] + rewards["blue_0"], "red": total["red"] + rewards["red_0"]}
        gap = max(gap, math.hypot(*(before.poses[0, :2] - before.ball[:2])))
    assert gap > 1.0  # the ball ran more than a metre away from the kicker before the goal
    assert total["blue"] == pytest.approx(w * d0["blue"], abs=1e-9)
    assert total["red"] == pytest.approx(w * d0["red"], abs=1e-9)


def test_shaped_reward_is_dense_and_finite_per_team():
    env = robocup_env.parallel_env(team_size=2, reward_mode="shaped", max_cycles=200)
    rng = np.random.default_rng(1)
    env.reset(seed=1)
    steps, nonzero, total = 0, {"blue": 0, "red": 0}, {"blue": 0.0, "red": 0.0}
    while env.agents:
        _, rewards, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        steps += 1
        assert all(np.isfinite(v) for v in rewards.values())
        for team in ("blue", "red"):
            r = rewards[f"{team}_0"]
            assert rewards[f"{team}_1"] == r
            nonzero[team] += r != 0.0
            total[team] += r
    assert steps == 200 and min(nonzero.values()) > 0.5 * steps
    for team in ("blue", "red"):
        assert infos[f"{team}_0"]["team_episode"]["return"] == pytest.approx(total[team], rel=1e-12)
        assert infos[f"{team}_0"]["team_episode"]["return"] != 0.0


def test_sparse_rewards_are_zero_between_goals():
    env = robocup_env.parallel_env(team_size=1, max_cycles=100)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    while env.agents:
        _, rewards, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        if infos["blue_0"]["goal"] is None:
            assert rewards == {"blue_0": 0.0, "red_0": 0.0}


@pytest.mark.parametrize("key, value, why", [("rules.shaping_gamma", 1.5, "[0, 1]"),
                                             ("rules.approach_weight", -0.1, ">= 0"),
                                             ("rules.kick_weight", float("nan"), "finite")])
def test_reward_settings_are_validated(key, value, why):
    with pytest.raises(ValueError, match=rf"{key}=") as exc:
        make_config(**{key: value})
    assert why in str(exc.value)


def test_in_a_full_match_a_goal_pays_no_approach_refund():
    """Without end_on_goal a goal is not terminal: the conceding team's step is the goal's
    -1 plus its ordinary approach change, never softened by a refund of its distance."""
    w = 0.5
    env, _ = _kick_setup(**{**ONLY, "rules.approach_weight": w, "rules.goal_weight": 1.0, "reward_mode": "shaped"})
    infos, act = {"blue_0": {"goal": None}}, _act(1.0)
    while infos["blue_0"]["goal"] is None:
        before = env.truth()
        _, rewards, _, _, infos = env.step(act)
        act = _act(-1.0)
    # red_0 stands far from the ball, which rolls away from it into the goal: its approach
    # change is negative; a refund of its distance (> 2 m) would have made the step positive
    d_red = math.hypot(*(before.poses[1, :2] - before.ball[:2]))
    assert d_red > 2.0
    assert -1.0 - w * 0.5 < rewards["red_0"] <= -1.0
    assert rewards["blue_0"] < 1.0 + w * 0.1  # no refund of blue's distance either
