"""Injected faults: misled self-localisation, the ghost-seeing camera, burst loss, and
bit-identical streams with faults off."""

import hashlib
import math

import numpy as np
import pytest
from helpers import EXACT_CAMERA

import robocup_env
from robocup_env import Channel, make_config, wrap_angle
from robocup_env.camera import range_sigma
from robocup_env.faults import apply_point_transform, apply_pose_transform, bias_transform, draw_ghost_spot, in_periods

NO_GHOSTS = {"camera.ghost_ball_rate": 0.0, "camera.ghost_robot_rate": 0.0}


def still(env):
    return {a: np.zeros(4) for a in env.agents}


# ---------------------------------------------------------------------- pure functions
def test_mirror_transform_maps_a_pose_to_the_other_half():
    t = bias_transform("mirror", 1.0, np.random.default_rng(0))
    poses = np.array([[1.2, -0.7, 0.3], [-4.0, 2.5, -2.9], [0.0, 0.0, math.pi]])
    out = apply_pose_transform(poses, t)
    expected = np.column_stack([-poses[:, 0], -poses[:, 1], wrap_angle(poses[:, 2] + math.pi)])
    np.testing.assert_allclose(out, expected, atol=1e-12)
    assert np.all(out[:, 2] > -math.pi) and np.all(out[:, 2] <= math.pi)
    np.testing.assert_allclose(apply_pose_transform(out, t), poses, atol=1e-12)  # an involution


def test_offset_transform_is_a_pure_translation_in_a_seeded_direction():
    rng = np.random.default_rng(4)
    t = bias_transform("offset", 1.5, rng)
    reference = np.random.default_rng(4)
    direction = -math.pi + 2 * math.pi * reference.random()  # exactly one variate drawn
    np.testing.assert_allclose(t, [1.5 * math.cos(direction), 1.5 * math.sin(direction), 0.0])
    assert rng.random() == reference.random()
    np.testing.assert_allclose(apply_pose_transform([1.0, 2.0, 0.5], t), [1.0 + t[0], 2.0 + t[1], 0.5])
    np.testing.assert_allclose(apply_point_transform([[0.0, 0.0]], t), [t[:2]])
    angles = [math.atan2(*bias_transform("offset", 1.0, np.random.default_rng(s))[1::-1]) for s in range(400)]
    assert abs(np.mean(np.cos(angles))) < 0.15 and abs(np.mean(np.sin(angles))) < 0.15  # uniform direction
    with pytest.raises(ValueError, match="'flip'"):
        bias_transform("flip", 1.0, rng)


def test_ghost_spot_is_uniform_on_the_field_and_periods_are_half_open():
    fc = make_config().field
    spots = np.array([draw_ghost_spot(fc, np.random.default_rng(s)) for s in range(2000)])
    assert np.all(np.abs(spots[:, 0]) <= 4.5) and np.all(np.abs(spots[:, 1]) <= 3.0)
    np.testing.assert_allclose(np.abs(spots).mean(axis=0), [2.25, 1.5], atol=0.12)  # uniform: half the extent
    periods = ((1.0, 2.0), (5.0, 5.5))
    assert [in_periods(t, periods) for t in (0.99, 1.0, 1.99, 2.0, 5.2, 5.5)] == [False, True, True, False, True, False]


# ---------------------------------------------------------------------- biased self-localisation
def normalised_residuals(dets, pose, targets):
    """(k, 2) residuals of range/bearing detections from `pose` to field points `targets`,
    divided by the noise model's standard deviations at the predicted range (the camera
    draws the noise at the true range; the reported covariance is evaluated at the
    measured one, which a 3-sigma short range makes several times smaller)."""
    cam = make_config().camera
    out = []
    for det, xy in zip(dets, targets):
        dx, dy = xy[0] - pose[0], xy[1] - pose[1]
        r_pred, b_pred = math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - pose[2])
        sigma_r = float(range_sigma(r_pred, cam.height, cam.radial_angle_sigma))
        out.append([(det.range - r_pred) / sigma_r, wrap_angle(det.bearing - b_pred) / math.sqrt(det.cov[1, 1])])
    return np.array(out).reshape(-1, 2)


def biased_env(mode, **overrides):
    env = robocup_env.parallel_env(team_size=1, biased_agent="blue_0", bias_mode=mode, **NO_GHOSTS, **overrides)
    # facing the red goal's many landmarks, from the true pose and from T(pose) alike
    options = {"poses": {"blue_0": (2.3, 0.0, 0.0), "red_0": (3.8, -0.6, 1.0)}, "ball": (3.3, 0.3)}
    return env, options


@pytest.mark.parametrize("mode", ["offset", "mirror"])
def test_biased_robot_sees_landmarks_from_the_transformed_pose_and_the_ball_from_its_true_pose(mode):
    env, options = biased_env(mode)
    _, infos = env.reset(seed=2, options=options)
    lm_xy = env.unwrapped.field.landmark_xy
    z_fault, z_true, z_ball, z_robot = [], [], [], []
    for _ in range(60):
        truth = env.unwrapped.truth()
        fault_pose = env.unwrapped.fault_pose("blue_0")
        assert env.unwrapped.fault_pose("red_0") is None
        np.testing.assert_allclose(fault_pose, apply_pose_transform(truth.poses[0], env.unwrapped.faults.transform))
        frame = infos["blue_0"]["camera"]
        lms = frame.of_kind("landmark")
        z_fault.append(normalised_residuals(lms, fault_pose, lm_xy[[d.landmark_id for d in lms]]))
        z_true.append(normalised_residuals(lms, truth.poses[0], lm_xy[[d.landmark_id for d in lms]]))
        z_ball.append(normalised_residuals(frame.of_kind("ball"), truth.poses[0], [truth.ball[:2]] * 3))
        z_robot.append(normalised_residuals(frame.of_kind("robot"), truth.poses[0], [truth.poses[1, :2]] * 3))
        _, _, _, _, infos = env.step(still(env))
    z_fault, z_true = np.concatenate(z_fault), np.concatenate(z_true)
    z_ball, z_robot = np.concatenate(z_ball), np.concatenate(z_robot)
    assert len(z_fault) >= 80 and len(z_ball) >= 40 and len(z_robot) >= 40
    # consistent with T(pose): the mean NIS of a 2-D measurement is 2 (within sampling and the
    # covariance being evaluated at the measured range)
    assert 1.4 < np.mean(np.sum(z_fault ** 2, axis=1)) < 2.8 and np.abs(z_fault).max() < 5
    assert np.mean(np.sum(z_true ** 2, axis=1)) > 50  # and not with the true pose
    assert 1.4 < np.mean(np.sum(z_ball ** 2, axis=1)) < 2.8 and np.abs(z_ball).max() < 5
    assert 1.4 < np.mean(np.sum(z_robot ** 2, axis=1)) < 2.8 and np.abs(z_robot).max() < 5


def test_biased_fault_begins_at_start_time_and_leaves_odometry_and_motion_true():
    env, options = biased_env("mirror", **{"faults.start_time": 2.0})
    healthy = robocup_env.parallel_env(team_size=1, **NO_GHOSTS)
    _, infos = env.reset(seed=5, options=options)
    _, infos_h = healthy.reset(seed=5, options=options)
    lm_xy = env.unwrapped.field.landmark_xy
    rng = np.random.default_rng(0)
    for k in range(30):
        t = k * 0.1
        truth = env.unwrapped.truth()
        fault_pose = env.unwrapped.fault_pose("blue_0")
        assert (fault_pose is None) == (t < 2.0 - 1e-9)
        lms = infos["blue_0"]["camera"].of_kind("landmark")
        seen_from = truth.poses[0] if fault_pose is None else fault_pose
        z = normalised_residuals(lms, seen_from, lm_xy[[d.landmark_id for d in lms]])
        assert len(z) == 0 or np.abs(z).max() < 5
        np.testing.assert_array_equal(infos["blue_0"]["camera"].odometry, infos_h["blue_0"]["camera"].odometry)
        np.testing.assert_array_equal(truth.poses, healthy.unwrapped.truth().poses)
        actions = {a: rng.uniform(-1, 1, 4) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        _, _, _, _, infos_h = healthy.step(actions)


def test_global_eye_biased_robot_measures_itself_at_the_transformed_pose():
    env = robocup_env.parallel_env(team_size=2, sensor_mode="global_eye", biased_agent="blue_1", bias_mode="mirror")
    _, infos = env.reset(seed=1)
    own, by_mate = [], []
    for _ in range(30):
        truth, fault_pose = env.unwrapped.truth(), env.unwrapped.fault_pose("blue_1")
        for who, out, ref in (("blue_1", own, fault_pose), ("blue_0", by_mate, truth.poses[1])):
            for d in infos[who]["camera"].of_kind("robot"):
                if d.agent == "blue_1":
                    e = d.position - ref
                    e[2] = wrap_angle(e[2])
                    out.append(e / np.sqrt(np.diag(d.cov)))
        _, _, _, _, infos = env.step(still(env))
    own, by_mate = np.array(own), np.array(by_mate)
    assert len(own) >= 20 and len(by_mate) >= 20  # 10 % dropout
    assert np.abs(own).max() < 5 and np.abs(by_mate).max() < 5
    assert 2.0 < np.mean(np.sum(own ** 2, axis=1)) < 4.2  # 3-D: mean 3


# ---------------------------------------------------------------------- ghost-seeing camera
def ghost_env(seed, **overrides):
    """blue_0 (ghost-seeing) and red_0 (healthy) both facing the ghost spot from 1.5 m and
    1.66 m; the real ball behind them."""
    env = robocup_env.parallel_env(team_size=1, ghost_agent="blue_0", **{**NO_GHOSTS, **overrides})
    env.reset(seed=seed)
    spot = env.unwrapped.ghost_spot()
    sx, sy = (1.0 if spot[0] >= 0 else -1.0), (1.0 if spot[1] >= 0 else -1.0)
    heading = 0.0 if sx > 0 else math.pi
    blue = (spot[0] - 1.5 * sx, spot[1], heading)
    red = (spot[0] - 1.5 * sx, spot[1] - 0.7 * sy, math.atan2(0.7 * sy, 1.5 * sx))
    _, infos = env.reset(seed=seed, options={"poses": {"blue_0": blue, "red_0": red},
                                             "ball": (spot[0] - 3.5 * sx, spot[1] - 0.3 * sy)})
    np.testing.assert_array_equal(env.unwrapped.ghost_spot(), spot)  # drawn from the faults stream only
    return env, infos, spot


def ball_hits(frame, pose, spot):
    for d in frame.of_kind("ball"):
        xy = pose[:2] + d.range * np.array([math.cos(pose[2] + d.bearing), math.sin(pose[2] + d.bearing)])
        if np.hypot(*(xy - spot)) < 0.5:
            return 1
    return 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ghost_camera_detects_the_ghost_spot_at_its_rate_and_healthy_cameras_never(seed):
    env, infos, spot = ghost_env(seed)
    assert 1.5 - 1e-9 <= np.hypot(*(env.unwrapped.truth().poses[0, :2] - spot)) <= 1.5 + 1e-9
    ghost, healthy = 0, 0
    for _ in range(100):
        poses = env.unwrapped.truth().poses
        ghost += ball_hits(infos["blue_0"]["camera"], poses[0], spot)
        healthy += ball_hits(infos["red_0"]["camera"], poses[1], spot)
        _, _, _, _, infos = env.step(still(env))
    assert abs(ghost / 100 - 0.8) < 0.13  # ghost_detection_prob 0.8, standard error 0.04
    assert healthy == 0


def test_ghost_out_of_view_is_never_seen_and_the_spot_is_none_without_the_fault():
    env, _, spot = ghost_env(3)
    pose = env.unwrapped.truth().poses[0]
    env.unwrapped.teleport("blue_0", (pose[0], pose[1], wrap_angle(pose[2] + math.pi)))  # facing away
    hits = 0
    for _ in range(30):
        _, _, _, _, infos = env.step(still(env))
        hits += ball_hits(infos["blue_0"]["camera"], env.unwrapped.truth().poses[0], spot)
    assert hits == 0
    plain = robocup_env.parallel_env(team_size=1)
    plain.reset(seed=3)
    assert plain.unwrapped.ghost_spot() is None and plain.unwrapped.fault_pose("blue_0") is None


def test_ghost_changes_no_other_detection():
    """The ghost draws only from the faults stream: every other number is bit-identical."""
    env, _, _ = ghost_env(4, **EXACT_CAMERA)
    plain = robocup_env.parallel_env(team_size=1, **EXACT_CAMERA)
    opts = {"poses": {a: tuple(p) for a, p in zip(env.possible_agents, env.unwrapped.truth().poses)},
            "ball": tuple(env.unwrapped.truth().ball[:2])}
    obs, _ = env.reset(seed=4, options=opts)
    obs_p, _ = plain.reset(seed=4, options=opts)
    layout = env.unwrapped.layout
    not_ball = np.ones(layout.size, dtype=bool)
    width = layout.size - 5
    per_slot = width // sum(layout.section_slots.values())
    b = layout.slot_range("ball")
    not_ball[5 + per_slot * b.start:5 + per_slot * b.stop] = False
    for _ in range(20):
        np.testing.assert_array_equal(obs["red_0"], obs_p["red_0"])
        np.testing.assert_array_equal(obs["blue_0"][not_ball], obs_p["blue_0"][not_ball])
        obs, *_ = env.step(still(env))
        obs_p, *_ = plain.step(still(plain))


def test_global_eye_ghost_agent_measures_the_ghost_spot_at_its_rate():
    env = robocup_env.parallel_env(team_size=2, sensor_mode="global_eye", ghost_agent="red_0")
    _, infos = env.reset(seed=6)
    spot = env.unwrapped.ghost_spot()
    at_spot, at_ball, frames = 0, 0, 150
    for _ in range(frames):
        ball = env.unwrapped.truth().ball[:2]
        for d in infos["red_0"]["camera"].of_kind("ball"):
            at_spot += np.hypot(*(d.position - spot)) < 0.25
            at_ball += np.hypot(*(d.position - ball)) < 0.25
        healthy = infos["blue_0"]["camera"].of_kind("ball")
        assert all(np.hypot(*(d.position - ball)) < 0.25 for d in healthy)
        _, _, _, _, infos = env.step(still(env))
    assert abs(at_spot / frames - 0.8) < 0.11
    assert abs(at_ball / frames - 0.2 * 0.9) < 0.1  # otherwise the real ball, 10 % dropout


# ---------------------------------------------------------------------- burst loss
def test_every_message_sent_in_a_burst_loss_period_is_lost():
    cfg = make_config(team_size=3, max_cycles=300, burst_loss_periods=((1.0, 2.0), (2.5, 2.7)),
                      **{"comm.loss_good": 0.0, "comm.loss_bad": 0.0})
    ch = Channel(cfg, [f"blue_{i}" for i in range(3)] + [f"red_{i}" for i in range(3)])
    ch.reset(np.random.default_rng(0))
    for k in range(30):
        assert ch.send("blue_0", bytes([k]))
        ch.advance((k + 1) * 0.1)
    ch.advance(10.0)
    in_burst = {k for k in range(30) if in_periods(k * 0.1, cfg.faults.burst_loss_periods)}
    assert len(in_burst) == 12  # 1.0 .. 1.9 and 2.5, 2.6 (floating-point k * 0.1)
    for receiver in ("blue_1", "blue_2"):
        got = {d.payload[0] for d in ch.receive(receiver)}
        assert got == set(range(30)) - in_burst
        assert ch.counts(receiver)["lost"] == len(in_burst)
    assert ch.team_counts("blue")["lost"] == 2 * len(in_burst)


# ---------------------------------------------------------------------- streams unchanged
# sha256 of every observation and the true poses of this 50-step run, recorded from the code
# before the comm and faults streams existed (reset spawned 2 SeedSequence children, now 4)
RECORDED = {
    "camera": "a75ecc8fd948d69a6a13b25fe3777c72e2ff9063e17b26a49d321aae5c36ab77",
    "global_eye": "f4e530c8bb61e9009df5ed3d7f3be867b1d74cff970d362801230763563fdd66",
}


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_faults_off_runs_are_bit_identical_to_before(mode):
    env = robocup_env.parallel_env(team_size=2, max_cycles=60, sensor_mode=mode)
    obs, _ = env.reset(seed=7)
    act_rng = np.random.default_rng(11)
    h = hashlib.sha256()
    for a in env.possible_agents:
        h.update(obs[a].tobytes())
    for _ in range(50):
        env.unwrapped.channel.send("blue_0", b"radio traffic draws from its own stream")
        acts = {a: act_rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        obs, *_ = env.step(acts)
        for a in env.possible_agents:
            h.update(obs[a].tobytes())
        h.update(env.unwrapped.truth().poses.tobytes())
    assert h.hexdigest() == RECORDED[mode]
