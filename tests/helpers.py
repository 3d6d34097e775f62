"""Shared test helpers."""

import math

import numpy as np

import robocup_env
from robocup_env.geometry import wrap_angle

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
#: a global_eye sensor without noise or drop-outs
EXACT_GLOBAL_EYE = {"global_eye.position_sigma": 0.0, "global_eye.heading_sigma": 0.0, "global_eye.dropout": 0.0}
NO_MOTION_NOISE = {"noise.motion_sigma_xy": 0.0, "noise.motion_sigma_theta": 0.0,
                   "noise.odometry_translation": 0.0, "noise.odometry_rotation": 0.0,
                   "robot.kick_direction_sigma": 0.0}


def zero_actions(env):
    return {a: np.zeros(4, dtype=np.float32) for a in env.agents}


def make_env(**overrides):
    return robocup_env.parallel_env(**overrides)




#: reset options of a 3 v 3 scene off every symmetry line of the field (no two landmarks at
#: equal range from a robot), the ball rolling
SCENE = {"poses": {"blue_0": (-3.9, 0.31, 0.2), "blue_1": (-1.2, 1.3, -0.4), "blue_2": (0.7, -0.9, 0.9),
                   "red_0": (3.8, -0.23, 2.9), "red_1": (1.9, 0.55, -2.6), "red_2": (-0.6, -1.7, 1.4)},
         "ball": (0.35, 0.42, 0.3, -0.2)}


def mirrored(scene: dict) -> dict:
    """Reset options of ``scene`` rotated by pi about the centre spot with the colours
    swapped: blue_k stands where red_k stood (rotated) and vice versa."""
    swap = {a: ("red_" if a.startswith("blue") else "blue_") + a.split("_")[1] for a in scene["poses"]}
    poses = {swap[a]: (-x, -y, wrap_angle(t + math.pi)) for a, (x, y, t) in scene["poses"].items()}
    x, y, vx, vy = scene["ball"]
    return {"poses": poses, "ball": (-x, -y, -vx, -vy)}
