"""Seeded streams: seeded resets repeat bit for bit; unseeded resets continue the last seed."""

import hashlib

import numpy as np
import pytest

import robocup_env

#: sha256 of two seeded 50-step episodes (seeds 7 and 11) of ``_trajectory_hash``, recorded on
#: the code before ``reset(seed=None)`` continued seeded streams and before the pymunk buffers
#: were reused: a seeded reset (and the physics) must keep giving exactly these trajectories.
#: Bit-exact hashes depend on the platform and on numpy/pymunk versions (recorded on
#: x86_64, numpy and pymunk 7.4.0 as installed in /work/venv).
RECORDED = {
    "camera_4v4": "36a513d7fa4a78dadeb030933ef62d43909096c9b249f56c93d35ab429773251",
    "global_eye_2v2": "70e5e35e83a6c559f3524d8de9d32edab6c24126806fc1e8474e09ae1ddcf6be",
}


def _trajectory_hash(seeds=(7, 11), steps=50, **overrides) -> str:
    """sha256 over every step's float32 observations (possible_agents order) and the true
    poses and ball, for episodes of one env reset with each seed in turn under random
    actions (kicks included) from a fixed generator."""
    env = robocup_env.parallel_env(**overrides)
    h = hashlib.sha256()
    for seed in seeds:
        rng = np.random.default_rng(123)
        obs, _ = env.reset(seed=seed)
        for t in range(steps + 1):
            for a in env.possible_agents:
                h.update(obs[a].tobytes())
            truth = env.truth()
            h.update(truth.poses.tobytes())
            h.update(truth.ball.tobytes())
            if t == steps:
                break
            obs, *_ = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
    return h.hexdigest()


@pytest.mark.parametrize("name, overrides", [("camera_4v4", {}), ("global_eye_2v2", {"sensor_mode": "global_eye", "team_size": 2})])
def test_seeded_trajectories_are_bit_identical_to_the_recorded_ones(name, overrides):
    assert _trajectory_hash(**overrides) == RECORDED[name]


def _episodes(env, seeds, steps=10):
    """Observations of consecutive episodes, reset with each of ``seeds`` (None: unseeded)."""
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for _ in range(steps):
            obs, *_ = env.step({a: np.full(4, 0.5, np.float32) for a in env.agents})
            trace.append(obs)
        out.append(np.array([[o[a] for a in env.possible_agents] for o in trace]))
    return out


def test_unseeded_reset_continues_the_last_seeded_stream():
    a = _episodes(robocup_env.parallel_env(team_size=2), [0, None, None])
    b = _episodes(robocup_env.parallel_env(team_size=2), [0, None, None])
    for ea, eb in zip(a, b):
        assert np.array_equal(ea, eb)  # two envs seeded alike stay alike across unseeded resets
    assert not np.array_equal(a[1][0], a[0][0])  # a fresh episode, not the first one again
    assert not np.array_equal(a[2][0], a[1][0])  # and the stream moves on
    # a seeded reset restarts the stream whatever came before
    c = _episodes(robocup_env.parallel_env(team_size=2), [3, None, 0, None])
    assert np.array_equal(c[2], a[0]) and np.array_equal(c[3], a[1])


def test_unseeded_reset_of_a_never_seeded_env_draws_entropy():
    a = _episodes(robocup_env.parallel_env(team_size=2), [None], steps=3)[0]
    b = _episodes(robocup_env.parallel_env(team_size=2), [None], steps=3)[0]
    assert not np.array_equal(a, b)
