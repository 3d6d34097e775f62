"""TeamBeliefs: one estimator per team, each team's beliefs exactly its estimator's."""

import functools
import pickle

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import robocup_env
from estimators import EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief, TeamBeliefs


def _raw(**kw):
    return robocup_env.parallel_env(team_size=2, max_cycles=kw.pop("max_cycles", 60), **kw)


def _actions(env, rng):
    return {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}


def test_each_team_gets_exactly_its_own_estimators_beliefs():
    """blue's beliefs equal a lone FusedEKFBelief's, red's a lone EKFBelief's, step by step."""
    team = TeamBeliefs(_raw(), {"blue": FusedEKFBelief, "red": EKFBelief})
    fused, ekf = FusedEKFBelief(_raw()), EKFBelief(_raw())
    outs = [w.reset(seed=3)[0] for w in (team, fused, ekf)]
    rng = np.random.default_rng(0)
    for _ in range(60):
        for a in team.possible_agents:
            alone = fused if a.startswith("blue") else ekf
            ref = (outs[1] if alone is fused else outs[2])[a]
            np.testing.assert_array_equal(outs[0][a], ref)
            mine, theirs = team.belief(a), alone.belief(a)
            np.testing.assert_array_equal(mine.self_pose.mean, theirs.self_pose.mean)
            assert (mine.ball is None) == (theirs.ball is None)
            assert mine.trust == theirs.trust
        if not team.agents:
            break
        act = _actions(team, rng)
        outs = [w.step(act)[0] for w in (team, fused, ekf)]
    assert set(team.belief("blue_1").trust) == {"blue_0"} and team.belief("red_1").trust == {}
    stats = team.comm_stats()
    assert set(stats) == {"blue"} and 0 < stats["blue"]["used"] <= stats["blue"]["budget"]
    assert stats["blue"]["sent"] == stats["blue"]["used"]


def test_a_raw_team_gets_the_raw_observations_and_no_belief():
    team = TeamBeliefs(_raw(), {"blue": OracleBelief, "red": None})
    raw = _raw()
    obs, _ = team.reset(seed=1)
    ref, _ = raw.reset(seed=1)
    np.testing.assert_array_equal(obs["red_0"], ref["red_0"])
    assert obs["blue_0"].shape == team.observation_space("blue_0").shape == (team.estimator("blue").layout.size,)
    assert team.observation_space("red_1") == raw.observation_space("red_1")
    assert team.estimator("red_1") is None
    np.testing.assert_allclose(team.belief("blue_1").self_pose.mean, team.unwrapped.truth().poses[1])
    with pytest.raises(ValueError, match=r"'red_0' plays on raw observations \(TeamBeliefs estimators\['red'\] is None\)"):
        team.belief("red_0")


def test_one_estimator_for_both_teams_runs_once():
    spec = functools.partial(FusedEKFBelief, assessment="none")
    team = TeamBeliefs(_raw(), {"blue": spec, "red": spec})
    assert team.estimator("blue") is team.estimator("red")
    team.reset(seed=0)
    assert set(team.comm_stats()) == {"blue", "red"}


def test_team_beliefs_pass_the_parallel_api_test_and_pickle():
    env = TeamBeliefs(_raw(max_cycles=30), {"blue": MeanFusionBelief, "red": EKFBelief})
    parallel_api_test(env, num_cycles=30)
    copy = pickle.loads(pickle.dumps(env))
    assert type(copy.estimator("blue")) is MeanFusionBelief and type(copy.estimator("red")) is EKFBelief


@pytest.mark.parametrize("estimators, error, message", [
    ({"blue": EKFBelief, "green": EKFBelief}, ValueError, r"unknown team 'green' \(teams: \['blue', 'red'\]\)"),
    ({"blue": EKFBelief}, ValueError, "names no estimator for team 'red'"),
    ({"blue": FusedEKFBelief, "red": functools.partial(FusedEKFBelief, assessment="chi2")}, ValueError,
     r"\['FusedEKFBelief', 'FusedEKFBelief'\] both use the team radio"),
    ({"blue": "ekf", "red": EKFBelief}, TypeError, r"estimators\['blue'\]='ekf' is not a belief-wrapper class"),
    ({"blue": lambda env: env, "red": EKFBelief}, TypeError, r"estimators\['blue'\] built RoboCupEnv, not a BeliefWrapper"),
])
def test_bad_estimators_are_refused_naming_team_and_value(estimators, error, message):
    with pytest.raises(error, match=message):
        TeamBeliefs(_raw(), estimators)


def test_team_beliefs_do_not_stack():
    with pytest.raises(TypeError, match="^EKFBelief cannot wrap TeamBeliefs"):
        EKFBelief(TeamBeliefs(_raw(), {"blue": EKFBelief, "red": EKFBelief}))
