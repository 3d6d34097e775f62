"""TeamPolicy's head control (camera.head_mode="commanded"): look at a known ball, scan for a lost one."""

import math

import numpy as np
import pytest

import robocup_env
from agents import TeamPolicy
from estimators import EKFBelief
from estimators.belief import Belief, Estimate
from robocup_env.config import RoboCupConfig

CMD = robocup_env.make_config(team_size=2, **{"camera.head_mode": "commanded"})


def _belief(pose, ball=None, age=0.0, time=0.0):
    ball_est = None if ball is None else Estimate(np.array([*ball, 0, 0], float), np.eye(4) * 0.01, age)
    return Belief("blue_1", time, Estimate(np.array(pose, float), np.eye(3) * 1e-4), ball_est, {}, [])


def test_the_head_looks_at_a_fresh_ball_and_the_body_action_is_unchanged():
    p = TeamPolicy(CMD)
    fixed = TeamPolicy(RoboCupConfig(team_size=2))
    b = _belief((0.0, 0.0, 0.0), ball=(1.0, 1.0))
    a = p.act(b)
    assert a.shape == (5,) and a.dtype == np.float32 and fixed.act(b).shape == (4,)
    np.testing.assert_array_equal(a[:4], fixed.act(b))
    assert a[4] == pytest.approx((math.pi / 4) / CMD.camera.max_head_yaw, abs=1e-6)
    # behind the robot: clipped to the head's range, on the nearer side
    assert p.act(_belief((0.0, 0.0, 0.0), ball=(-1.0, -0.1)))[4] == pytest.approx(-1.0)


def test_a_lost_ball_is_searched_by_a_full_scan_a_stale_one_around_its_bearing():
    p = TeamPolicy(CMD)
    cam = CMD.camera
    period = 4 * cam.max_head_yaw / cam.head_speed
    lost = np.array([p.act(_belief((0, 0, 0), time=t))[4] for t in np.linspace(0, period, 201)])
    assert lost.min() == pytest.approx(-1.0, abs=0.02) and lost.max() == pytest.approx(1.0, abs=0.02)
    # the target never moves faster than the head can turn
    step = np.abs(np.diff(lost)) * cam.max_head_yaw / (period / 200)
    assert step.max() <= cam.head_speed * 1.001
    stale = np.array([p.act(_belief((0, 0, 0), ball=(0.0, 2.0), age=3.0, time=t))[4] for t in np.linspace(0, period, 201)])
    centre = (math.pi / 2) / cam.max_head_yaw
    assert stale.min() == pytest.approx(centre - 0.5, abs=0.02) and stale.max() == pytest.approx(1.0)


def _steps_until_seen(head_mode: str, seed: int, limit: int = 300) -> int:
    """Steps until blue_1's own camera first sees a ball placed out of its view (its EKF
    does not know where the ball is)."""
    env = EKFBelief(robocup_env.parallel_env(team_size=(2, 0), max_cycles=limit + 1, **{"camera.head_mode": head_mode}))
    rng = np.random.default_rng(seed)
    bearing = rng.uniform(0.8, math.pi) * rng.choice([-1.0, 1.0])  # outside the 56-degree cone
    r = rng.uniform(1.5, 3.0)
    start = (-2.0, 0.0, 0.0)
    ball = (start[0] + r * math.cos(bearing), start[1] + r * math.sin(bearing))
    env.reset(seed=seed, options={"poses": {"blue_1": start}, "ball": ball})
    policies = {a: TeamPolicy(env.config) for a in env.possible_agents}
    for k in range(limit):
        assert env.belief("blue_1").ball is None or k > 0
        env.step({a: policies[a].act(env.belief(a)) for a in env.agents})
        frame = env.unwrapped.camera_frame("blue_1")
        if any(d.kind == "ball" for d in frame.detections):
            return k + 1
    return limit


def test_a_scanning_head_finds_a_lost_ball_faster_than_a_fixed_one():
    seeds = range(8)
    fixed = np.array([_steps_until_seen("fixed", s) for s in seeds])
    scan = np.array([_steps_until_seen("commanded", s) for s in seeds])
    assert scan.mean() < 0.7 * fixed.mean(), (scan, fixed)
    assert (scan <= fixed).sum() >= 6, (scan, fixed)
