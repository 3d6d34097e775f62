"""Belief wrappers on unequal sides (issue 8): one vector size for every robot, the
right teammates and opponents, and estimates that track the truth."""

import numpy as np
import pytest

import robocup_env
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief


def _walk(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    errs = []
    for _ in range(steps):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        truth = env.unwrapped.truth()
        errs.append([np.hypot(*(env.belief(a).self_pose.mean[:2] - truth.poses[i, :2]))
                     for i, a in enumerate(env.possible_agents)])
    return obs, np.array(errs)


def test_ekf_plays_a_2_v_1_match():
    env = EKFBelief(robocup_env.parallel_env(team_size=(2, 1), max_cycles=300))
    obs, errs = _walk(env, 300)
    assert not env.agents  # the match ran to its end
    size = env.layout.size
    assert size == 11 + 17 + 7 * (1 + 4)  # one teammate slot, larger team + 2 opponent slots
    assert all(o.shape == (size,) and np.isfinite(o).all() for o in obs.values())
    rmse = np.sqrt((errs ** 2).mean(axis=0))
    assert rmse.max() < 0.5, rmse  # every robot, the lone red one included, localises itself
    assert set(env.belief("red_0").teammates) == set()
    vec = obs["red_0"]
    mate = env.layout.index("mate0.present")
    assert not vec[mate:mate + 7].any()  # red_0 has no teammate: its teammate slot stays absent


@pytest.mark.parametrize("wrapper", [EKFBelief, FusedEKFBelief, CentralizedBelief, MeanFusionBelief, OracleBelief])
@pytest.mark.parametrize("sizes", [(2, 1), (1, 0)])
def test_every_wrapper_on_unequal_sides(wrapper, sizes):
    env = wrapper(robocup_env.parallel_env(team_size=sizes, max_cycles=40, sensor_mode="global_eye"))
    obs, errs = _walk(env, 40)
    assert {o.shape for o in obs.values()} == {(env.layout.size,)}
    assert all(env.observation_space(a).shape == (env.layout.size,) for a in env.possible_agents)
    assert np.isfinite(errs).all() and errs[-10:].mean() < 0.5
    if sizes == (2, 1):
        assert set(env.belief("blue_1").teammates) == {"blue_0"}
        assert set(env.belief("blue_0").teammates) == {"blue_1"}


@pytest.mark.parametrize("sides", [(2, 3), (1, 0), (4, 4)])
def test_oracle_arrays_give_the_truth_beliefs(sides):
    """OracleBelief's array snapshot reads back as truth_beliefs' dict: the same pose, ball,
    named teammates and opponents, in the same order, zero covariance and age."""
    from estimators.wrappers import truth_beliefs
    env = OracleBelief(robocup_env.parallel_env(team_size=sides))
    _walk(env, 5)
    want = truth_beliefs(env.unwrapped.truth(), env.possible_agents)
    for a in env.possible_agents:
        got, w = env.belief(a), want[a]
        assert (got.agent, got.time, list(got.teammates), len(got.opponents)) == (w.agent, w.time, list(w.teammates),
                                                                                   len(w.opponents))
        for e, f in [(got.self_pose, w.self_pose), (got.ball, w.ball), *zip(got.teammates.values(), w.teammates.values()),
                     *zip(got.opponents, w.opponents)]:
            np.testing.assert_array_equal(e.mean, f.mean)
            np.testing.assert_array_equal(e.cov, f.cov)
            assert e.age == f.age == 0.0
    assert len(env.belief(env.possible_agents[0]).opponents) == sides[1]
