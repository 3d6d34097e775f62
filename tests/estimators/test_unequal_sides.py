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
def test_oracle_beliefs_are_the_truth(sides):
    """OracleBelief's beliefs, and truth_beliefs', are the truth: own pose, ball, teammates
    named in agent order, opponents in agent order, zero covariance and age."""
    from estimators.wrappers import truth_beliefs
    env = OracleBelief(robocup_env.parallel_env(team_size=sides))
    _walk(env, 5)
    truth = env.unwrapped.truth()
    agents = env.possible_agents
    pos = {b: truth.poses[j] for j, b in enumerate(agents)}
    for beliefs in ({a: env.belief(a) for a in agents}, truth_beliefs(truth, agents)):
        for i, a in enumerate(agents):
            team = a.split("_")[0]
            mates = [b for b in agents if b != a and b.startswith(team)]
            opps = [b for b in agents if not b.startswith(team)]
            got = beliefs[a]
            assert (got.agent, got.time, list(got.teammates), len(got.opponents)) == (a, truth.time, mates, len(opps))
            want = [(got.self_pose, truth.poses[i]), (got.ball, truth.ball),
                    *[(got.teammates[b], pos[b][:2]) for b in mates], *[(e, pos[b][:2]) for e, b in zip(got.opponents, opps)]]
            for e, mean in want:
                np.testing.assert_array_equal(e.mean, mean)
                np.testing.assert_array_equal(e.cov, np.zeros((len(mean), len(mean))))
                assert e.age == 0.0
    assert len(env.belief(agents[0]).opponents) == sides[1]
