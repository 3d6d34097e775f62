"""Every wrapper runs a short episode under unusual configurations and keeps its contract."""

import numpy as np
import pytest

import robocup_env
from estimators import EKFBelief, MeanFusionBelief, OracleBelief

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
