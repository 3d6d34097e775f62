"""Belief vectors: frames, scaling, bounds and the unknown-velocity flag."""

import math

import numpy as np
import pytest
from helpers import EXACT_CAMERA, SCENE, mirrored

import robocup_env
from estimators import EKFBelief, MeanFusionBelief, OracleBelief
from estimators.belief import Belief, BeliefLayout, Estimate

STILL = np.zeros(4, np.float32)
#: a camera with certain detections, no ghosts and tiny noise (the filters need some)
NEAR_EXACT = {**EXACT_CAMERA, "camera.radial_angle_sigma": 1e-6, "camera.bearing_sigma_walking": 1e-5,
              "camera.bearing_sigma_standing": 1e-5}


def _vectors(wrapper, scene, steps=0, **overrides):
    """The belief vectors after ``steps`` steps of standing still in ``scene``."""
    env = wrapper(robocup_env.parallel_env(team_size=3, **overrides))
    obs, _ = env.reset(seed=0, options=scene)
    for _ in range(steps):
        obs, *_ = env.step({a: STILL for a in env.agents})
    return env, obs


@pytest.mark.parametrize("frame", ["team", "robot"])
@pytest.mark.parametrize("wrapper", [OracleBelief, EKFBelief])
def test_a_red_robots_belief_vector_equals_the_mirrored_blue_robots(frame, wrapper):
    env, obs = _vectors(wrapper, SCENE, 3, observation_frame=frame, **NEAR_EXACT)
    _, mob = _vectors(wrapper, mirrored(SCENE), 3, observation_frame=frame, **NEAR_EXACT)
    assert all(env.observation_space(a).contains(v) for a, v in {**obs, **mob}.items())  # finite, inside
    assert sum(obs[a][env.layout.index("ball.known")] for a in obs) >= 2  # the ball is in the vectors
    tol = 1e-5 if wrapper is OracleBelief else 1e-3  # the filters' velocity from 3 frames is round-off sensitive
    for k in range(3):
        np.testing.assert_allclose(obs[f"red_{k}"], mob[f"blue_{k}"], atol=tol, err_msg=f"red_{k}")
        np.testing.assert_allclose(obs[f"blue_{k}"], mob[f"red_{k}"], atol=tol, err_msg=f"blue_{k}")
    _, fob = _vectors(wrapper, SCENE, 3, **NEAR_EXACT)
    _, fmob = _vectors(wrapper, mirrored(SCENE), 3, **NEAR_EXACT)
    assert not np.allclose(fob["red_0"], fmob["blue_0"], atol=1e-3)  # the field frame tells the sides apart


def _moved(scene: dict, phi: float, shift: tuple[float, float]) -> dict:
    """``scene`` rotated by ``phi`` about the centre spot, then shifted (a rigid motion)."""
    c, s = math.cos(phi), math.sin(phi)

    def move(x, y):
        return c * x - s * y + shift[0], s * x + c * y + shift[1]

    poses = {a: (*move(x, y), t + phi) for a, (x, y, t) in scene["poses"].items()}
    x, y, vx, vy = scene["ball"]
    return {"poses": poses, "ball": (*move(x, y), c * vx - s * vy, s * vx + c * vy)}


def test_robot_frame_vectors_are_invariant_to_a_rigid_motion_of_the_scene_but_the_goal():
    compact = {"poses": {a: (0.5 * x, 0.6 * y, t) for a, (x, y, t) in SCENE["poses"].items()}, "ball": SCENE["ball"]}
    env, obs = _vectors(OracleBelief, compact, observation_frame="robot")
    _, mob = _vectors(OracleBelief, _moved(compact, 0.7, (0.4, -0.3)), observation_frame="robot")
    lay = env.layout
    moving = [i for i, n in enumerate(lay.names) if n.split(".")[0] in ("self", "goal") and n != "self.age"
              and not n.startswith(("self.sd", "self.r_"))]
    fixed = np.setdiff1d(np.arange(lay.size), moving)
    for a in env.possible_agents:
        np.testing.assert_allclose(obs[a][fixed], mob[a][fixed], atol=1e-5, err_msg=a)
        assert not np.allclose(obs[a][moving], mob[a][moving], atol=1e-2)  # heading and the goal move with the robot


def test_robot_frame_puts_the_opponent_goal_where_the_robot_sees_it():
    scene = {"poses": {"blue_0": (0.0, 1.0, 0.0), "red_0": (0.0, -1.0, 0.0)}, "ball": (1.0, 1.0)}
    env = OracleBelief(robocup_env.parallel_env(team_size=1, observation_frame="robot"))
    obs, _ = env.reset(seed=0, options=scene)
    lay, p = env.layout, env.config.field.carpet_half_length
    g = [lay.index(f"goal.{f}") for f in ("goal_x", "goal_y", "post_left_x", "post_left_y", "post_right_x", "post_right_y")]
    # blue faces the red goal (+x): ahead, 1 m to its right; the left post is the one at field +y
    np.testing.assert_allclose(obs["blue_0"][g] * p, [4.5, -1.0, 4.5, -0.2, 4.5, -1.8], atol=1e-5)
    # red faces +x too, away from the blue goal (-x): behind it, the left post (field -y) on its left
    np.testing.assert_allclose(obs["red_0"][g] * p, [-4.5, 1.0, -4.5, 0.2, -4.5, 1.8], atol=1e-5)
    heading = [lay.index("self.cos"), lay.index("self.sin")]
    np.testing.assert_allclose(obs["blue_0"][heading], [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs["red_0"][heading], [-1.0, 0.0], atol=1e-6)  # team frame: red faces its own goal
    ball = [lay.index("ball.x"), lay.index("ball.y")]
    np.testing.assert_allclose(obs["blue_0"][ball] * p, [1.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(obs["red_0"][ball] * p, [1.0, 2.0], atol=1e-5)


def _layout(frame="field", **overrides):
    cfg = robocup_env.RoboCupConfig(observation_frame=frame, **overrides)
    return BeliefLayout(cfg, [f"{t}_{i}" for t in ("blue", "red") for i in range(cfg.team_size)])


def test_scaling_standard_deviations_correlations_and_saturated_ages():
    lay = _layout()
    cov3 = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.01]])
    cov4 = np.diag([0.25, 0.16, 4.0, 1.0])
    cov4[0, 2] = cov4[2, 0] = 0.5  # x-vx correlation 0.5
    b = Belief("blue_1", 1.0, Estimate(np.array([2.6, -1.3, 0.5]), cov3, 42.0),
               Estimate(np.array([9.0, 0.5, 1.5, -30.0]), cov4, 3.0),
               {"blue_2": Estimate(np.zeros(2), np.eye(2) * 100.0, 0.5)})
    v = dict(zip(lay.names, lay.encode(b)))
    assert v["self.x"] == pytest.approx(0.5) and v["self.y"] == pytest.approx(-0.25)
    assert (v["self.cos"], v["self.sin"]) == pytest.approx((math.cos(0.5), math.sin(0.5)))
    assert v["self.sd_x"] == pytest.approx(0.2 / 5.2) and v["self.sd_theta"] == pytest.approx(0.1 / math.pi)
    assert v["self.r_xy"] == pytest.approx(0.01 / (0.2 * 0.3)) and v["self.age"] == 1.0  # 42 s saturates at 10 s
    assert v["ball.x"] == 1.0  # 9 m lies off the carpet: clipped to its edge (5.2 m)
    assert v["ball.vx"] == pytest.approx(0.5) and v["ball.vy"] == -2.0  # / 3 m/s, clipped at 2
    assert v["ball.sd_vx"] == pytest.approx(2.0 / 3.0) and v["ball.r_xvx"] == pytest.approx(0.5)
    assert v["ball.velocity_known"] == 1.0 and v["ball.age"] == pytest.approx(0.3)
    assert v["mate1.present"] == 1.0 and v["mate1.sd_x"] == 1.0 and v["mate0.present"] == 0.0  # 10 m sd: clipped
    assert lay.space().contains(lay.encode(b))
    both = lay.encode_many([b, Belief("red_0", 1.0, Estimate(np.zeros(3), np.eye(3)), None)])
    np.testing.assert_array_equal(both[0], lay.encode(b))
    assert both.shape == (2, lay.size) and not both[1, lay.index("ball.known"):].any()
    assert lay.encode_many([]).shape == (0, lay.size)


def test_every_belief_space_is_finite_and_about_unit_scale():
    for frame in ("field", "team", "robot"):
        sp = _layout(frame).space()
        assert np.isfinite(sp.low).all() and np.isfinite(sp.high).all() and (sp.high > sp.low).all()
        assert sp.low.min() >= -2.5 and sp.high.max() <= 2.5
    with pytest.raises(ValueError, match=r"no belief vector entry 'ball.z'"):
        _layout().index("ball.z")


def test_the_mean_baseline_says_its_ball_velocity_is_unknown():
    env = MeanFusionBelief(robocup_env.parallel_env(team_size=2, **NEAR_EXACT))
    obs, _ = env.reset(seed=0, options={"ball": (1.0, 0.2)})
    lay = env.layout
    known = [a for a in env.possible_agents if env.belief(a).ball is not None]
    assert known
    for a in known:
        ball = env.belief(a).ball
        assert np.isinf(np.diag(ball.cov)[2:]).all() and np.isfinite(ball.cov[:2, :2]).all()
        v = dict(zip(lay.names, obs[a]))
        assert v["ball.known"] == 1.0 and v["ball.velocity_known"] == 0.0
        assert all(v[f"ball.{f}"] == 0.0 for f in ("vx", "vy", "sd_vx", "sd_vy", "r_xvx", "r_yvy", "r_vxvy"))
        assert v["ball.sd_x"] > 0
    ekf = EKFBelief(robocup_env.parallel_env(team_size=2, **NEAR_EXACT))
    eobs, _ = ekf.reset(seed=0, options={"ball": (1.0, 0.2)})
    assert all(eobs[a][lay.index("ball.velocity_known")] == 1.0 for a in ekf.possible_agents if ekf.belief(a).ball)


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_the_frame_changes_the_vectors_not_the_estimates(mode):
    runs = {}
    for frame in ("field", "team", "robot"):
        env = EKFBelief(robocup_env.parallel_env(team_size=2, sensor_mode=mode, observation_frame=frame))
        env.reset(seed=3)
        rng = np.random.default_rng(1)
        for _ in range(30):
            env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        runs[frame] = {a: env.belief(a) for a in env.possible_agents}
    for frame in ("team", "robot"):
        for a, b in runs[frame].items():
            ref = runs["field"][a]
            # camera: ranges and bearings do not change with the frame, so the estimates are
            # bit-identical; global_eye: red's headings are rounded once more to float32
            tol = 0 if mode == "camera" else 1e-4
            np.testing.assert_allclose(b.self_pose.mean, ref.self_pose.mean, atol=tol, rtol=0)
            np.testing.assert_allclose(b.self_pose.cov, ref.self_pose.cov, atol=tol, rtol=0)
            assert (b.ball is None) == (ref.ball is None)


@pytest.mark.parametrize("frame", ["field", "robot"])
def test_supersuit_normalize_obs_accepts_raw_and_belief_spaces(frame):
    import supersuit

    for env in (robocup_env.parallel_env(team_size=2, max_cycles=30, observation_frame=frame),
                EKFBelief(robocup_env.parallel_env(team_size=2, max_cycles=30, observation_frame=frame))):
        wrapped = supersuit.normalize_obs_v0(env, env_min=-1.0, env_max=1.0)
        obs, _ = wrapped.reset(seed=0)
        rng = np.random.default_rng(0)
        while wrapped.agents:
            for a, v in obs.items():
                assert np.isfinite(v).all() and v.min() >= -1.0 and v.max() <= 1.0, (a, v.min(), v.max())
            obs, *_ = wrapped.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in wrapped.agents})
