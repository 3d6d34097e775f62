import pickle

import cloudpickle
import numpy as np
import pytest
from pettingzoo.test import max_cycles_test, parallel_api_test, render_test

import robocup_env
from robocup_env import CameraFrame, Detection


def test_pettingzoo_parallel_api():
    parallel_api_test(robocup_env.parallel_env(max_cycles=120), num_cycles=200)


def test_pettingzoo_parallel_api_global_eye_spl2012():
    parallel_api_test(robocup_env.parallel_env(sensor_mode="global_eye", field="spl2012"), num_cycles=100)


def test_pettingzoo_max_cycles_and_render():
    max_cycles_test(robocup_env)
    render_test(lambda render_mode=None: robocup_env.env(render_mode=render_mode, team_size=2))


def test_agents_spaces_and_first_observation():
    env = robocup_env.parallel_env()
    assert env.possible_agents == [f"blue_{i}" for i in range(4)] + [f"red_{i}" for i in range(4)]
    obs, infos = env.reset(seed=3)
    for a in env.agents:
        assert env.action_space(a).shape == (4,) and env.action_space(a).dtype == np.float32
        assert env.observation_space(a) is env.observation_space(a)
        assert obs[a].dtype == np.float32 and obs[a].shape == (env.layout.size,)
        assert env.observation_space(a).contains(obs[a])
        frame = infos[a]["camera"]
        assert isinstance(frame, CameraFrame) and frame.agent == a
        assert all(isinstance(d, Detection) for d in frame.detections)


def _rollout(seed, steps, action_seed=123, **overrides):
    env = robocup_env.parallel_env(**overrides)
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    trace = [(obs, None, env.truth())]
    for _ in range(steps):
        acts = {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(acts)
        trace.append((obs, rew, env.truth()))
    return trace


def test_same_seed_same_trajectory_bit_for_bit():
    a = _rollout(7, 500)
    b = _rollout(7, 500)
    for (oa, ra, ta), (ob, rb, tb) in zip(a, b):
        for agent in oa:
            assert np.array_equal(oa[agent], ob[agent])
        assert ra == rb
        assert np.array_equal(ta.poses, tb.poses) and np.array_equal(ta.velocities, tb.velocities)
        assert np.array_equal(ta.ball, tb.ball) and ta.score == tb.score and ta.time == tb.time


def test_different_seeds_differ():
    a = _rollout(1, 50)
    b = _rollout(2, 50)
    assert not np.array_equal(a[-1][2].poses, b[-1][2].poses)
    assert not np.array_equal(a[0][0]["blue_0"], b[0][0]["blue_0"])


def test_truth_and_state_agree():
    env = robocup_env.parallel_env(team_size=2)
    env.reset(seed=0)
    t = env.unwrapped.truth()
    s = env.state()
    assert s.shape == env.state_space.shape
    assert t.poses.shape == (4, 3) and t.velocities.shape == (4, 3) and t.ball.shape == (4,)
    np.testing.assert_allclose(s[:12], t.poses.ravel().astype(np.float32))
    t.poses[0, 0] = 99.0  # truth() returns a copy
    assert env.truth().poses[0, 0] != 99.0


def test_pickle_rebuilds_own_state():
    env = robocup_env.parallel_env(team_size=2, max_cycles=50)
    env.reset(seed=0)
    for blob in (pickle.dumps(env), cloudpickle.dumps(env)):
        clone = pickle.loads(blob)
        assert clone is not env and clone.world is not env.world
        assert clone.config == env.config
        obs, _ = clone.reset(seed=0)
        obs2, _ = robocup_env.parallel_env(team_size=2, max_cycles=50).reset(seed=0)
        assert all(np.array_equal(obs[a], obs2[a]) for a in obs)


def test_truncation_at_max_cycles_then_step_raises():
    env = robocup_env.parallel_env(team_size=1, max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, _ = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step({"blue_0": np.zeros(4), "red_0": np.zeros(4)})
