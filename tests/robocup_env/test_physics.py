import math

import numpy as np
import pytest
from helpers import NO_MOTION_NOISE

import robocup_env

OUT_OF_WAY = {"blue_0": (-3.0, -2.8, 0.0), "red_0": (3.0, -2.8, math.pi)}


def still(env):
    return {a: np.zeros(4, np.float32) for a in env.agents}


def test_ball_deceleration_matches_friction():
    env = robocup_env.parallel_env(team_size=1)
    env.reset(seed=0, options={"poses": OUT_OF_WAY, "ball": (-3.0, 0.5, 2.0, 0.0)})
    speeds = []
    for _ in range(30):
        env.step(still(env))
        speeds.append(np.hypot(*env.truth().ball[2:]))
    decel = (speeds[0] - speeds[-1]) / (29 * env.config.dt)
    assert decel == pytest.approx(0.3, rel=0.05)
    # it comes to rest and stays there
    for _ in range(100):
        env.step(still(env))
    assert np.hypot(*env.truth().ball[2:]) < 1e-9


@pytest.mark.parametrize("action, axis, limit", [
    ((1, 0, 0, 0), "forward", 0.25), ((-1, 0, 0, 0), "forward", 0.15),
    ((0, 1, 0, 0), "left", 0.2), ((0, 0, 1, 0), "turn", 1.8),
])
def test_walking_speed_limits_hold_and_are_reached(action, axis, limit):
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0.3), "red_0": (3, 2.5, 0)}, "ball": (-3, -2)})
    peak = 0.0
    for _ in range(15):
        env.step({"blue_0": np.array(action, np.float32), "red_0": np.zeros(4, np.float32)})
        t = env.truth()
        vx, vy, w = t.velocities[0]
        th = t.poses[0, 2]
        v = {"forward": abs(math.cos(th) * vx + math.sin(th) * vy),
             "left": abs(-math.sin(th) * vx + math.cos(th) * vy), "turn": abs(w)}[axis]
        assert v <= limit * 1.02
        peak = max(peak, v)
    assert peak >= 0.97 * limit


def test_acceleration_is_limited():
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0), "red_0": (3, 2.5, 0)}, "ball": (-3, -2)})
    env.step({"blue_0": np.array([1, 0, 0, 0], np.float32), "red_0": np.zeros(4, np.float32)})
    assert env.truth().velocities[0, 0] == pytest.approx(env.config.robot.max_linear_accel * env.config.dt, rel=0.02)


def test_robots_walking_into_each_other_do_not_interpenetrate():
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    env.reset(seed=0, options={"poses": {"blue_0": (-1, 0, 0), "red_0": (1, 0, math.pi)}, "ball": (0, 2)})
    closest = np.inf
    for _ in range(100):
        env.step({a: np.array([1, 0, 0, 0], np.float32) for a in env.agents})
        p = env.truth().poses
        closest = min(closest, np.hypot(*(p[0, :2] - p[1, :2])))
    assert closest >= 2 * 0.2 - 0.02
    assert closest < 0.45  # they did meet


@pytest.mark.slow
def test_20000_random_steps_keep_ball_on_carpet_and_nothing_nan():
    env = robocup_env.parallel_env(max_cycles=20000)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    fc = env.config.field
    hx, hy = fc.carpet_half_length, fc.carpet_half_width
    worst = np.inf
    n = len(env.possible_agents)
    iu = np.triu_indices(n, 1)
    acts = rng.uniform(-1, 1, (20000, n, 4)).astype(np.float32)
    for k in range(20000):
        obs, _, _, _, _ = env.step({a: acts[k, i] for i, a in enumerate(env.possible_agents)})
        t = env.truth()
        assert np.isfinite(t.poses).all() and np.isfinite(t.ball).all() and np.isfinite(t.velocities).all()
        assert abs(t.ball[0]) <= hx and abs(t.ball[1]) <= hy, (k, t.ball)
        d = np.hypot(*(t.poses[:, None, :2] - t.poses[None, :, :2]).transpose(2, 0, 1))[iu]
        worst = min(worst, d.min())
        if k % 1000 == 0:
            assert all(np.isfinite(o).all() for o in obs.values())
    assert worst >= 0.4 - 0.02


def test_ball_rolling_into_goal_scores_once_and_triggers_kickoff():
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    hl = env.config.field.half_length
    env.reset(seed=0, options={"poses": OUT_OF_WAY, "ball": (hl - 0.6, 0.1, 1.5, 0.0)})
    goals, kickoffs = [], 0
    for _ in range(40):
        _, rew, term, trunc, infos = env.step(still(env))
        if infos["blue_0"]["goal"]:
            goals.append(infos["blue_0"]["goal"])
            assert rew == {"blue_0": 1.0, "red_0": -1.0}
            poses, ball = env.referee.kickoff("red")
            np.testing.assert_allclose(env.truth().poses, poses)
            np.testing.assert_allclose(env.truth().ball, ball)
        kickoffs += infos["blue_0"]["kickoff"]
        assert not any(term.values())
    assert goals == ["blue"] and kickoffs == 1 and env.truth().score == (1, 0)


def test_end_on_goal_terminates():
    env = robocup_env.parallel_env(team_size=1, end_on_goal=True)
    hl = env.config.field.half_length
    env.reset(seed=0, options={"poses": OUT_OF_WAY, "ball": (-hl + 0.6, -0.1, -1.5, 0.0)})
    for _ in range(40):
        _, rew, term, trunc, infos = env.step(still(env))
        if any(term.values()):
            break
    assert all(term.values()) and env.agents == [] and env.truth().score == (0, 1)
    assert rew["red_0"] == 1.0 and rew["blue_0"] == -1.0


def test_ball_wide_of_the_posts_is_out_not_goal():
    env = robocup_env.parallel_env(team_size=1)
    fc = env.config.field
    env.reset(seed=0, options={"poses": OUT_OF_WAY, "ball": (fc.half_length - 0.3, 1.5, 1.5, 0.0)})
    outs = 0
    for _ in range(20):
        _, _, _, _, infos = env.step(still(env))
        outs += infos["blue_0"]["ball_out"]
        assert infos["blue_0"]["goal"] is None
    b = env.truth().ball
    assert outs == 1 and b[0] == pytest.approx(fc.half_length) and b[1] == pytest.approx(1.5, abs=0.01)


def test_ball_over_touch_line_is_put_back_on_it():
    env = robocup_env.parallel_env(team_size=1)
    fc = env.config.field
    env.reset(seed=0, options={"poses": OUT_OF_WAY, "ball": (0.5, fc.half_width - 0.3, 0.0, 1.5)})
    for _ in range(15):
        _, _, _, _, infos = env.step(still(env))
        if infos["blue_0"]["ball_out"]:
            break
    assert infos["blue_0"]["ball_out"]
    b = env.truth().ball
    assert b[1] == pytest.approx(fc.half_width) and b[0] == pytest.approx(0.5, abs=1e-6) and not b[2:].any()


@pytest.mark.parametrize("strength", [1.0, 0.5])
def test_kick_gives_ball_speed_along_heading(strength):
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    th = 0.4
    d = 0.2 + 0.05 + 0.05
    env.reset(seed=0, options={"poses": {"blue_0": (0, 0, th), "red_0": (3, 2.5, 0)},
                               "ball": (d * math.cos(th), d * math.sin(th))})
    env.step({"blue_0": np.array([0, 0, 0, strength], np.float32), "red_0": np.zeros(4, np.float32)})
    v = env.truth().ball[2:]
    expect = strength * env.config.robot.kick_speed - 0.3 * env.config.dt
    assert np.hypot(*v) == pytest.approx(expect, rel=0.01)
    assert math.atan2(v[1], v[0]) == pytest.approx(th, abs=1e-6)


def test_no_kick_when_ball_out_of_reach_or_behind():
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    for ball in ((0.8, 0.0), (-0.3, 0.0)):
        env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0), "red_0": (3, 2.5, 0)}, "ball": ball})
        env.step({"blue_0": np.array([0, 0, 0, 1], np.float32), "red_0": np.zeros(4, np.float32)})
        assert not env.truth().ball[2:].any()


def test_process_noise_makes_executed_motion_deviate():
    def run(seed, **kw):
        env = robocup_env.parallel_env(team_size=1, **kw)
        env.reset(seed=seed, options={"poses": {"blue_0": (0, 0, 0), "red_0": (3, 2.5, 0)}, "ball": (-3, -2)})
        for _ in range(30):
            env.step({"blue_0": np.array([1, 0, 0, 0], np.float32), "red_0": np.zeros(4, np.float32)})
        return env.truth().poses[0]
    exact = run(0, **NO_MOTION_NOISE)
    assert exact[1] == pytest.approx(0.0, abs=1e-9) and exact[2] == pytest.approx(0.0, abs=1e-9)
    noisy = [run(s) for s in range(8)]
    spread = np.std([p[2] for p in noisy])
    assert spread > 0.01  # heading random walk of sigma 0.05 rad/s over 3 s
