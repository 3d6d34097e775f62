"""Every wrapper runs a short episode under unusual configurations and keeps its contract."""

import numpy as np
import pytest

import robocup_env
from estimators import EKFBelief, MeanFusionBelief, OracleBelief
from estimators.ball import BallParams
from estimators.localization import LocalizerParams
from estimators.tracks import TrackerParams

COMBOS = [
    {"team_size": 7},
    {"team_size": 1, "field": "spl2012"},
    {"camera_period": 3},
    {"head_mode": "scan"},
    {"robot_identity": "none"},
    {"robot_identity": "full", "landmark_identity": "type"},
    {"sensor_mode": "global_eye", "team_size": 7},
    {"substeps": 1},
    {"reward_mode": "shaped", "end_on_goal": True},
    {"camera.max_robot_detections": 2, "camera.max_landmark_detections": 3, "camera.max_ball_detections": 1},
    {"global_eye.dropout": 1.0, "sensor_mode": "global_eye"},
    {"camera.detection_prob_near": 0.0, "camera.detection_prob_far": 0.0},
]


@pytest.mark.slow
@pytest.mark.parametrize("wrapper", [EKFBelief, MeanFusionBelief, OracleBelief])
@pytest.mark.parametrize("overrides", COMBOS, ids=[",".join(sorted(c)) for c in COMBOS])
def test_wrapper_runs_under_config(wrapper, overrides):
    env = wrapper(robocup_env.parallel_env(max_cycles=100, **overrides))
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        obs, *_ = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
        steps += 1
    assert steps >= 1
    for a in env.possible_agents:
        assert env.observation_space(a).contains(obs[a])
        b = env.belief(a)
        assert np.isfinite(b.self_pose.mean).all() and np.isfinite(b.self_pose.cov).all()
        assert b.self_pose.cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(b.self_pose.cov) >= -1e-12)
    if overrides.get("camera.detection_prob_near") == 0.0 and wrapper is not OracleBelief:
        # a blind robot only dead-reckons: no ball beyond its kick-off knowledge, no tracks
        assert all(not env.belief(a).opponents for a in env.possible_agents)


@pytest.mark.parametrize("make, message", [
    (lambda: BallParams(gate=-1.0), "invalid BallParams: gate=-1.0 (must be > 0)"),
    (lambda: BallParams(confirm_hits=1.5), "invalid BallParams: confirm_hits=1.5 (must be an integer)"),
    (lambda: BallParams(field_half_extent=(5.0,)), "invalid BallParams: field_half_extent=(5.0,) (must be 2 numbers"),
    (lambda: LocalizerParams(lost_fraction=2.0), "invalid LocalizerParams: lost_fraction=2.0 (must lie in [0, 1])"),
    (lambda: LocalizerParams(max_sigma=(1.0, 2.0)), "invalid LocalizerParams: max_sigma=(1.0, 2.0) (must be 3 numbers"),
    (lambda: LocalizerParams(odometry_rotation=-0.1), "invalid LocalizerParams: odometry_rotation=-0.1 (must be >= 0)"),
    (lambda: TrackerParams(walk_speed=float("nan")), "invalid TrackerParams: walk_speed=nan (must be finite)"),
    (lambda: TrackerParams(max_age=float("inf")), "invalid TrackerParams: max_age=inf (must be finite)"),
])
def test_bad_tuning_is_refused_naming_class_field_and_value(make, message):
    with pytest.raises(ValueError) as err:
        make()
    assert message in str(err.value)


def test_tuning_accepts_numpy_numbers_and_an_infinite_name_distance():
    assert TrackerParams(max_misses=np.int64(4), name_distance=float("inf")).max_misses == 4
    assert BallParams(gate=np.float64(9.0)).gate == 9.0
    with pytest.raises(TypeError, match=r"invalid TrackerParams: max_age='6' \(must be a number\)"):
        TrackerParams(max_age="6")


@pytest.mark.parametrize("wrapper", [EKFBelief, MeanFusionBelief, OracleBelief])
def test_wrappers_refuse_an_env_that_is_not_robocup(wrapper):
    from benchmarks.throughput import simple_tag
    with pytest.raises(TypeError, match=f"{wrapper.__name__} wraps a robocup_env parallel env.*got raw_env"):
        wrapper(simple_tag().parallel_env())
