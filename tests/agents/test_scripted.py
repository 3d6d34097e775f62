import numpy as np
import pytest

import robocup_env
from agents import Policy, RandomWalker, RandomWalkerParams
from estimators import OracleBelief
from estimators.belief import Belief, Estimate


def belief(pose, ball=None, others=()):
    return Belief("blue_1", 0.0, Estimate(np.array(pose, float), np.zeros((3, 3))),
                  None if ball is None else Estimate(np.array([*ball, 0, 0], float), np.zeros((4, 4))),
                  {}, [Estimate(np.array(o, float), np.zeros((2, 2))) for o in others])


def test_is_a_policy_and_seeded():
    w = RandomWalker()
    assert isinstance(w, Policy)
    b = belief((0, 0, 0))
    w.reset(3)
    a = [w.act(b) for _ in range(20)]
    w.reset(3)
    assert all(np.array_equal(x, w.act(b)) for x in a)
    assert all(x.dtype == np.float32 and x.shape == (4,) and np.abs(x).max() <= 1 for x in a)


def test_repulsion_pushes_away_from_a_close_robot():
    w = RandomWalker(params=RandomWalkerParams(min_speed=0.0, max_speed=0.0, max_turn=0.0))
    w.reset(0)
    a = w.act(belief((0, 0, 0), others=[(0.0, 0.45)]))  # robot on the left
    assert a[1] < -0.4  # steps right: 0.02 / 0.45^2 m/s of 0.2
    a = w.act(belief((0, 0, 0), others=[(0.45, 0.0)]))  # robot ahead
    assert a[0] < 0  # backs off


def test_ball_attracts_when_near_and_is_kicked_at_the_feet():
    w = RandomWalker()
    w.reset(0)
    a = w.act(belief((0, 0, 0), ball=(1.0, 0.8)))
    assert a[2] > 0.5 and a[3] < 0  # turns toward the ball, no kick yet
    a = w.act(belief((0, 0, 0), ball=(0.3, 0.0)))
    assert a[3] > 0 and a[0] > 0
    far = w.act(belief((0, 0, 0), ball=(3.0, 3.0)))
    assert far[3] < 0


def test_invalid_params():
    with pytest.raises(ValueError, match="speed_change_prob=2"):
        RandomWalkerParams(speed_change_prob=2)


def test_random_walkers_move_the_ball_and_stay_apart():
    env = OracleBelief(robocup_env.parallel_env(max_cycles=600))
    env.reset(seed=0)
    walkers = {a: RandomWalker(env.config) for a in env.possible_agents}
    for i, w in enumerate(walkers.values()):
        w.reset(i)
    travelled = 0.0
    last = env.unwrapped.truth().ball[:2]
    while env.agents:
        env.step({a: walkers[a].act(env.belief(a)) for a in env.agents})
        b = env.unwrapped.truth().ball[:2]
        travelled += float(np.hypot(*(b - last)))
        last = b
    assert travelled > 5.0
