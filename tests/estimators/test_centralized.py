"""CentralizedBelief: API and pickling, one filter per team, teammates as they know
themselves, and a ball available far more often than a lone robot's EKF."""

import pickle

import cloudpickle
import numpy as np
import pytest

import robocup_env
from benchmarks.metrics import ErrorAccumulator
from benchmarks.yardsticks import truth_driven_steps
from estimators import CentralizedBelief, EKFBelief

STILL = np.zeros(4, np.float32)



def test_pickles_by_constructor_arguments():
    kw = {"opponent_slots": 3, "overlay_agent": "red_1", "trust_reset_poses": False}
    env = CentralizedBelief(robocup_env.parallel_env(team_size=2, max_cycles=80), **kw)
    env.reset(seed=4)
    for _ in range(10):
        env.step({a: STILL for a in env.agents})
    for blob in (pickle.dumps(env), cloudpickle.dumps(env)):
        clone = pickle.loads(blob)
        assert type(clone) is CentralizedBelief and clone._ctor_kwargs == kw
        assert clone.layout.opponent_slots == 3 and clone.overlay_agent == "red_1" and clone.trust_reset_poses is False
        assert clone.config.team_size == 2 and clone.config.max_cycles == 80
        assert clone.env.unwrapped is not env.env.unwrapped and not clone.beliefs  # fresh, un-reset
        fresh = CentralizedBelief(robocup_env.parallel_env(team_size=2, max_cycles=80), **kw)
        a, _ = clone.reset(seed=9)
        b, _ = fresh.reset(seed=9)
        for _ in range(10):
            a, *_ = clone.step({k: STILL for k in clone.agents})
            b, *_ = fresh.step({k: STILL for k in fresh.agents})
        assert all(np.array_equal(a[k], b[k]) for k in a) and len(a[clone.agents[0]]) == clone.layout.size


def test_belief_of_an_unknown_agent_raises():
    env = CentralizedBelief(robocup_env.parallel_env(team_size=2))
    with pytest.raises(RuntimeError, match=r"belief\(\) called before reset\(\)"):
        env.belief("blue_0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"unknown agent 'red_5'; expected one of \['blue_0', 'blue_1', 'red_0', 'red_1'\]"):
        env.belief("red_5")


def test_opponents_tracked_with_full_identity():
    env = CentralizedBelief(robocup_env.parallel_env(team_size=2, robot_identity="full", ghost_robot_rate=0.0))
    poses = {"blue_0": (0.0, 0.0, 0.0), "blue_1": (-2.0, 0.4, np.pi), "red_0": (2.0, -0.5, np.pi), "red_1": (1.5, 0.5, 0.0)}
    env.reset(seed=0, options={"poses": poses, "ball": (-2, -2)})
    seen_by_blue_1 = 0
    for _ in range(10):
        *_, infos = env.step({a: STILL for a in env.agents})
        seen_by_blue_1 += len(infos["blue_1"]["camera"].of_kind("robot"))
    assert seen_by_blue_1 == 0  # blue_1 faces away: it has the red robots from blue_0's camera only
    for a in ("blue_0", "blue_1"):
        opp = np.array([e.mean for e in env.belief(a).opponents])
        assert opp.shape == (2, 2)
        for truth in ((2.0, -0.5), (1.5, 0.5)):
            assert np.hypot(*(opp - truth).T).min() < 0.3, (a, opp)


def _run(wrapper, seed, steps=300, check=None):
    """Ball availability (estimate within 0.5 m of the truth, share of robot-steps) of one
    seed of the estimation benchmark's random walkers (4 v 4); ``check(env)`` after each step."""
    base = robocup_env.parallel_env(max_cycles=steps)
    env = wrapper(base)
    acc = ErrorAccumulator()
    n = 0
    for _ in truth_driven_steps(env, seed, steps):
        acc.add(base.truth(), env.beliefs, env.possible_agents)
        if check is not None:
            check(env)
        n += 1
    assert n == steps
    return acc.summary()["ball_availability"]


def _check_team_picture(env):
    """Teammates exactly as each knows itself; one ball per team."""
    for a in env.possible_agents:
        b = env.belief(a)
        assert set(b.teammates) == set(env.layout.teammates_of(a))
        for m, e in b.teammates.items():
            own = env.belief(m).self_pose
            assert np.array_equal(e.mean, own.mean[:2]) and np.array_equal(e.cov, own.cov[:2, :2]) and e.age == own.age
        first = env.belief(a.split("_")[0] + "_0")  # every robot of a team holds the team's one ball
        assert (b.ball is None) == (first.ball is None)
        if b.ball is not None:
            assert np.array_equal(b.ball.mean, first.ball.mean) and np.array_equal(b.ball.cov, first.ball.cov)


def test_team_filter_has_the_ball_far_more_often_than_each_robot_alone():
    central = [_run(CentralizedBelief, seed, check=_check_team_picture) for seed in range(3)]
    ekf = [_run(EKFBelief, seed) for seed in range(3)]
    # measured: centralized 0.55, 0.41, 0.33; per-robot EKF 0.17, 0.16, 0.10
    for c, e in zip(central, ekf):
        assert c >= e + 0.15, (central, ekf)
    assert np.mean(central) >= 2.5 * np.mean(ekf), (central, ekf)


def test_team_track_seen_by_one_robot_is_confirmed_once_per_frame():
    """A team bank fed by four cameras in turn moves its confirmation window once per frame:
    an opponent only one robot sees is confirmed after confirm_hits frames (fed every call
    it was never confirmed: one hit in four calls)."""
    from estimators.tracks import TrackBank, TrackerParams

    params = TrackerParams()
    tb = TrackBank(2, 8, np.array([1, -1]), params, n_agents=8)
    S = 3
    confirmed_at = None
    for frame in range(10):
        tb.predict(0.1)
        for k in range(4):
            seen = np.zeros((2, S), bool)
            pts = np.zeros((2, S, 2))
            if k == 1:
                seen[0, 0], pts[0, 0] = True, (1.0, 1.0)
            tb.update(seen, pts, np.tile(0.01 * np.eye(2), (2, S, 1, 1)), np.where(seen, -1, 0), np.full((2, S), -1),
                      np.zeros((2, 8), bool), frame_end=k == 3)
        if confirmed_at is None and tb.confirmed[0].any():
            confirmed_at = frame
    assert confirmed_at == params.confirm_hits - 1
    assert tb.alive[0].sum() == 1 and tb.confirmed[1].sum() == 0
