import math

import numpy as np
import pytest
from helpers import EXACT_CAMERA, NO_MOTION_NOISE, zero_actions

import robocup_env
from robocup_env.camera import range_sigma

FOV = math.radians(56)
FAR = {"red_0": (-3.5, 2.5, 0.0)}  # behind blue_0, out of its view


def balls(frame):
    return frame.of_kind("ball")


def frame_with_ball(env, ball_xy, poses=None, seed=0):
    poses = poses or {"blue_0": (0.0, 0.0, 0.0), **FAR}
    _, infos = env.reset(seed=seed, options={"poses": poses, "ball": ball_xy})
    return infos["blue_0"]["camera"]


@pytest.mark.parametrize("eps, seen", [(-0.01, True), (0.01, False)])
def test_cone_edge(exact_env, eps, seen):
    a = FOV / 2 + eps
    for sign in (1, -1):
        f = frame_with_ball(exact_env, (2 * math.cos(sign * a), 2 * math.sin(sign * a)))
        assert (len(balls(f)) == 1) is seen
        if seen:
            assert balls(f)[0].bearing == pytest.approx(sign * a, abs=1e-9)
            assert balls(f)[0].range == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("dist, seen", [(4.95, True), (5.05, False), (0.35, True), (0.25, False)])
def test_ball_range_limits(exact_env, dist, seen):
    assert (len(balls(frame_with_ball(exact_env, (dist, 0.0)))) == 1) is seen


def test_robot_range_limit(exact_env):
    _, infos = exact_env.reset(seed=0, options={"poses": {"blue_0": (-3, 0, 0), "red_0": (0.95, 0, 0)}, "ball": (-3, 2)})
    assert len(infos["blue_0"]["camera"].of_kind("robot")) == 1
    _, infos = exact_env.reset(seed=0, options={"poses": {"blue_0": (-3, 0, 0), "red_0": (1.05, 0, 0)}, "ball": (-3, 2)})
    assert len(infos["blue_0"]["camera"].of_kind("robot")) == 0


def test_occlusion_by_robot_in_between(exact_env):
    blocked = frame_with_ball(exact_env, (2.0, 0.0), {"blue_0": (0, 0, 0), "red_0": (1.0, 0.0, math.pi)})
    assert balls(blocked) == ()
    assert len(blocked.of_kind("robot")) == 1  # the occluder itself is seen
    clear = frame_with_ball(exact_env, (2.0, 0.0), {"blue_0": (0, 0, 0), "red_0": (1.0, 0.25, math.pi)})
    assert len(balls(clear)) == 1
    behind = frame_with_ball(exact_env, (1.0, 0.0), {"blue_0": (0, 0, 0), "red_0": (2.0, 0.0, math.pi)})
    assert len(balls(behind)) == 1  # a robot behind the ball does not hide it


def test_landmarks_have_ids_and_types(exact_env):
    _, infos = exact_env.reset(seed=0, options={"poses": {"blue_0": (2.5, 0.0, 0.0), **FAR}, "ball": (-2, -2)})
    lms = infos["blue_0"]["camera"].of_kind("landmark")
    field = exact_env.field
    assert {d.landmark_type for d in lms} >= {"goalpost", "penalty_mark"}
    for d in lms:
        lm = field.landmarks[d.landmark_id]
        assert lm.type == d.landmark_type
        assert d.range == pytest.approx(math.hypot(lm.x - 2.5, lm.y), abs=1e-9)
        assert d.bearing == pytest.approx(math.atan2(lm.y, lm.x - 2.5), abs=1e-9)


def test_landmarks_by_type_only():
    env = robocup_env.parallel_env(team_size=1, landmark_identity="type", **EXACT_CAMERA)
    _, infos = env.reset(seed=0, options={"poses": {"blue_0": (2.5, 0.0, 0.0), **FAR}})
    lms = infos["blue_0"]["camera"].of_kind("landmark")
    assert lms and all(d.landmark_id is None and d.landmark_type is not None for d in lms)


@pytest.mark.parametrize("mode, team, agent", [("team", "red", None), ("full", "red", "red_0"), ("none", None, None)])
def test_robot_identity_modes(mode, team, agent):
    env = robocup_env.parallel_env(team_size=1, robot_identity=mode, **EXACT_CAMERA)
    _, infos = env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0), "red_0": (2, 0, 0)}, "ball": (-1, 2)})
    (d,) = infos["blue_0"]["camera"].of_kind("robot")
    assert (d.team, d.agent) == (team, agent)


def test_distance_dependent_noise_model_matches_bhuman_table():
    # DOMAIN.md: at h = 0.5 m, radial sigma 1 m -> 5 cm, 2 m -> 19 cm, 3 m -> 42 cm, 5 m -> 126 cm
    got = range_sigma(np.array([1.0, 2.0, 3.0, 5.0]), 0.5, 0.02)
    np.testing.assert_allclose(got, [0.05, 0.19, 0.42, 1.26], atol=0.006)


@pytest.mark.slow
@pytest.mark.parametrize("dist", [1.5, 3.0])
def test_empirical_noise_matches_configured_covariance(dist):
    env = robocup_env.parallel_env(team_size=1, ghost_ball_rate=0.0, detection_prob_far=0.95)
    env.reset(seed=11, options={"poses": {"blue_0": (0.0, 0.0, 0.0), **FAR}, "ball": (dist, 0.0)})
    errs, covs = [], []
    for _ in range(4000):
        _, _, _, _, infos = env.step(zero_actions(env))
        for d in balls(infos["blue_0"]["camera"]):
            errs.append((d.range - dist, d.bearing))
            covs.append(d.cov)
    errs = np.array(errs)
    assert len(errs) > 3000
    sr = range_sigma(dist, 0.5, 0.02)
    sb = env.config.camera.bearing_sigma_standing
    assert abs(errs[:, 0].mean()) < 4 * sr / math.sqrt(len(errs))
    assert np.std(errs[:, 0]) == pytest.approx(sr, rel=0.05)
    assert np.std(errs[:, 1]) == pytest.approx(sb, rel=0.05)
    # the reported covariance is the same model at the measured range
    covs = np.array(covs)
    np.testing.assert_allclose(covs[:, 1, 1], sb ** 2)
    np.testing.assert_allclose(covs[:, 0, 0], range_sigma(errs[:, 0] + dist, 0.5, 0.02) ** 2, rtol=1e-9)


@pytest.mark.slow
def test_detection_probability_falls_with_distance_and_ghost_rate():
    near, far = 0.9, 0.5
    env = robocup_env.parallel_env(team_size=1, detection_prob_near=near, detection_prob_far=far,
                                   ghost_ball_rate=0.0, ghost_robot_rate=0.4)
    env.reset(seed=5, options={"poses": {"blue_0": (0.0, 0.0, 0.0), **FAR}, "ball": (4.0, 0.0)})
    n, hits, ghosts = 3000, 0, 0
    for _ in range(n):
        _, _, _, _, infos = env.step(zero_actions(env))
        f = infos["blue_0"]["camera"]
        hits += len(balls(f))
        ghosts += len(f.of_kind("robot"))  # the only robot is behind: every robot seen is a ghost
    p = near + (far - near) * 4.0 / 5.0
    assert hits / n == pytest.approx(p, abs=4 * math.sqrt(p * (1 - p) / n))
    assert ghosts / n == pytest.approx(0.4, abs=4 * math.sqrt(0.4 / n))


def test_decoder_round_trip_and_info_carry_same_content():
    env = robocup_env.parallel_env(robot_identity="full")
    obs, infos = env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
    total = 0
    for a in env.possible_agents:
        dec = env.layout.decode(obs[a], a)
        info = infos[a]["camera"]
        assert dec.time == pytest.approx(info.time) and dec.head_yaw == pytest.approx(info.head_yaw, abs=1e-6)
        np.testing.assert_allclose(dec.odometry, info.odometry, atol=1e-6)
        assert len(dec.detections) == len(info.detections)
        for d1, d2 in zip(dec.detections, info.detections):
            assert (d1.kind, d1.team, d1.agent, d1.landmark_id, d1.landmark_type) == (
                d2.kind, d2.team, d2.agent, d2.landmark_id, d2.landmark_type)
            assert d1.range == pytest.approx(d2.range, rel=1e-6) and d1.bearing == pytest.approx(d2.bearing, abs=1e-6)
            np.testing.assert_allclose(d1.cov, d2.cov, rtol=1e-5)
        total += len(info.detections)
    assert total > 20
    with pytest.raises(ValueError, match="shape"):
        env.layout.decode(obs["blue_0"][:-1], "blue_0")
    with pytest.raises(ValueError, match="unknown agent 'blue_9'"):
        env.layout.decode(obs["blue_0"], "blue_9")


def test_detections_sorted_by_kind_then_range():
    env = robocup_env.parallel_env(**EXACT_CAMERA)
    _, infos = env.reset(seed=0)
    for a in env.possible_agents:
        ds = infos[a]["camera"].detections
        order = [("ball", "robot", "landmark").index(d.kind) for d in ds]
        assert order == sorted(order)
        for kind in ("ball", "robot", "landmark"):
            r = [d.range for d in ds if d.kind == kind]
            assert r == sorted(r)


def test_head_scan_pattern_moves_the_cone():
    env = robocup_env.parallel_env(team_size=1, head_mode="scan", scan_amplitude=1.0, scan_period=2.0)
    obs, infos = env.reset(seed=0)
    yaws = []
    for _ in range(20):
        obs, _, _, _, infos = env.step(zero_actions(env))
        yaws.append(infos["blue_0"]["camera"].head_yaw)
        assert obs["blue_0"][4] == pytest.approx(yaws[-1], abs=1e-6)
    assert max(yaws) == pytest.approx(1.0, abs=0.05) and min(yaws) == pytest.approx(-1.0, abs=0.05)


def test_head_yaw_sees_sideways_ball():
    env = robocup_env.parallel_env(team_size=1, head_mode="scan", scan_amplitude=1.0, scan_period=4.0, **EXACT_CAMERA)
    # at t = 0.1 s blue_0's yaw is sin(2 pi 0.1 / 4) = 0.156 rad; a ball at bearing 0.156 + 0.45 is inside
    env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0), **FAR}, "ball": (2 * math.cos(0.6), 2 * math.sin(0.6))})
    _, _, _, _, infos = env.step(zero_actions(env))
    assert len(balls(infos["blue_0"]["camera"])) == 1
    fixed = robocup_env.parallel_env(team_size=1, **EXACT_CAMERA)
    assert balls(frame_with_ball(fixed, (2 * math.cos(0.6), 2 * math.sin(0.6)))) == ()


def test_global_eye_mode_measures_everything_in_field_frame():
    env = robocup_env.parallel_env(team_size=2, sensor_mode="global_eye", **{"global_eye.dropout": 0.25})
    env.reset(seed=0)
    n, kept, errs = 400, 0, []
    for _ in range(n):
        _, _, _, _, infos = env.step(zero_actions(env))
        truth = env.truth()
        for d in infos["blue_0"]["camera"].detections:
            assert d.frame == "field" and math.isnan(d.range)
            kept += 1
            if d.kind == "robot":
                i = env.possible_agents.index(d.agent)
                errs.append(d.position[:2] - truth.poses[i, :2])
                assert d.cov.shape == (3, 3)
    p = 0.75
    assert kept / (5 * n) == pytest.approx(p, abs=4 * math.sqrt(p * (1 - p) / (5 * n)))
    assert np.std(np.array(errs)) == pytest.approx(0.05, rel=0.08)


def test_odometry_is_true_motion_without_noise_and_biased_with_bias():
    env = robocup_env.parallel_env(team_size=1, **NO_MOTION_NOISE)
    env.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0.5), **FAR}, "ball": (2, 2)})
    prev = env.truth().poses[0]
    _, _, _, _, infos = env.step({"blue_0": np.array([1, 0.5, 0.3, 0], np.float32), "red_0": np.zeros(4, np.float32)})
    now = env.truth().poses[0]
    c, s = math.cos(prev[2]), math.sin(prev[2])
    d = now[:2] - prev[:2]
    expect = [c * d[0] + s * d[1], -s * d[0] + c * d[1], now[2] - prev[2]]
    np.testing.assert_allclose(infos["blue_0"]["camera"].odometry, expect, atol=1e-12)
    assert np.linalg.norm(expect[:2]) > 0.002  # one period from rest, acceleration-limited
    biased = robocup_env.parallel_env(team_size=1, **{**NO_MOTION_NOISE, "noise.odometry_forward_bias": 0.3})
    biased.reset(seed=0, options={"poses": {"blue_0": (0, 0, 0.0), **FAR}, "ball": (2, 2)})
    for _ in range(10):
        _, _, _, _, infos = biased.step({"blue_0": np.array([1, 0, 0, 0], np.float32), "red_0": np.zeros(4, np.float32)})
    true_dx = biased.truth().poses[0, 0] - 0.0  # cumulative, heading stays 0
    last = infos["blue_0"]["camera"].odometry[0]
    assert last == pytest.approx(0.7 * 0.25 * 0.1, rel=0.02) and true_dx > 0.2
