"""Beliefs handed out are snapshots of their step, and the wrapper passes the step's
actions to its estimators (issue 7's preparation of the estimator for fusion)."""

import numpy as np
import pytest
from helpers import NO_MOTION_NOISE, zero_actions

import robocup_env
from estimators import EKFBelief, MeanFusionBelief, OracleBelief


def _copy(b):
    return (b.time, b.self_pose.mean.copy(), b.self_pose.cov.copy(), None if b.ball is None else b.ball.mean.copy(),
            {k: e.mean.copy() for k, e in b.teammates.items()}, [e.mean.copy() for e in b.opponents])


@pytest.mark.parametrize("wrapper", [EKFBelief, MeanFusionBelief, OracleBelief])
def test_beliefs_held_from_an_earlier_step_keep_their_values(wrapper):
    env = wrapper(robocup_env.parallel_env(max_cycles=100))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
    held = env.beliefs
    # read half of them now, half only after 20 more steps
    early = {a: _copy(held[a]) for a in env.possible_agents[:4]}
    later_agents = env.possible_agents[4:]
    step_time = held[env.possible_agents[0]].time
    expected_late = {a: _copy(env.belief(a)) for a in later_agents}
    for _ in range(20):
        env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
    assert len(held) == 8 and all(a in held for a in env.possible_agents) and "nobody" not in held
    assert sorted(held) == sorted(env.possible_agents)
    for a, ref in {**early, **expected_late}.items():
        now = _copy(held[a])
        assert now[0] == pytest.approx(step_time) == ref[0]
        np.testing.assert_array_equal(now[1], ref[1])
        np.testing.assert_array_equal(now[2], ref[2])
        assert (now[3] is None) == (ref[3] is None)
        if ref[3] is not None:
            np.testing.assert_array_equal(now[3], ref[3])
        assert now[4].keys() == ref[4].keys()
        assert len(now[5]) == len(ref[5])
    # and the current beliefs moved on
    assert env.belief("blue_1").time == pytest.approx(step_time + 2.0)


def test_held_belief_arrays_are_read_only():
    env = EKFBelief(robocup_env.parallel_env(max_cycles=20))
    env.reset(seed=0)
    b = env.belief("blue_0")
    with pytest.raises(ValueError):
        b.self_pose.mean[0] = 99.0
    with pytest.raises(ValueError):
        env.picture.ball_mean[0, 0] = 99.0


def test_own_kick_reaches_the_ball_estimate_through_the_step_actions():
    """The step's actions are handed to the estimators: blue_1's own kick (the ball at its
    feet) gives its ball estimate the kick velocity at once; a robot that did not kick
    keeps a ball at rest."""
    overrides = {**NO_MOTION_NOISE, "camera.ghost_ball_rate": 0.0, "camera.detection_prob_far": 1.0,
                 "camera.detection_prob_near": 1.0}
    env = EKFBelief(robocup_env.parallel_env(max_cycles=50, **overrides))
    # the ball on the centre spot at kick-off: every robot knows it lies there at rest
    env.reset(seed=1, options={"poses": {"blue_1": (-0.3, 0.0, 0.0), "blue_3": (-2.0, 1.5, 0.0)}})
    before = env.belief("blue_1").ball
    assert before is not None and np.hypot(*before.mean[2:]) < 0.05
    act = zero_actions(env)
    act["blue_1"] = np.array([0, 0, 0, 1.0], dtype=np.float32)
    env.step(act)
    after = env.belief("blue_1").ball
    # kick_speed 3 m/s along +x, then one step of friction and the camera update
    assert after.mean[2] > 1.5 and abs(after.mean[3]) < 0.3
    assert after.cov[2, 2] > before.cov[2, 2]
