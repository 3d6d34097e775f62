"""Belief wrappers refuse what they cannot wrap, saying what was passed."""

import numpy as np
import pytest
from pettingzoo.utils.wrappers import BaseParallelWrapper

import robocup_env
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief

WRAPPERS = [EKFBelief, FusedEKFBelief, CentralizedBelief, MeanFusionBelief, OracleBelief]


def _raw():
    return robocup_env.parallel_env(team_size=2, max_cycles=20)


def test_ekf_over_oracle_is_refused_naming_both_classes():
    with pytest.raises(TypeError) as err:
        EKFBelief(OracleBelief(_raw()))
    assert str(err.value) == ("EKFBelief cannot wrap OracleBelief: it already holds the belief wrapper OracleBelief, "
                              "whose observations are belief vectors, not camera frames; belief wrappers do not stack, "
                              "wrap robocup_env.parallel_env() directly")


@pytest.mark.parametrize("outer", WRAPPERS)
@pytest.mark.parametrize("inner", WRAPPERS)
def test_no_belief_wrapper_stacks_on_another(outer, inner):
    with pytest.raises(TypeError, match=f"^{outer.__name__} cannot wrap {inner.__name__}: it already holds "
                                        f"the belief wrapper {inner.__name__},"):
        outer(inner(_raw()))


def test_a_belief_wrapper_deeper_in_the_chain_is_found():
    with pytest.raises(TypeError, match="^FusedEKFBelief cannot wrap BaseParallelWrapper: it already holds the belief "
                                        "wrapper MeanFusionBelief,"):
        FusedEKFBelief(BaseParallelWrapper(BaseParallelWrapper(MeanFusionBelief(_raw()))))


def test_the_aec_form_is_refused():
    with pytest.raises(TypeError, match=r"^OracleBelief wraps a robocup_env parallel env \(robocup_env.parallel_env\(\)\), "
                                        r"got OrderEnforcingWrapper, the AEC form \(robocup_env.env\(\)\)"):
        OracleBelief(robocup_env.env(team_size=2))


@pytest.mark.parametrize("thing, got", [(object(), "object"), (None, "NoneType"), ("robocup", "str")])
def test_non_envs_are_refused_naming_their_type(thing, got):
    with pytest.raises(TypeError, match=rf"^EKFBelief wraps a robocup_env parallel env \(robocup_env.parallel_env\(\)\), got {got}$"):
        EKFBelief(thing)


def test_another_env_under_a_plain_wrapper_names_both():
    from benchmarks.throughput import simple_tag
    with pytest.raises(TypeError, match=r"got raw_env \(passed BaseParallelWrapper\)$"):
        MeanFusionBelief(BaseParallelWrapper(simple_tag().parallel_env()))


def test_a_plain_wrapper_around_the_raw_env_is_accepted():
    wrapped = OracleBelief(BaseParallelWrapper(_raw()))
    obs, _ = wrapped.reset(seed=0)
    truth = wrapped.unwrapped.truth()
    assert set(obs) == set(wrapped.possible_agents)
    assert all(v.shape == (wrapped.layout.size,) for v in obs.values())
    np.testing.assert_allclose(wrapped.belief("blue_1").self_pose.mean, truth.poses[1])
