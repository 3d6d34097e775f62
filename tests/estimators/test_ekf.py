import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from scipy.stats import chi2

import robocup_env
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief
from estimators.belief import Belief
from robocup_env.geometry import wrap_angle

STILL = np.zeros(4, np.float32)


@pytest.mark.parametrize("wrapper", [EKFBelief, MeanFusionBelief, OracleBelief, FusedEKFBelief, CentralizedBelief])
@pytest.mark.parametrize("mode, frame", [("camera", "field"), ("global_eye", "field"), ("camera", "robot"),
                                         ("global_eye", "team")])
def test_wrappers_pass_parallel_api_test(wrapper, mode, frame):
    env = wrapper(robocup_env.parallel_env(team_size=2, sensor_mode=mode, max_cycles=60, observation_frame=frame))
    parallel_api_test(env, num_cycles=80)
    obs, _ = env.reset(seed=0)
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.observation_space(a).contains(obs[a]) and obs[a].shape == (env.layout.size,)
        assert isinstance(env.belief(a), Belief)
        if wrapper is not FusedEKFBelief:  # only the fused wrapper assesses its teammates
            assert env.belief(a).trust == {}


def test_belief_vector_encodes_the_belief():
    env = EKFBelief(robocup_env.parallel_env(team_size=2))
    obs, _ = env.reset(seed=1)
    for _ in range(5):
        obs, *_ = env.step({a: STILL for a in env.agents})
    b = env.belief("blue_1")
    v, lay = obs["blue_1"], env.layout
    scale = env.config.field.carpet_half_length
    x, y, theta = b.self_pose.mean
    np.testing.assert_allclose(v[[lay.index("self.x"), lay.index("self.y")]], [x / scale, y / scale], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(v[[lay.index("self.cos"), lay.index("self.sin")]], [np.cos(theta), np.sin(theta)], atol=1e-6)
    np.testing.assert_allclose(v[lay.index("self.sd_theta")], np.sqrt(b.self_pose.cov[2, 2]) / np.pi, rtol=1e-5)
    assert v[lay.index("self.age")] == pytest.approx(min(b.self_pose.age, 10.0) / 10.0)
    assert v[lay.index("ball.known")] == (1.0 if b.ball is not None else 0.0)
    with pytest.raises(ValueError, match="unknown agent 'blue_7'"):
        env.belief("blue_7")


def _nees_runs(runs=50, checkpoints=(20, 40, 60, 80, 100), ball_at=60):
    """Self-pose NEES at several times and ball NEES at one, over independent runs of a fixed scene."""
    n_self = np.zeros((runs, len(checkpoints)))
    n_ball = []
    for seed in range(runs):
        env = EKFBelief(robocup_env.parallel_env(team_size=1, ghost_ball_rate=0.0))
        env.reset(seed=seed, options={"poses": {"blue_0": (-1.0, 0.3, 0.2), "red_0": (3.5, 2.5, 0.0)},
                                      "ball": (0.5, 0.5, 0.4, 0.1)})
        for k in range(1, max(checkpoints) + 1):
            env.step({"blue_0": np.array([0.6, 0.0, 0.0, -1], np.float32), "red_0": STILL})
            b, t = env.belief("blue_0"), env.unwrapped.truth()
            if k in checkpoints:
                e = b.self_pose.mean - t.poses[0]
                e[2] = wrap_angle(e[2])
                n_self[seed, checkpoints.index(k)] = e @ np.linalg.solve(b.self_pose.cov, e)
            if k == ball_at:
                assert b.ball is not None
                eb = b.ball.mean[:2] - t.ball[:2]
                n_ball.append(eb @ np.linalg.solve(b.ball.cov[:2, :2], eb))
    return n_self, np.array(n_ball)


@pytest.mark.slow
def test_nees_of_self_pose_and_ball_inside_95_percent_bounds():
    n_self, n_ball = _nees_runs()
    M = len(n_self)
    lo, hi = chi2.ppf([0.025, 0.975], 3 * M) / M
    for anees in n_self.mean(axis=0):  # at 2, 4, 6, 8 and 10 s
        assert lo <= anees <= hi, (n_self.mean(axis=0), lo, hi)
    lo, hi = chi2.ppf([0.025, 0.975], 2 * M) / M
    assert lo <= n_ball.mean() <= hi, (n_ball.mean(), lo, hi)


def test_ball_covariance_grows_unseen_and_shrinks_when_seen():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, ghost_ball_rate=0.0))
    # the ball lies 1.14 rad to the robot's right, out of view: the centre-spot prior can only grow
    env.reset(seed=0, options={"poses": {"blue_0": (0.6, 0.0, 2.0), "red_0": (3.5, 2.5, 0.0)}})
    sig = []
    for _ in range(12):
        env.step({"blue_0": STILL, "red_0": STILL})
        sig.append(float(np.trace(env.belief("blue_0").ball.cov[:2, :2])))
    assert all(b > a for a, b in zip(sig, sig[1:]))
    assert env.belief("blue_0").ball.age == pytest.approx(1.2)
    for _ in range(10):  # turn to face it
        env.step({"blue_0": np.array([0, 0, 1.0, -1], np.float32), "red_0": STILL})
        if env.belief("blue_0").ball.age == 0.0:
            break
    assert env.belief("blue_0").ball.age == 0.0
    assert np.trace(env.belief("blue_0").ball.cov[:2, :2]) < sig[-1]


def test_self_pose_covariance_grows_without_landmarks():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, landmark_range=0.31))
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 1.5, 0.0), "red_0": (3.5, 2.5, 0.0)}})
    tr = []
    for _ in range(20):
        env.step({"blue_0": np.array([1, 0, 0.2, -1], np.float32), "red_0": STILL})
        tr.append(np.trace(env.belief("blue_0").self_pose.cov))
    assert all(b > a for a, b in zip(tr, tr[1:]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kidnapped_robot_relocalises_within_10_steps(seed):
    # told nothing of the placement, blue_0 believes it stands at its kick-off pose
    from estimators.localization import LocalizerParams

    def run(**params):
        env = EKFBelief(robocup_env.parallel_env(team_size=1), trust_reset_poses=False,
                        localizer=LocalizerParams(**params))
        env.reset(seed=seed, options={"poses": {"blue_0": (2.0, 1.0, -0.3), "red_0": (-3.5, 2.5, 0.0)},
                                      "ball": (-2, -2)})
        errors, reinit = [], bool(env.localizer.reinitialised[0])
        for _ in range(10):
            env.step({"blue_0": np.array([0, 0, 0.3, -1], np.float32), "red_0": STILL})
            reinit |= bool(env.localizer.reinitialised[0])
            errors.append(np.hypot(*(env.belief("blue_0").self_pose.mean[:2] - env.unwrapped.truth().poses[0, :2])))
        return np.array(errors), reinit

    errors, reinit = run()
    assert reinit and (errors < 0.3).all()
    stuck, reinit = run(lost_min_seen=10 ** 6)  # recovery switched off: it stays lost
    assert not reinit and (stuck > 3.0).all()


def test_type_only_landmarks_associate_by_gating():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, landmark_identity="type"))
    env.reset(seed=0, options={"poses": {"blue_0": (1.0, 0.5, 0.1), "red_0": (-3.5, 2.5, 0.0)}, "ball": (-2, -2)})
    errs = []
    for _ in range(100):
        env.step({"blue_0": np.array([0.5, 0, 0.3, -1], np.float32), "red_0": STILL})
        errs.append(np.hypot(*(env.belief("blue_0").self_pose.mean[:2] - env.unwrapped.truth().poses[0, :2])))
    assert np.sqrt(np.mean(np.square(errs))) < 0.15


def test_opponent_tracks_confirmed_and_named_teammates_in_full_identity():
    env = EKFBelief(robocup_env.parallel_env(team_size=2, robot_identity="full", ghost_robot_rate=0.0))
    poses = {"blue_0": (0.0, 0.0, 0.0), "blue_1": (1.5, 0.4, 0.0), "red_0": (2.0, -0.5, math.pi), "red_1": (-3, 2.5, 0)}
    env.reset(seed=0, options={"poses": poses, "ball": (-2, -2)})
    for _ in range(5):
        env.step({a: STILL for a in env.agents})
    b = env.belief("blue_0")
    assert set(b.teammates) == {"blue_1"}
    assert np.hypot(*(b.teammates["blue_1"].mean - (1.5, 0.4))) < 0.2
    assert len(b.opponents) == 1 and np.hypot(*(b.opponents[0].mean - (2.0, -0.5))) < 0.3


def test_anonymous_ghost_robot_is_not_confirmed():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, ghost_robot_rate=0.3))
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (-3.5, 2.5, 0.0)}, "ball": (-2, -2)})
    seen_ghosts = 0
    for _ in range(100):
        _, _, _, _, infos = env.step({a: STILL for a in env.agents})
        seen_ghosts += len(infos["blue_0"]["camera"].of_kind("robot"))
        assert len(env.belief("blue_0").opponents) == 0
    assert seen_ghosts > 10


def test_render_draws_belief_ellipses():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, render_mode="rgb_array"))
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: STILL for a in env.agents})
    frame = env.render()
    yellow = np.all(frame == np.array([255, 255, 0], np.uint8), axis=-1).sum()
    assert frame.ndim == 3 and yellow > 0


def _scenario_errors(wrapper, seed):
    """Ball squared errors and per-robot GOSPA of other robots, 2 v 2, robots walking slowly."""
    from benchmarks.metrics import gospa

    base = robocup_env.parallel_env(team_size=2)
    env = wrapper(base)
    poses = {"blue_0": (-2.0, 0.5, 0.0), "blue_1": (-1.0, -1.0, 0.3), "red_0": (1.5, 0.8, math.pi),
             "red_1": (2.5, -0.6, math.pi)}
    env.reset(seed=seed, options={"poses": poses, "ball": (0.3, 0.2, 0.3, -0.2)})
    acts = {"blue_0": [0.3, 0, 0.1, -1], "blue_1": [0.2, 0, -0.1, -1], "red_0": [0.2, 0, 0.1, -1],
            "red_1": [0.3, 0, -0.1, -1]}
    ball, others = [], []
    for _ in range(100):
        env.step({a: np.array(v, np.float32) for a, v in acts.items()})
        t = base.truth()
        for i, a in enumerate(env.possible_agents):
            b = env.beliefs[a]
            if b.ball is not None:
                ball.append(np.sum((b.ball.mean[:2] - t.ball[:2]) ** 2))
            ests = [x.mean[:2] for x in b.teammates.values()] + [x.mean[:2] for x in b.opponents]
            others.append(sum(gospa(np.delete(t.poses[:, :2], i, axis=0), np.array(ests).reshape(-1, 2))))
    return ball, others


@pytest.mark.slow
def test_ekf_beats_mean_fusion_for_ball_and_other_robots():
    res = {}
    for wrapper in (EKFBelief, MeanFusionBelief):
        ball, others = [], []
        for seed in range(5):
            b, o = _scenario_errors(wrapper, seed)
            ball += b
            others += o
        res[wrapper.__name__] = (np.sqrt(np.mean(ball)), np.mean(others))
    ekf, mean = res["EKFBelief"], res["MeanFusionBelief"]
    assert ekf[0] < 0.6 * mean[0], res  # ball RMSE (m)
    assert ekf[1] < 0.9 * mean[1], res  # GOSPA of the other robots (m^2)


def test_track_assignment_resolves_competing_detections_like_hungarian():
    from estimators.tracks import TrackBank
    bank = TrackBank(1, 4, np.array([1]))
    bank.alive[0, :2] = True
    bank.mean[0, 0], bank.mean[0, 1] = (0.0, 0.0), (0.6, 0.0)
    bank.cov[0, :2] = np.eye(2) * 0.04
    bank.team[0, :2] = -1
    pts = np.array([[[0.45, 0.0], [0.05, 0.0]]])  # both gate with both tracks: greedy would swap
    C = np.tile(np.eye(2) * 0.04, (1, 2, 1, 1))
    bank.update(np.ones((1, 2), bool), pts, C, -np.ones((1, 2), int), -np.ones((1, 2), int), np.zeros((1, 4), bool))
    assert bank.mean[0, 0, 0] < 0.1 and bank.mean[0, 1, 0] > 0.45  # each track took its own detection


def test_mean_fusion_has_no_ball_when_no_teammate_sees_it():
    env = MeanFusionBelief(robocup_env.parallel_env(team_size=1, ghost_ball_rate=0.0, **{"camera.detection_prob_far": 1.0,
                                                                                       "camera.detection_prob_near": 1.0}))
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (-3.5, 2.5, 0.0)}, "ball": (1.5, 0.3)})
    b = env.belief("blue_0").ball
    assert b is not None and np.hypot(*(b.mean[:2] - (1.5, 0.3))) < 0.3
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (-3.5, 2.5, 0.0)}, "ball": (-1.5, 0.3)})
    assert env.belief("blue_0").ball is None  # behind the robot: nothing, not a remembered estimate
    env.step({a: STILL for a in env.agents})
    assert env.belief("blue_0").ball is None


def test_unseen_ball_and_robot_tracks_are_dropped_not_overflowing():
    env = EKFBelief(robocup_env.parallel_env(team_size=1, ghost_ball_rate=0.0, ghost_robot_rate=0.0))
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (2.0, 0.3, math.pi)}, "ball": (1.0, -0.2)})
    for _ in range(5):
        env.step({a: STILL for a in env.agents})
    b = env.belief("blue_0")
    assert b.ball is not None and len(b.opponents) == 1
    # turn away: both are now unseen; their uncertainty grows, is capped, and they are dropped
    for _ in range(100):
        env.step({"blue_0": np.array([0, 0, 1.0, -1], np.float32), "red_0": STILL})
        if env.belief("blue_0").ball is None:
            break
    assert env.belief("blue_0").ball is None
    seen_at = 0
    for k in range(100):
        _, _, _, _, infos = env.step({"blue_0": STILL, "red_0": STILL})
        if infos["blue_0"]["camera"].of_kind("robot"):
            seen_at = k
    assert 100 - seen_at > 70, "the robot should face away from red_0 by now"
    assert np.isfinite(env.tracks.cov).all() and env.tracks.cov[..., 0, 0].max() <= 4.0 ** 2 + 1e-9
    assert env.belief("blue_0").opponents == []  # unseen for longer than max_age: dropped


@pytest.mark.parametrize("wrapper", [EKFBelief, MeanFusionBelief, OracleBelief])
def test_wrappers_pickle_by_constructor_arguments(wrapper):
    import pickle

    import cloudpickle

    env = wrapper(robocup_env.parallel_env(team_size=2), overlay_agent="red_1")
    env.reset(seed=4)
    for blob in (pickle.dumps(env), cloudpickle.dumps(env)):
        clone = pickle.loads(blob)
        assert type(clone) is wrapper and clone.overlay_agent == "red_1"
        assert clone.env.unwrapped is not env.env.unwrapped and not clone.beliefs  # fresh, un-reset
        fresh = wrapper(robocup_env.parallel_env(team_size=2))
        a, _ = clone.reset(seed=9)
        b, _ = fresh.reset(seed=9)
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_robot_teleported_mid_run_is_relocalised():
    env = EKFBelief(robocup_env.parallel_env(team_size=1))
    env.reset(seed=3, options={"poses": {"blue_0": (-2.0, 0.0, 0.0), "red_0": (3.5, 2.5, 0.0)}, "ball": (-3, -2)})
    for _ in range(20):
        env.step({"blue_0": np.array([0.3, 0, 0.2, -1], np.float32), "red_0": STILL})
    env.unwrapped.teleport("blue_0", (2.5, -1.0, 0.3))  # picked up and put down: nobody tells the robot
    errors = []
    for _ in range(30):
        env.step({"blue_0": np.array([0, 0, 0.3, -1], np.float32), "red_0": STILL})
        errors.append(np.hypot(*(env.belief("blue_0").self_pose.mean[:2] - env.unwrapped.truth().poses[0, :2])))
    assert errors[0] > 2.0  # the first frame still believes the old place
    assert all(e < 0.3 for e in errors[10:])  # re-localised within 10 steps and stays so


def test_teleport_validates_like_reset():
    env = robocup_env.parallel_env(team_size=1)
    with pytest.raises(RuntimeError, match="before reset"):
        env.teleport("blue_0", (0, 0, 0))
    env.reset(seed=0, options={"poses": {"blue_0": (0.0, 1.0, 0.0), "red_0": (1.0, 1.0, 0.0)}, "ball": (-1, -1)})
    with pytest.raises(ValueError, match="off the carpet"):
        env.teleport("blue_0", (9.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="closer than two robot radii"):
        env.teleport("blue_0", (1.1, 1.0, 0.0))
    with pytest.raises(ValueError, match="unknown agent 'blue_5'"):
        env.teleport("blue_5", (0.0, 0.0, 0.0))
    env.teleport("blue_0", (2.0, -1.0, 1.0))
    np.testing.assert_allclose(env.truth().poses[0], (2.0, -1.0, 1.0))


def test_ghost_balls_are_not_trusted_unconfirmed():
    kw = {"ghost_ball_rate": 0.2, "detection_prob_near": 1.0, "detection_prob_far": 1.0}
    counts = {}
    for wrapper in (EKFBelief, MeanFusionBelief):
        env = wrapper(robocup_env.parallel_env(team_size=1, **kw))
        # the real ball lies behind the robot: every ball it sees is a ghost
        env.reset(seed=0, options={"poses": {"blue_0": (0.0, 0.0, 0.0), "red_0": (-3.5, 2.5, 0.0)}, "ball": (-1.5, 0.0)})
        wrong = 0
        for _ in range(200):
            env.step({a: STILL for a in env.agents})
            b = env.belief("blue_0").ball
            wrong += b is not None and np.hypot(*(b.mean[:2] - (-1.5, 0.0))) > 0.5
        counts[wrapper.__name__] = wrong
    assert counts["MeanFusionBelief"] > 30  # the baseline reports every ghost
    assert counts["EKFBelief"] < 0.25 * counts["MeanFusionBelief"], counts


def test_vectorised_belief_vectors_equal_the_encoded_beliefs():
    env = EKFBelief(robocup_env.parallel_env(robot_identity="full"))
    env.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(60):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        for a in env.possible_agents:
            np.testing.assert_array_equal(obs[a], env.layout.encode(env.belief(a)))
    assert any(env.belief(a).teammates or env.belief(a).opponents for a in env.possible_agents)


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_frames_without_camera_are_not_counted_as_misses(mode):
    """camera_period=3: two periods in three carry no camera frame; tracks and the ball
    must survive them (no misses, confirmation windows count camera frames only)."""
    env = EKFBelief(robocup_env.parallel_env(team_size=2, camera_period=3, sensor_mode=mode, ghost_robot_rate=0.0,
                                             ghost_ball_rate=0.0, detection_prob_near=1.0, detection_prob_far=1.0))
    poses = {"blue_0": (0.0, 0.0, 0.0), "blue_1": (-3, 2.5, 0.0), "red_0": (2.0, -0.3, math.pi), "red_1": (-3, -2.5, 0)}
    env.reset(seed=0, options={"poses": poses, "ball": (1.2, 0.3)})
    frames = [env.config.camera_frame_at(0.1 * k) for k in range(1, 31)]
    assert sum(frames) == 10
    kept_opponent = kept_ball = 0
    for k in range(30):
        env.step({a: STILL for a in env.agents})
        b = env.belief("blue_0")
        if k >= 10:
            kept_opponent += any(np.hypot(*(e.mean - (2.0, -0.3))) < 0.4 for e in b.opponents)
            kept_ball += b.ball is not None and np.hypot(*(b.ball.mean[:2] - (1.2, 0.3))) < 0.3
    assert kept_opponent == 20 and kept_ball == 20
    assert b.time == pytest.approx(3.0, abs=1e-12)  # snapped to the control period, not float32


@pytest.mark.parametrize("rate", [0.0, 0.15])
def test_unseen_ball_spreads_at_the_unseen_move_rate(rate):
    from estimators.ball import BallParams, BallTracker
    p = BallParams(unseen_move_rate=rate)
    bt = BallTracker(1, p)
    bt.x[0], bt.P[0], bt.exists[0] = (1.0, 1.0, 0.0, 0.0), np.diag([0.01, 0.01, 1e-4, 1e-4]), True
    none = np.zeros((1, 1), dtype=bool)
    z, R, pose, pose_P = np.zeros((1, 1, 2)), np.zeros((1, 1, 2)), np.zeros((1, 3)), np.eye(3)[None] * 1e-4
    for k in range(11):  # frames at 0.0 .. 1.0 s: 1 s unseen
        if k:
            bt.predict(0.1)
        bt.update(none, z, R, pose, pose_P, 0.1 * k)
    stopped_growth = 10 * p.stopped_position_sigma ** 2
    assert bt.P[0, 0, 0] == pytest.approx(0.01 + stopped_growth + rate * 1.0, rel=1e-9)
    assert bt.exists[0] and np.allclose(bt.x[0], (1.0, 1.0, 0.0, 0.0))
