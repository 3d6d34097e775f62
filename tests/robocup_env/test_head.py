"""Commanded head control (issue 8): a fifth action component sets the head-yaw target."""

import math

import numpy as np
import pytest
from helpers import EXACT_CAMERA, NO_MOTION_NOISE

import robocup_env
from estimators import EKFBelief


def _env(**overrides):
    return robocup_env.parallel_env(team_size=1, head_mode="commanded", **EXACT_CAMERA, **NO_MOTION_NOISE,
                                    **overrides)


def _look(yaw):
    return {a: np.array([0, 0, 0, -1, yaw], np.float32) for a in ("blue_0", "red_0")}


def test_action_space_has_a_fifth_component_only_when_commanded():
    assert robocup_env.parallel_env(team_size=1).action_space("blue_0").shape == (4,)
    env = _env()
    assert env.action_space("red_0").shape == (5,) and env.action_space("red_0").dtype == np.float32
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action of 'blue_0' has shape \(4,\), expected \(5,\) = forward, "
                                         r"leftward, turn, kick, head_yaw"):
        env.step({"blue_0": np.zeros(4), "red_0": np.zeros(5)})
    with pytest.raises(ValueError, match=r"action of 'red_0' is not finite: head_yaw in \[0.0, 0.0, 0.0, 0.0, nan\]"):
        env.step({"blue_0": np.zeros(5), "red_0": np.array([0, 0, 0, 0, np.nan])})
    with pytest.raises(ValueError, match=r"camera.head_mode='nod' \(must be 'fixed', 'scan' or 'commanded'\)"):
        robocup_env.parallel_env(head_mode="nod")
    with pytest.raises(ValueError, match=r"camera.head_speed=0.0 \(must be > 0\)"):
        robocup_env.parallel_env(**{"camera.head_speed": 0.0})


def test_commanded_head_turns_at_head_speed_and_the_camera_sees_to_the_left():
    env = _env()
    cam = env.config.camera
    assert cam.head_speed == pytest.approx(math.pi) and cam.max_head_yaw == pytest.approx(math.radians(119.5))
    per_step = cam.head_speed * env.config.dt
    steps = math.ceil(cam.max_head_yaw / per_step)
    assert steps == 7
    # a ball 1.5 m away at 115 deg to blue_0's left: outside the 56 deg cone while it looks ahead
    bearing = math.radians(115)
    ball = (-2.0 + 1.5 * math.cos(bearing), 1.5 * math.sin(bearing))
    obs, infos = env.reset(seed=0, options={"poses": {"blue_0": (-2.0, 0.0, 0.0), "red_0": (3.0, -2.0, math.pi)},
                                            "ball": ball})
    assert obs["blue_0"][4] == 0.0 and not [d for d in infos["blue_0"]["camera"].detections if d.kind == "ball"]
    for k in range(1, steps + 1):
        obs, _, _, _, infos = env.step(_look(1.0))
        expected = min(k * per_step, cam.max_head_yaw)
        assert obs["blue_0"][4] == pytest.approx(expected, abs=1e-6)
        assert infos["blue_0"]["camera"].head_yaw == pytest.approx(expected, abs=1e-12)
        assert env.head_yaws()[0] == pytest.approx(expected, abs=1e-12)
        assert (expected == cam.max_head_yaw) == (k == steps)
    balls = [d for d in infos["blue_0"]["camera"].detections if d.kind == "ball"]
    assert len(balls) == 1 and balls[0].bearing == pytest.approx(bearing, abs=1e-9)
    assert balls[0].range == pytest.approx(1.5, abs=1e-9)
    # -0.5 turns back at the same speed to half the limit on the right
    obs, *_ = env.step(_look(-0.5))
    assert obs["blue_0"][4] == pytest.approx(cam.max_head_yaw - per_step, abs=1e-6)
    for _ in range(10):
        obs, *_ = env.step(_look(-0.5))
    assert obs["blue_0"][4] == pytest.approx(-0.5 * cam.max_head_yaw, abs=1e-6)
    env.reset(seed=1)
    assert env.head_yaws().tolist() == [0.0, 0.0]  # every reset starts looking ahead


def test_ekf_belief_and_renderer_with_a_commanded_head():
    env = EKFBelief(robocup_env.parallel_env(team_size=(2, 1), head_mode="commanded", render_mode="rgb_array",
                                             max_cycles=30))
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    while env.agents:
        obs, *_ = env.step({a: rng.uniform(-1, 1, 5).astype(np.float32) for a in env.agents})
    assert all(np.isfinite(o).all() for o in obs.values())
    assert env.render().ndim == 3 and np.abs(env.unwrapped.head_yaws()).max() > 0
