"""Observation frames of the raw env and the finite bounds of its observation space."""

import math

import numpy as np
import pytest
from helpers import EXACT_CAMERA, EXACT_GLOBAL_EYE, SCENE, mirrored

import robocup_env
from robocup_env.geometry import wrap_angle
from robocup_env.spaces import mirrored_landmarks


def _first_obs(scene, **overrides):
    env = robocup_env.parallel_env(team_size=3, **overrides)
    obs, infos = env.reset(seed=0, options=scene)
    return env, obs, infos


@pytest.mark.parametrize("frame", ["team", "robot"])
@pytest.mark.parametrize("mode, extra", [("global_eye", EXACT_GLOBAL_EYE),
                                         ("camera", {**EXACT_CAMERA, "camera.robot_identity": "full"})])
def test_a_red_robots_observation_equals_the_mirrored_blue_robots(frame, mode, extra):
    _, obs, _ = _first_obs(SCENE, sensor_mode=mode, observation_frame=frame, **extra)
    _, mob, _ = _first_obs(mirrored(SCENE), sensor_mode=mode, observation_frame=frame, **extra)
    for k in range(3):
        np.testing.assert_allclose(obs[f"red_{k}"], mob[f"blue_{k}"], atol=2e-6, err_msg=f"red_{k}")
        np.testing.assert_allclose(obs[f"blue_{k}"], mob[f"red_{k}"], atol=2e-6, err_msg=f"blue_{k}")
    # in the field frame the two differ (positions negated, other landmark ids)
    _, fob, _ = _first_obs(SCENE, sensor_mode=mode, **extra)
    _, fmob, _ = _first_obs(mirrored(SCENE), sensor_mode=mode, **extra)
    assert not np.allclose(fob["red_0"], fmob["blue_0"], atol=1e-3)


def test_red_sees_the_landmark_ids_of_the_rotated_field_and_its_own_team_first():
    env, obs, infos = _first_obs(SCENE, observation_frame="team", **EXACT_CAMERA, **{"camera.robot_identity": "full"})
    lay = env.unwrapped.layout
    mirror = mirrored_landmarks(env.unwrapped.field)
    assert sorted(mirror) == list(range(env.unwrapped.field.n_landmarks)) and (mirror[mirror] == np.arange(len(mirror))).all()
    assert mirror[:4].tolist() == [3, 2, 1, 0]  # red goal's posts <-> blue goal's posts
    red, blue = lay.slots(obs["red_0"], "landmark"), lay.slots(obs["blue_0"], "landmark")
    seen_ids = {d.landmark_id for d in infos["red_0"]["camera"].detections if d.kind == "landmark"}
    assert sorted(np.rint(red[red[:, 0] > 0.5, 6]).astype(int) - 1) == sorted(mirror[list(seen_ids)])
    field_ids = {d.landmark_id for d in infos["blue_0"]["camera"].detections if d.kind == "landmark"}
    assert sorted(np.rint(blue[blue[:, 0] > 0.5, 6]).astype(int) - 1) == sorted(field_ids)  # blue: unchanged
    robots = lay.slots(obs["red_0"], "robot")
    seen = {d.agent for d in infos["red_0"]["camera"].detections if d.kind == "robot"}
    order = ["red_0", "red_1", "red_2", "blue_0", "blue_1", "blue_2"]  # red lists its own team first
    assert sorted(order[int(i) - 1] for i in robots[robots[:, 0] > 0.5, 6]) == sorted(seen)


@pytest.mark.parametrize("frame, sizes", [("field", 2), ("team", 2), ("robot", 2), ("team", (3, 1))])
@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_decode_returns_the_field_frame_camera_frame_in_every_frame(frame, sizes, mode):
    env = robocup_env.parallel_env(team_size=sizes, sensor_mode=mode, observation_frame=frame, robot_identity="full")
    obs, infos = env.reset(seed=4)
    for _ in range(3):
        obs, *_, infos = env.step({a: np.full(4, 0.4, np.float32) for a in env.agents})
    for a in env.agents:
        got, want = env.unwrapped.layout.decode(obs[a], a), infos[a]["camera"]
        assert [(d.kind, d.team, d.landmark_id, d.agent) for d in got.detections] == \
               [(d.kind, d.team, d.landmark_id, d.agent) for d in want.detections]
        for g, w in zip(got.detections, want.detections):
            np.testing.assert_allclose(g.cov, w.cov, rtol=1e-6)
            if mode == "global_eye":
                np.testing.assert_allclose(g.position[:2], w.position[:2], atol=1e-5)
                if g.position.size == 3:
                    assert abs(wrap_angle(g.position[2] - w.position[2])) < 1e-5


def test_the_global_eye_team_frame_rotates_red_positions_and_lists_its_own_team_first():
    env, obs, infos = _first_obs(SCENE, sensor_mode="global_eye", observation_frame="team", **EXACT_GLOBAL_EYE)
    lay = env.unwrapped.layout
    slots = lay.slots(obs["red_1"], "robot")
    # slot 0 is red_0, rotated by pi; slot 3 is blue_0
    np.testing.assert_allclose(slots[0, 1:4], [-3.8, 0.23, wrap_angle(2.9 + math.pi)], atol=1e-6)
    np.testing.assert_allclose(slots[3, 1:4], [3.9, -0.31, wrap_angle(0.2 + math.pi)], atol=1e-6)
    assert slots[:, 7].tolist() == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(lay.slots(obs["red_1"], "ball")[0, 1:3], [-0.35, -0.42], atol=1e-6)
    np.testing.assert_allclose(lay.slots(obs["blue_1"], "robot")[0, 1:4], [-3.9, 0.31, 0.2], atol=1e-6)  # blue: as is


def test_an_unknown_frame_is_refused_naming_the_field():
    with pytest.raises(ValueError, match=r"invalid config: observation_frame='ego' \(must be 'field', 'team' or 'robot'\)"):
        robocup_env.parallel_env(observation_frame="ego")


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_every_bound_is_finite_and_documented_values_hold(mode):
    env = robocup_env.parallel_env(sensor_mode=mode)
    sp, fc = env.observation_space("blue_0"), env.config.field
    assert np.isfinite(sp.low).all() and np.isfinite(sp.high).all() and (sp.high > sp.low).all()
    assert sp.high[0] == pytest.approx(600.0)  # time: max_cycles * dt
    assert sp.high[4] == pytest.approx(math.radians(119.5)) == -sp.low[4]  # head yaw: camera.max_head_yaw
    lay = env.unwrapped.layout
    slot_high = sp.high[5:13]
    if mode == "camera":
        diagonal = 2 * math.hypot(fc.carpet_half_length, fc.carpet_half_width)
        assert slot_high[1] == pytest.approx(diagonal) and lay.max_range == pytest.approx(12.764, abs=1e-3)
        assert slot_high[4] == pytest.approx(0.06 ** 2)
    else:
        assert slot_high[1:3] == pytest.approx([5.2, 3.7]) and slot_high[4] == pytest.approx(0.05 ** 2)
    env.unwrapped.max_cycles = 50  # PettingZoo's tests set it: the time bound follows, in place
    assert env.observation_space("blue_0") is sp and sp.high[0] == pytest.approx(5.0)


def test_a_range_past_the_bound_is_reported_on_it_with_the_variance_of_the_bound():
    # a camera noise this large sends ranges far beyond the carpet's diagonal
    env = robocup_env.parallel_env(team_size=2, radial_angle_sigma=0.09)
    sp, lay = env.observation_space("blue_0"), env.unwrapped.layout
    clipped = 0
    obs, infos = env.reset(seed=0)
    for _ in range(30):
        for a in env.agents:
            assert sp.contains(obs[a])
            s = lay.slots(obs[a], "landmark")
            at = s[:, 0] > 0.5
            on = at & (s[:, 1] == np.float32(lay.max_range))
            clipped += on.sum()
            assert (s[on, 3] == sp.high[8]).all()  # var_range of the clipped range
            assert all(d.range <= lay.max_range for d in infos[a]["camera"].detections)
        obs, *_, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    assert clipped > 10


def _ekf_robot_frame():
    from estimators import EKFBelief
    return EKFBelief(robocup_env.parallel_env(observation_frame="robot"))


@pytest.mark.slow
@pytest.mark.parametrize("make", [lambda: robocup_env.parallel_env(),
                                  lambda: robocup_env.parallel_env(sensor_mode="global_eye", observation_frame="team",
                                                                   **{"camera.head_mode": "commanded"}),
                                  _ekf_robot_frame], ids=["camera", "global_eye-team-head", "ekf-robot"])
def test_observations_lie_inside_the_space_over_a_whole_match(make):
    env = make()
    sp = env.observation_space("blue_0")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        outside = [a for a in obs if not sp.contains(obs[a])]
        assert not outside, (steps, outside)
        obs, *_ = env.step({a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents})
        steps += 1
    assert steps == 6000 and all(sp.contains(o) for o in obs.values())
