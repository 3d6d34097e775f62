import pickle

import cloudpickle
import gymnasium
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env, check_reset_seed_determinism, check_step_determinism
from pettingzoo.test import max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import robocup_env
from robocup_env import CameraFrame, Detection
from robocup_env.spaces import CameraSlot, GlobalSlot


@pytest.mark.parametrize("frame", ["field", "team", "robot"])
def test_pettingzoo_parallel_api(frame):
    parallel_api_test(robocup_env.parallel_env(max_cycles=120, observation_frame=frame), num_cycles=200)


@pytest.mark.parametrize("frame", ["field", "team"])
def test_pettingzoo_parallel_api_global_eye_spl2012(frame):
    parallel_api_test(robocup_env.parallel_env(sensor_mode="global_eye", field="spl2012", observation_frame=frame),
                      num_cycles=100)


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


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_named_slot_columns_hold_the_decoded_detections(mode):
    """``CameraSlot`` / ``GlobalSlot`` name the columns the layout writes and decodes."""
    env = robocup_env.parallel_env(sensor_mode=mode)
    obs, infos = env.reset(seed=5)
    for _ in range(3):
        obs, _, _, _, infos = env.step({a: np.array([0.5, 0.0, 0.3, 0.0], np.float32) for a in env.agents})
    lay = env.layout
    a = max(env.agents, key=lambda a: len(infos[a]["camera"].detections))
    assert lay.slot_fields == tuple(c.name.lower() for c in (CameraSlot if mode == "camera" else GlobalSlot))
    dets = infos[a]["camera"].detections
    if mode == "camera":
        C = CameraSlot
        rows = [r for kind in ("ball", "robot", "landmark") for r in lay.slots(obs[a], kind) if r[C.SEEN] > 0.5]
        assert len(rows) == len(dets) > 3
        for r, d in zip(rows, dets):
            assert (r[C.RANGE], r[C.BEARING]) == (np.float32(d.range), np.float32(d.bearing))
            assert (r[C.VAR_RANGE], r[C.VAR_BEARING]) == (np.float32(d.cov[0, 0]), np.float32(d.cov[1, 1]))
            if d.kind == "landmark":
                assert r[C.IDENT] == d.landmark_id + 1 and r[C.TYPE] > 0
    else:
        G = GlobalSlot
        robots = lay.slots(obs[a], "robot")
        seen = [d for d in dets if d.kind == "robot"]
        assert len(seen) == int((robots[:, G.SEEN] > 0.5).sum()) > 3
        for d in seen:
            j = env.possible_agents.index(d.agent)  # field frame: slot j holds agent j
            r = robots[j]
            assert r[G.IDENT] == j + 1
            np.testing.assert_array_equal(r[G.X:G.THETA + 1], d.position.astype(np.float32))
            assert r[G.VAR_THETA] == np.float32(d.cov[2, 2])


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


# ---------------------------------------------------------------- value equality and ecosystem checkers
def _field_detection(**changes):
    d = Detection("robot", float("nan"), float("nan"), np.diag([0.01, 0.01, 0.02]), team="red", agent="red_1",
                  frame="field", position=np.array([1.0, -2.0, 0.5]))
    return d._replace(**changes)


def test_detections_compare_by_value_with_nan_equal_to_nan():
    a, b = _field_detection(), _field_detection()
    assert a == b and not (a != b)
    assert a == _field_detection(position=np.array([1.0, -2.0, 0.5], dtype=np.float32))  # values, not dtypes
    for change in ({"position": np.array([1.0, -2.0, 0.51])}, {"cov": np.diag([0.01, 0.01, 0.03])},
                   {"team": None}, {"agent": "red_2"}, {"range": 1.0}, {"frame": "robot"}, {"landmark_id": 3},
                   {"position": np.array([1.0, -2.0])}):
        assert a != _field_detection(**change) and not (a == _field_detection(**change)), change
    robot = Detection("landmark", 2.5, -0.3, np.diag([0.04, 0.001]), landmark_id=4, landmark_type="L")
    assert robot == robot._replace(cov=np.diag([0.04, 0.001])) and robot != robot._replace(landmark_id=5)
    assert a != ("robot",) and a != "robot"
    with pytest.raises(TypeError, match="unhashable"):
        hash(a)


def test_camera_frames_compare_by_value():
    odo = np.array([0.01, 0.0, 0.02])
    dets = (_field_detection(),)
    frame = CameraFrame("blue_0", 0.5, odo, 0.1, dets)
    assert frame == CameraFrame("blue_0", 0.5, odo.copy(), 0.1, build=lambda: (_field_detection(),))
    assert frame == pickle.loads(pickle.dumps(frame))
    calls = []
    deferred = CameraFrame.deferred("blue_0", 0.5, odo, 0.1, lambda: calls.append(1) or dets)  # the env's constructor
    assert not calls and deferred == frame and calls == [1] and deferred.detections is dets and calls == [1]
    assert (deferred.agent, deferred.time, deferred.head_yaw, deferred.odometry is odo) == ("blue_0", 0.5, 0.1, True)
    for other in (CameraFrame("blue_1", 0.5, odo, 0.1, dets), CameraFrame("blue_0", 0.6, odo, 0.1, dets),
                  CameraFrame("blue_0", 0.5, odo + 1e-9, 0.1, dets), CameraFrame("blue_0", 0.5, odo, 0.2, dets),
                  CameraFrame("blue_0", 0.5, odo, 0.1, ()),
                  CameraFrame("blue_0", 0.5, odo, 0.1, (_field_detection(agent="red_0"),))):
        assert frame != other and not (frame == other)
    with pytest.raises(TypeError, match="unhashable"):
        hash(frame)


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_same_seed_gives_equal_camera_frames_different_seed_does_not(mode):
    frames = [robocup_env.parallel_env(team_size=2, sensor_mode=mode).reset(seed=s)[1] for s in (5, 5, 6)]
    assert sum(len(frames[0][a]["camera"].detections) for a in frames[0]) > 0
    assert all(frames[0][a]["camera"] == frames[1][a]["camera"] for a in frames[0])
    assert any(frames[0][a]["camera"] != frames[2][a]["camera"] for a in frames[0])


@pytest.mark.parametrize("frame", ["field", "team", "robot"])
@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_pettingzoo_parallel_seed_test(mode, frame):
    parallel_seed_test(lambda: robocup_env.parallel_env(max_cycles=60, sensor_mode=mode, observation_frame=frame),
                       num_cycles=60)


def test_pettingzoo_seed_test_on_the_aec_form():
    seed_test(lambda: robocup_env.env(max_cycles=60), num_cycles=60)


@pytest.mark.parametrize("frame", ["field", "robot"])
@pytest.mark.parametrize("wrapper", ["EKFBelief", "FusedEKFBelief", "CentralizedBelief", "MeanFusionBelief", "OracleBelief"])
def test_pettingzoo_parallel_seed_test_on_belief_wrappers(wrapper, frame):
    import estimators
    cls = getattr(estimators, wrapper)
    parallel_seed_test(lambda: cls(robocup_env.parallel_env(max_cycles=40, observation_frame=frame)), num_cycles=40)


class _OneRobot(gymnasium.Env):
    """blue_0 of a 1 v 1 match as a gymnasium Env (red_0 stands still): a harness for gymnasium's checkers.

    Its spec declares it deterministic, so ``check_env`` also checks that ``reset()`` after
    ``reset(seed=123)`` repeats.
    """

    metadata = {"render_modes": []}

    def __init__(self, frame: str = "field") -> None:
        self.match = robocup_env.parallel_env(team_size=1, max_cycles=50, observation_frame=frame)
        self.observation_space = self.match.observation_space("blue_0")
        self.action_space = self.match.action_space("blue_0")
        self.spec = EnvSpec("RoboCupOneRobot-v0", nondeterministic=False)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, infos = self.match.reset(seed=seed, options=options)
        return obs["blue_0"], infos["blue_0"]

    def step(self, action):
        obs, rew, term, trunc, infos = self.match.step({"blue_0": action, "red_0": np.zeros(4, np.float32)})
        return obs["blue_0"], float(rew["blue_0"]), term["blue_0"], trunc["blue_0"], infos["blue_0"]


@pytest.mark.parametrize("frame", ["field", "team", "robot"])
def test_gymnasium_determinism_checks_on_a_single_robot_view(frame):
    env = _OneRobot(frame)
    check_reset_seed_determinism(env)
    check_step_determinism(env)
    check_env(env, skip_render_check=True, skip_close_check=True)
