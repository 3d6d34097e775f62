import numpy as np
import pytest

import robocup_env


@pytest.fixture
def env():
    e = robocup_env.parallel_env(team_size=2)
    e.reset(seed=0)
    return e


def acts(env, **changes):
    a = {k: np.zeros(4, np.float32) for k in env.agents}
    a.update(changes)
    return a


@pytest.mark.parametrize("bad, exc, message", [
    ({"blue_1": np.array([np.nan, 0, 0, 0])}, ValueError, "action of 'blue_1' is not finite"),
    ({"red_0": np.array([0, np.inf, 0, 0])}, ValueError, "action of 'red_0' is not finite"),
    ({"blue_0": np.zeros(3)}, ValueError, "action of 'blue_0' has shape (3,)"),
    ({"red_1": np.zeros((2, 4))}, ValueError, "action of 'red_1' has shape (2, 4)"),
    ({"blue_0": "fast"}, TypeError, "action of 'blue_0' is not numeric"),
    ({"green_7": np.zeros(4)}, ValueError, "unknown or inactive agent(s) ['green_7']"),
])
def test_bad_actions(env, bad, exc, message):
    with pytest.raises(exc) as err:
        env.step(acts(env, **bad))
    assert message in str(err.value)


def test_missing_agent(env):
    a = acts(env)
    del a["red_1"]
    with pytest.raises(ValueError, match=r"actions missing for agent\(s\) \['red_1'\]"):
        env.step(a)


def test_actions_not_a_dict(env):
    with pytest.raises(TypeError, match="actions must be a dict"):
        env.step([np.zeros(4)] * 4)


def test_out_of_range_actions_are_clipped(env):
    other = robocup_env.parallel_env(team_size=2)
    other.reset(seed=0)
    env.step(acts(env, blue_0=np.array([5.0, 0, 0, 0], np.float32)))
    other.step(acts(other, blue_0=np.array([1.0, 0, 0, 0], np.float32)))
    np.testing.assert_array_equal(env.truth().poses, other.truth().poses)


def test_step_before_reset():
    with pytest.raises(RuntimeError, match="reset"):
        robocup_env.parallel_env().step({})


def test_unknown_agent_spaces():
    e = robocup_env.parallel_env()
    with pytest.raises(ValueError, match="unknown agent 'blue_9'"):
        e.observation_space("blue_9")
    with pytest.raises(ValueError, match="unknown agent 'ref'"):
        e.action_space("ref")


@pytest.mark.parametrize("options, message", [
    ({"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (0.1, 0.0, 0.0)}, "ball": (2, 2)},
     "place 'blue_0' and 'red_0' 0.100 m apart"),
    ({"poses": {"blue_1": (9.0, 0.0, 0.0)}}, "reset pose of 'blue_1' at (9.000, 0.000) is off the carpet"),
    ({"poses": {"blue_1": (0.0, 0.0)}}, "reset pose of 'blue_1' must be 3 finite numbers"),
    ({"poses": {"blue_1": (np.nan, 0.0, 0.0)}}, "reset pose of 'blue_1' must be 3 finite numbers"),
    ({"poses": {"yellow_0": (1.0, 1.0, 0.0)}}, "unknown agent 'yellow_0'"),
    ({"ball": (1.0,)}, "reset option 'ball' must be (x, y) or (x, y, vx, vy)"),
    ({"ball": (20.0, 0.0)}, "reset ball at (20.000, 0.000) is off the carpet"),
    ({"poses": {"blue_0": (1.0, 1.0, 0.0)}, "ball": (1.1, 1.0)}, "overlaps 'blue_0'"),
])
def test_bad_reset_options(options, message):
    e = robocup_env.parallel_env(team_size=2)
    with pytest.raises(ValueError) as err:
        e.reset(seed=0, options=options)
    assert message in str(err.value)


def test_reset_places_objects_exactly():
    e = robocup_env.parallel_env(team_size=2)
    e.reset(seed=0, options={"poses": {"red_1": (1.25, -0.5, 4.0)}, "ball": (0.5, 0.25, 0.1, -0.2)})
    t = e.truth()
    np.testing.assert_allclose(t.poses[3], (1.25, -0.5, 4.0 - 2 * np.pi))
    np.testing.assert_allclose(t.ball, (0.5, 0.25, 0.1, -0.2))
    formation, _ = e.referee.kickoff("blue")
    np.testing.assert_allclose(t.poses[:3], formation[:3])  # unplaced robots get the formation


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode='vr'"):
        robocup_env.parallel_env(render_mode="vr")
