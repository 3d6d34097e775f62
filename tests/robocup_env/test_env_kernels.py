"""The env's step kernels against plain Python/numpy references: the camera candidates
(with the cone pre-test), the kicks, the observation clip-and-cast and the action clip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robocup_env import kernels, make_config
from robocup_env.geometry import wrap_angle
from robocup_env.rules import ball_at_feet


def _candidates_reference(poses, targets, heads, max_range, min_range, not_self, occ_ok, half_fov, radius,
                          p_near, p_far_minus_near, biased, biased_pose):
    """The loop of camera_candidates_into without its pre-test (the code it replaced)."""
    n, out = len(poses), []
    for i in range(n):
        for j in range(len(targets)):
            if 1 <= j <= n and not not_self[i, j - 1]:
                continue
            ox, oy, oth = biased_pose if (biased == i and j >= 1 + n) else poses[i]
            r0, r1 = targets[j, 0] - ox, targets[j, 1] - oy
            d = float(np.hypot(r0, r1))  # C's hypot, as the kernel (Python's math.hypot may differ in the last bit)
            b = math.atan2(r1, r0) - oth
            if not (abs(wrap_angle(b - heads[i])) <= half_fov and min_range[j] <= d <= max_range[j]):
                continue
            dd = max(d, 1e-9)
            u0, u1 = r0 / dd, r1 / dd
            hidden = False
            for k in range(n):
                if occ_ok[j, k] and not_self[i, k]:
                    v0, v1 = poses[k, 0] - ox, poses[k, 1] - oy
                    along, perp = u0 * v0 + u1 * v1, abs(u0 * v1 - u1 * v0)
                    hidden = hidden or (0 < along < d and perp < radius)
            out.append((i, j, d, b, not hidden, p_near + p_far_minus_near * (d / max_range[j])))
    return [np.array(c) for c in zip(*out)]


@pytest.mark.parametrize("biased", [-1, 2])
def test_camera_candidates_equal_the_loop_without_the_pre_test(biased):
    """Random robots and targets, half of them placed exactly on or within 1e-12 rad of the
    cone's edge: the same pairs, distances, bearings and flags, bit for bit."""
    rng = np.random.default_rng(7)
    n, half_fov = 6, 0.5
    poses = np.column_stack([rng.uniform(-4, 4, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    heads = rng.uniform(-1, 1, n)
    targets = [rng.uniform(-5, 5, 2)] + [p[:2] for p in poses]
    for i in range(n):  # on the edge of robot i's cone, and just inside and outside it
        for edge in (half_fov, -half_fov):
            for eps in (0.0, 1e-12, -1e-12):
                a = poses[i, 2] + heads[i] + edge + eps
                r = rng.uniform(0.5, 3)
                targets.append(poses[i, :2] + r * np.array([math.cos(a), math.sin(a)]))
    targets += list(rng.uniform(-5, 5, (30, 2)))
    targets = np.ascontiguousarray(targets, dtype=float)
    T = len(targets)
    max_range, min_range = rng.uniform(3, 8, T), rng.uniform(0, 0.4, T)
    not_self = ~np.eye(n, dtype=bool)
    occ_ok = rng.random((T, n)) < 0.7
    args = (poses, targets, heads, max_range, min_range, not_self, occ_ok, half_fov, 0.15, 0.9, -0.3, biased,
            np.array([1.0, -0.5, 0.3]))
    want = _candidates_reference(*args)
    assert len(want[0]) > 40 and (~want[4]).any()  # the case has pairs, occluded ones among them
    # into the buffers the Sensors keep, holding an earlier frame's values: the first m entries written
    cap = n * T
    bufs = (np.full(cap, 99), np.full(cap, -5), np.full(cap, np.nan), np.full(cap, 7.0), np.ones(cap, dtype=bool),
            np.full(cap, np.inf))
    m = kernels.camera_candidates_into(*args, *bufs)
    assert m == len(want[0]) < cap
    for g, w in zip(bufs, want):
        np.testing.assert_array_equal(g[:m], w)
    assert bufs[0][m:].tolist() == [99] * (cap - m)  # nothing past the pairs touched


def test_kick_impulse_equals_the_loop_over_ball_at_feet():
    """Which kicks reach the ball and their summed velocity change: the same robots and
    bits as a Python loop over :func:`ball_at_feet`."""
    cfg = make_config(team_size=4)
    rc, bc = cfg.robot, cfg.ball
    rng = np.random.default_rng(3)
    reached = 0
    for _ in range(200):
        ball = np.array([*rng.uniform(-0.3, 0.3, 2), 0.1, -0.2])
        poses = np.column_stack([rng.uniform(-0.35, 0.35, (8, 2)), rng.uniform(-np.pi, np.pi, 8)])
        act = rng.uniform(-1, 1, (8, 4))
        z = rng.standard_normal((8, 7))
        total, hit = kernels.kick_impulse(poses, ball, act, z, rc.kick_reach, rc.radius, bc.radius, rc.kick_half_angle,
                                          rc.kick_direction_sigma, rc.kick_speed)
        want_total, want_hit = np.zeros(2), []
        for i in np.nonzero(act[:, 3] > 0)[0]:
            if ball_at_feet(poses[i], ball, rc, bc):
                d = poses[i, 2] + rc.kick_direction_sigma * z[i, 3]
                want_total += act[i, 3] * rc.kick_speed * np.array([math.cos(d), math.sin(d)])
                want_hit.append(i)
        assert hit.tolist() == want_hit
        np.testing.assert_array_equal(total, want_total)
        reached += len(hit)
    assert reached > 20  # the case reaches the ball often


def test_clip_cast_is_numpy_clip_then_float32():
    """NaN stays NaN, infinities go to the bounds, -0.0 clipped at 0.0 becomes 0.0 as in
    ``np.clip``; the float32 copy is ``astype``'s."""
    low = np.array([0.0, -1.0, -np.inf, 0.0])
    high = np.array([1.0, 1.0, np.inf, 0.0])
    obs = np.array([[-0.0, np.nan, 1e40, 0.0], [2.0, -3.0, -np.inf, -0.0], [0.5, 1.0 + 1e-9, 3.25, 5.0]])
    want = np.clip(obs, low, high)
    got32 = kernels.clip_cast(obs, low, high)
    np.testing.assert_array_equal(obs, want)
    assert np.signbit(obs).tolist() == np.signbit(want).tolist()
    assert got32.dtype == np.float32
    np.testing.assert_array_equal(got32, want.astype(np.float32))


def test_clip_actions_names_the_first_bad_row_and_clips_only_finite_actions():
    act = np.array([[0.5, 2.0, -3.0, 1.0], [0.1, -0.2, 0.3, 0.4]])
    assert kernels.clip_actions(act) == -1
    np.testing.assert_array_equal(act, [[0.5, 1.0, -1.0, 1.0], [0.1, -0.2, 0.3, 0.4]])
    bad = np.array([[5.0, 0, 0, 0], [0, np.inf, 0, 0], [np.nan, 0, 0, 0]])
    assert kernels.clip_actions(bad) == 1
    assert bad[0, 0] == 5.0  # nothing clipped when any entry is not finite


def test_gilbert_elliott_flips_each_chain_by_its_state():
    """The numpy form it replaced: flip where (bad and u < p_bg) or (good and u < p_gb)."""
    rng = np.random.default_rng(1)
    bad = rng.random(500) < 0.5
    u = rng.random(500)
    want = bad ^ np.where(bad, u < 0.3, u < 0.05)
    kernels.gilbert_elliott(bad, u, 0.3, 0.05)
    np.testing.assert_array_equal(bad, want)


def test_ball_distances_are_numpys_and_the_nearest_is_argmins():
    rng = np.random.default_rng(2)
    poses = rng.uniform(-4, 4, (9, 3))
    poses[5] = poses[2]  # a tie: the first of equals is the nearest
    ball = np.array([*poses[2, :2] + 0.1, 0.0, 0.0])
    d, nearest = kernels.ball_distances(poses, ball)
    dx, dy = poses[:, 0] - ball[0], poses[:, 1] - ball[1]
    np.testing.assert_array_equal(d, np.sqrt(dx * dx + dy * dy))
    assert nearest == int(np.argmin(d)) == 2


def _convert_reference(layout, rows, observers, forward):
    """The numpy form of the camera-mode frame conversion (ObservationLayout._convert)."""
    from robocup_env.spaces import CameraSlot as C
    out = np.array(rows, dtype=np.float64)
    idx = np.arange(len(layout.agents)) if observers is None else np.asarray(observers, dtype=np.int64)
    flip = layout.flipped[idx]
    r = layout.slots(out, "robot")
    ident = np.rint(r[..., C.IDENT]).astype(np.int64) - 1
    table = layout.rank if forward else layout.order
    r[..., C.IDENT] = np.where(ident >= 0, table[idx[:, None], np.maximum(ident, 0)] + 1, 0.0)
    lm = layout.slots(out, "landmark")
    lid = np.rint(lm[..., C.IDENT]).astype(np.int64) - 1
    swap = flip[:, None] & (lid >= 0)
    lm[..., C.IDENT] = np.where(swap, layout.landmark_mirror[np.maximum(lid, 0)] + 1, lm[..., C.IDENT])
    return out


@pytest.mark.parametrize("frame", ["team", "robot"])
def test_camera_frame_conversion_equals_the_numpy_form(frame):
    """to_field and to_frame of real camera observations (4 v 4, robots and landmarks by id) give the
    numpy form's arrays, whole observations and chosen observers; an identity beyond the
    robots is refused."""
    import robocup_env
    env = robocup_env.parallel_env(team_size=4, observation_frame=frame, camera={"landmark_identity": "id", "robot_identity": "full"})
    env.reset(seed=4)
    layout = env.unwrapped.layout
    rng = np.random.default_rng(4)
    named = swapped = 0
    for _ in range(30):
        obs = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})[0]
        rows = np.stack([obs[a] for a in env.possible_agents]).astype(np.float64)
        field = layout.to_field(rows)
        np.testing.assert_array_equal(field, _convert_reference(layout, rows, None, False))
        np.testing.assert_array_equal(layout.to_frame(field), _convert_reference(layout, field, None, True))
        np.testing.assert_array_equal(layout.to_frame(field), rows)
        np.testing.assert_array_equal(layout.to_field(rows[[5, 1]], [5, 1]), _convert_reference(layout, rows[[5, 1]], [5, 1], False))
        named += int((layout.slots(rows, "robot")[..., 6] > 0).sum())
        swapped += int((layout.slots(rows[4:], "landmark")[..., 6] > 0).sum())
    assert named > 10 and swapped > 10  # robots and red's landmarks were seen
    bad = rows[:1].copy()
    layout.slots(bad, "robot")[0, 0, 6] = 9.0  # robot 9 of 8
    with pytest.raises(ValueError, match="identity is larger than the number of robots"):
        layout.to_field(bad, [0])


@pytest.mark.parametrize("mode", ["camera", "global_eye"])
def test_frame_conversion_refuses_rows_and_observers_it_cannot_index(mode):
    """The conversion's kernel indexes rows and observers unchecked, so the layout refuses
    (as numpy's indexing did) an observer outside the agents, one observer too few, and
    rows of the wrong width, naming the value."""
    import robocup_env
    env = robocup_env.parallel_env(team_size=2, observation_frame="team", sensor_mode=mode)
    env.reset(seed=1)
    layout = env.unwrapped.layout
    rows = np.zeros((2, layout.size))
    np.testing.assert_array_equal(layout.to_field(rows, [3, 0]), layout.to_field(rows[[1, 0]], [0, 3])[[1, 0]])
    with pytest.raises(ValueError, match=r"observers \[0, 4\] are not agent indices in \[0, 4\)"):
        layout.to_field(rows, [0, 4])
    with pytest.raises(ValueError, match=r"observers \[-1, 0\] are not agent indices"):
        layout.to_frame(rows, [-1, 0])
    with pytest.raises(ValueError, match=r"observers have shape \(1,\), expected one agent index per row \(2,\)"):
        layout.to_field(rows, [0])
    with pytest.raises(ValueError, match=r"observers have shape \(4,\), expected .* \(2,\)"):
        layout.to_frame(rows)  # the default observers: every agent
    with pytest.raises(ValueError, match=rf"observation rows have shape \(2, {layout.size - 1}\), expected \(k, {layout.size}\)"):
        layout.to_field(rows[:, 1:], [0, 1])


def _global_eye_reference(layout, obs, poses, ball, keep, z, ps, hs, biased, biased_pose, ghost, spot):
    """The numpy form of the global-eye slots (Sensors._global_eye before its kernel)."""
    from robocup_env.spaces import HEADER, SLOT_WIDTH
    from robocup_env.spaces import GlobalSlot as G
    n = len(poses)
    xy, var_xy = slice(G.X, G.Y + 1), slice(G.VAR_X, G.VAR_Y + 1)
    b = layout.slots(obs, "ball")[:, 0]
    b[:, G.SEEN] = keep[:, 0]
    b[:, xy] = ball[None, :2] + ps * z[:, 0, :2]
    b[:, var_xy] = ps ** 2
    r = layout.slots(obs, "robot")
    r[..., G.SEEN] = keep[:, 1:]
    r[..., xy] = poses[None, :, :2] + ps * z[:, 1:, :2]
    r[..., G.THETA] = wrap_angle(poses[None, :, 2] + hs * z[:, 1:, 2])
    r[..., var_xy] = ps ** 2
    r[..., G.VAR_THETA] = hs ** 2
    r[..., G.IDENT] = np.arange(n) + 1.0
    if biased >= 0:
        r[biased, biased, xy] = biased_pose[:2] + ps * z[biased, 1 + biased, :2]
        r[biased, biased, G.THETA] = wrap_angle(float(biased_pose[2] + hs * z[biased, 1 + biased, 2]))
    if ghost >= 0:
        b[ghost, G.SEEN] = 1.0
        b[ghost, xy] = spot + ps * z[ghost, 0, :2]
    slots = obs[:, len(HEADER):].reshape(n, -1, SLOT_WIDTH)
    slots *= slots[..., G.SEEN, None]
    return obs


@pytest.mark.parametrize("faults", [(-1, -1), (2, -1), (-1, 4), (1, 1)])
def test_global_eye_fill_equals_the_numpy_form(faults):
    """The slots, the misled robot's own pose and the ghost ball, bit for bit (signs of
    zero included: unseen slots are products with 0.0)."""
    import robocup_env
    from robocup_env.spaces import HEADER, ObservationLayout
    env = robocup_env.parallel_env(team_size=3, sensor_mode="global_eye")
    layout: ObservationLayout = env.unwrapped.layout
    rng = np.random.default_rng(9)
    n = 6
    poses = np.column_stack([rng.uniform(-4, 4, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    ball = np.array([0.3, -1.2, 0.5, 0.0])
    keep, z = rng.random((n, 1 + n)) >= 0.3, rng.standard_normal((n, 1 + n, 3))
    biased, ghost = faults
    bp, spot = np.array([1.0, 2.0, 3.1]), np.array([-2.0, 0.5])
    want = _global_eye_reference(layout, np.zeros((n, layout.size)), poses, ball, keep, z, 0.05, 0.02, biased, bp,
                                 ghost, spot)
    got = np.zeros((n, layout.size))
    kernels.global_eye_fill(got, len(HEADER), layout.section_start["ball"], layout.section_start["robot"], keep, z,
                            ball, poses, 0.05, 0.02, biased, bp if biased >= 0 else np.zeros(3), ghost,
                            spot if ghost >= 0 else np.zeros(3))
    np.testing.assert_array_equal(got, want)
    assert np.signbit(got).tolist() == np.signbit(want).tolist() and np.signbit(want).any()
