import numpy as np

import robocup_env
from robocup_env.render import BALL, BLUE, CARPET, RED, WHITE


def count(frame, color):
    return int(np.all(frame == np.array(color, np.uint8), axis=-1).sum())


def test_rgb_array_frame_shows_the_field():
    env = robocup_env.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    fc = env.config.field
    scale = env._renderer.scale
    assert frame.shape == (round(2 * fc.carpet_half_width * scale) + 36, round(2 * fc.carpet_half_length * scale), 3)
    assert frame.dtype == np.uint8
    assert count(frame, CARPET) > 0.3 * frame.shape[0] * frame.shape[1]
    assert count(frame, WHITE) > 2000  # lines
    assert count(frame, BLUE) > 500 and count(frame, RED) > 500  # robots
    assert count(frame, BALL) > 10
    # the centre spot pixel row of the halfway line is white
    cy = 36 + round(fc.carpet_half_width * scale)
    cx = round(fc.carpet_half_length * scale)
    assert (frame[cy - 60:cy - 50, cx - 1:cx + 2] == WHITE).all(axis=-1).any()
    env.close()


def test_frames_change_as_robots_move_and_overlay_hook_draws():
    env = robocup_env.parallel_env(render_mode="rgb_array", team_size=2)
    env.reset(seed=0)
    before = env.render()
    for _ in range(10):
        env.step({a: np.array([1, 0, 0.5, 0], np.float32) for a in env.agents})
    after = env.render()
    assert (before != after).any(axis=-1).sum() > 500
    marker = (255, 0, 255)
    env.add_overlay(lambda canvas: canvas.ellipse(np.zeros(2), np.diag([0.25, 0.04]), marker))
    with_overlay = env.render()
    assert count(with_overlay, marker) > 50
    env.clear_overlays()
    assert count(env.render(), marker) == 0


def test_human_mode_opens_a_window_and_returns_none():
    env = robocup_env.parallel_env(render_mode="human", team_size=1)
    env.reset(seed=0)
    assert env.render() is None
    env.close()


def test_render_without_mode_warns_and_returns_none():
    import warnings
    env = robocup_env.parallel_env()
    env.reset(seed=0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert env.render() is None
    assert any("render_mode" in str(x.message) for x in w)
