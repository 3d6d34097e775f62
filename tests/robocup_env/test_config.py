import math

import pytest

import robocup_env
from robocup_env import FIELD_PRESETS, RoboCupConfig, make_config


def test_defaults_follow_the_domain_numbers():
    c = RoboCupConfig()
    assert c.team_size == 4 and c.field.name == "spl"
    assert (c.field.length, c.field.width) == (9.0, 6.0)
    assert math.isclose(c.camera.fov, math.radians(56))
    assert c.ball.deceleration == 0.3
    assert c.robot.radius == 0.2
    old = FIELD_PRESETS["spl2012"]
    assert (old.length, old.width, old.center_circle_radius, old.penalty_mark_distance) == (6.0, 4.0, 0.6, 1.8)
    assert not old.has_goal_area


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"team_size": 0}, "team_size=0"),
        ({"team_size": 8}, "team_size=8"),
        ({"fov": 0.0}, "camera.fov=0.0"),
        ({"fov": 7.0}, "camera.fov=7.0"),
        ({"camera.fov": float("nan")}, "camera.fov=nan"),
        ({"motion_sigma_xy": -0.1}, "noise.motion_sigma_xy=-0.1"),
        ({"ghost_ball_rate": -1}, "camera.ghost_ball_rate=-1"),
        ({"detection_prob_far": 1.5}, "camera.detection_prob_far=1.5"),
        ({"sensor_mode": "lidar"}, "sensor_mode='lidar'"),
        ({"reward_mode": "dense"}, "rules.reward_mode='dense'"),
        ({"no_such_key": 1}, "unknown key 'no_such_key'"),
        ({"camera.no_such": 1}, "unknown key 'camera.no_such'"),
        ({"field": "spl2050"}, "field='spl2050'"),
        ({"dt": 0}, "dt=0"),
        ({"substeps": 0}, "substeps=0"),
        ({"team_size": 2.5}, "team_size=2.5"),
    ],
)
def test_invalid_config_names_field_and_value(overrides, message):
    with pytest.raises(ValueError) as err:
        robocup_env.parallel_env(**overrides)
    assert message in str(err.value)


def test_ambiguous_flat_key_is_rejected():
    with pytest.raises(ValueError, match="ambiguous"):
        make_config(radius=0.1)  # robot.radius or ball.radius
    assert make_config(**{"ball.radius": 0.04}).ball.radius == 0.04


def test_overrides_in_every_form():
    c = make_config(team_size=5, fov=1.0, field="spl2012", camera={"ball_range": 4.0}, **{"rules.end_on_goal": True})
    assert (c.team_size, c.camera.fov, c.field.name, c.camera.ball_range, c.rules.end_on_goal) == (
        5, 1.0, "spl2012", 4.0, True)
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.team_size = 3  # frozen
