"""Shared test helpers."""

import numpy as np

import robocup_env

#: a camera with no noise, certain detection and no ghosts, for geometric tests
EXACT_CAMERA = {
    "camera.radial_angle_sigma": 0.0,
    "camera.bearing_sigma_walking": 0.0,
    "camera.bearing_sigma_standing": 0.0,
    "camera.detection_prob_near": 1.0,
    "camera.detection_prob_far": 1.0,
    "camera.ghost_ball_rate": 0.0,
    "camera.ghost_robot_rate": 0.0,
}
NO_MOTION_NOISE = {"noise.motion_sigma_xy": 0.0, "noise.motion_sigma_theta": 0.0,
                   "noise.odometry_translation": 0.0, "noise.odometry_rotation": 0.0,
                   "robot.kick_direction_sigma": 0.0}


def zero_actions(env):
    return {a: np.zeros(4, dtype=np.float32) for a in env.agents}


def make_env(**overrides):
    return robocup_env.parallel_env(**overrides)


