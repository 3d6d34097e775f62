"""The EKF's and the mean baseline's per-step kernels against their Python forms, bit for bit."""

import copy

import numpy as np
import oracles
import pytest

import robocup_env
from estimators import EKFBelief, MeanFusionBelief, kernels, mean_stages, stages
from estimators.ball import BallParams, BallTracker
from estimators.percepts import Percepts
from estimators.tracks import TrackBank


def _mean_rows_inputs(gen, n, clusters, anonymous):
    """Random rows of ``mean_fusion`` for ``n`` robots (two teams) and a teammate memory."""
    signs = np.where(np.arange(n) < n // 2, 1, -1)
    g_mean = gen.uniform(-4, 4, (clusters, 2))
    A = gen.normal(size=(clusters, 2, 2)) * 0.1
    g_cov = A @ A.swapaxes(-1, -2)
    owner, group, kind, ident = [], [], [], []
    for me in range(n):
        mates = [j for j in range(n) if signs[j] == signs[me] and j != me]
        for g in gen.permutation(clusters)[:gen.integers(0, clusters + 1)]:
            k = int(gen.choice([1, 2, 3], p=[0.4, 0.2, 0.4] if not anonymous else [0.2, 0.0, 0.8]))
            owner.append(me)
            group.append(int(g))
            kind.append(k)
            ident.append(int(gen.choice(mates + [me])) if k == 2 else -1)  # a name may repeat, or be the robot itself
    last = gen.uniform(-4, 4, (n, n, 2))
    order = np.zeros((n, n), dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    for me in range(n):
        mates = [j for j in range(n) if signs[j] == signs[me] and j != me]
        known = list(gen.permutation(mates)[:gen.integers(0, len(mates) + 1)])
        order[me, :len(known)] = known
        count[me] = len(known)
    i = np.int64
    return (np.array(owner, dtype=i), np.array(group, dtype=i), np.array(kind, dtype=i), np.array(ident, dtype=i), g_mean,
            g_cov, last, order, count)


@pytest.mark.parametrize("n, clusters, anonymous", [(2, 2, False), (8, 6, False), (8, 9, True), (12, 8, True)])
def test_mean_rows_equal_the_python_form(n, clusters, anonymous):
    """Named, anonymous and repeated teammates, more free names than clusters and the
    reverse, far clusters left unnamed; the memory tables change alike. More than 8
    anonymous clusters of one robot: the kernel declines and changes nothing."""
    gen = np.random.default_rng(n + clusters)
    unnamed = named = declined = 0  # anonymous clusters given a name / left unnamed; kernel calls declined
    for _ in range(30):
        args = _mean_rows_inputs(gen, n, clusters, anonymous)
        a = [x.copy() for x in args]
        b = [x.copy() for x in args]
        got = mean_stages.mean_rows(*a, 1.5)
        want = mean_stages.mean_rows_python(*b, 1.5)
        owner, kind, ident = args[0], args[2], args[3]
        if not got[0]:
            declined += 1
            assert np.bincount(owner[kind == 3], minlength=n).max() > 8
            assert all(np.array_equal(x, y) for x, y in zip(a, args))
            continue
        for x, y in zip(got, want):
            np.testing.assert_array_equal(x, y)
        for x, y in zip(a[6:], b[6:]):
            np.testing.assert_array_equal(x, y)
        given = int((got[3] >= 0).sum()) - len({(o, j) for o, k, j in zip(owner, kind, ident) if k == 2 and o != j})
        named += given
        unnamed += int((kind == 3).sum()) - given
        assert not (got[3] == got[1]).any()  # a robot never names itself
    assert (named > 0 and unnamed > 0) or n == 2
    assert (declined > 0) == (clusters > 8) and declined < 30


def _state(obj):
    """The filter arrays of ``obj`` (not the stage kernels' per-frame arguments)."""
    return {k: v.copy() for k, v in vars(obj).items() if isinstance(v, np.ndarray) and not k.endswith(("_floats", "_ints"))}


def _assert_same(a, b):
    sa, sb = _state(a), _state(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)


@pytest.mark.parametrize("overrides, kidnap", [({}, False), ({"landmark_identity": "type", "robot_identity": "full"}, True)])
def test_stage_kernels_equal_the_python_stages(overrides, kidnap):
    """In a 4 v 4 match (random walks; with landmarks by type, a kidnapped robot that
    re-localises), each camera frame's stages through the kernels of estimators.stages and
    through the Python calls they replaced (tests/oracles.py) leave the same filters; the
    snapshot's track rows equal their numpy form."""
    env = EKFBelief(robocup_env.parallel_env(team_size=4, **overrides))
    env.reset(seed=9)
    gen = np.random.default_rng(9)
    relocalised = confirmed = 0
    for step in range(120):
        acts = {a: gen.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        obs, _, _, _, infos = env.env.step(acts)
        if kidnap and step == 40:  # the robot is carried away: its odometry does not know
            env.unwrapped.teleport(env.possible_agents[0], (-2.0, 1.5, 2.5))
        pc = env._percepts(obs)
        env._predict(pc, infos[env.possible_agents[0]], acts)
        loc, cam = env.localizer, env.config.camera
        twin = copy.deepcopy(loc)
        loc.update(pc)
        oracles.localizer_update(twin, pc)
        _assert_same(loc, twin)
        relocalised += int(loc.reinitialised.sum())
        balls, twin = env.balls, copy.deepcopy(env.balls)
        args = (loc.x, loc.P, pc.head_yaw, env.tracks.mean, env.tracks.alive, env._expected_view())
        balls.update_camera(pc.ball_seen, pc.ball_z, pc.ball_var, loc.x, loc.P, pc.time, *args[2:])
        oracles.ball_update_camera(twin, pc, loc.x, loc.P, *args[2:])
        _assert_same(balls, twin)
        tracks, twin = env.tracks, copy.deepcopy(env.tracks)
        tracks.update_camera(loc.x, loc.P, pc.rb_seen, pc.rb_z, pc.rb_var, pc.rb_team, pc.rb_ident, pc.head_yaw, cam.fov,
                             cam.robot_range)
        oracles.tracks_update_camera(twin, loc.x, loc.P, pc, cam.fov, cam.robot_range)
        _assert_same(tracks, twin)
        confirmed += int(tracks.confirmed.sum())
        tb = tracks  # the snapshot's rows against the numpy form they replaced
        keep = tb.alive & tb.confirmed & (((tb.team > 0) & (tb.ident >= 0)) | (tb.team <= 0))
        owner, k = np.nonzero(keep)
        want = (owner, tb.team[owner, k], tb.ident[owner, k], tb.mean[owner, k], tb.cov[owner, k], tb.age[owner, k])
        for x, y in zip(stages.picture_rows(tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, tb.age), want):
            np.testing.assert_array_equal(x, y)
    assert confirmed > 0 and (relocalised > 0) == kidnap


def test_track_conflicts_beyond_the_compiled_assignment_take_scipys_path():
    """Nine live tracks and nine detections of one observer, all gated against each other:
    assign_tracks declines and the track bank's update takes the Python path."""
    bank = TrackBank(2, 12, np.array([1, -1]))
    gen = np.random.default_rng(4)
    poses, pose_P = np.zeros((2, 3)), np.tile(np.eye(3) * 1e-4, (2, 1, 1))
    z = np.zeros((2, 10, 2))
    z[0, :9, 0], z[0, :9, 1] = 2.0 + gen.uniform(0, 0.05, 9), gen.uniform(-0.02, 0.02, 9)
    var = np.full((2, 10, 2), 1e-3)
    seen = np.zeros((2, 10), dtype=bool)
    seen[0, :9] = True
    teams, idents = np.zeros((2, 10), dtype=np.int64), np.full((2, 10), -1, dtype=np.int64)
    for _ in range(2):  # the first frame makes the nine tracks, the second competes for them
        twin = copy.deepcopy(bank)
        pc = Percepts(0.0, np.zeros((2, 3)), np.zeros(2), "camera", rb_seen=seen, rb_z=z, rb_var=var, rb_team=teams,
                      rb_ident=idents)
        bank.update_camera(poses, pose_P, seen, z, var, teams, idents, pc.head_yaw, 1.0, 5.0)
        oracles.tracks_update_camera(twin, poses, pose_P, pc, 1.0, 5.0)
        _assert_same(bank, twin)
    from estimators.models import batch_detection_to_field
    pts, C = batch_detection_to_field(poses, pose_P, z, var)
    oi, ki, sj, d2, shared = kernels.tracks_gate(bank.alive, bank.mean, bank.cov * 0 + 1.0, bank.team, bank.ident, seen,
                                                 pts, C, teams, idents, 13.8)
    assert shared.all() and len(oi) == 81
    assert not stages.assign_tracks(oi, ki, sj, d2, shared)[0]


def test_ball_motion_equals_the_python_calls():
    """Balls at the robots' feet (kicked, or not: commands of 0 and above 1, behind the
    robot, beyond reach), touched by tracked robots: own_kicks equals the Python loop and
    ball_motion equals contact + kicks + BallTracker.predict."""
    config = robocup_env.RoboCupConfig(team_size=4)
    rc = config.robot
    model = np.array([rc.radius, config.ball.radius, rc.kick_reach, rc.kick_half_angle, rc.kick_speed])
    gen = np.random.default_rng(12)
    kicked = 0
    for _ in range(40):
        n = 8
        poses = np.column_stack([gen.uniform(-4, 4, (n, 2)), gen.uniform(-np.pi, np.pi, n)])
        reach = gen.uniform(0.2, 0.45, n)
        off = gen.uniform(-1.0, 1.0, n) + poses[:, 2]
        x = np.zeros((n, 4))
        x[:, 0], x[:, 1] = poses[:, 0] + reach * np.cos(off), poses[:, 1] + reach * np.sin(off)
        x[:, 2:] = gen.normal(0, 0.5, (n, 2))
        A = gen.normal(size=(n, 4, 4)) * 0.1
        P = A @ A.swapaxes(-1, -2) + 1e-4 * np.eye(4)
        exists = gen.random(n) < 0.8
        cmd = np.where(gen.random(n) < 0.7, gen.uniform(-0.5, 1.5, n), 0.0)
        got = stages.own_kicks(cmd, np.ascontiguousarray(x[:, :2]), exists, poses, model)
        want = oracles.own_kicks(config, poses, x[:, :2], exists, cmd)
        np.testing.assert_array_equal(got, want)
        kicked += int((got != 0).any(axis=1).sum())
        tracks = TrackBank(n, 6, np.where(np.arange(n) < 4, 1, -1))
        tracks.alive[:, :3] = True
        tracks.mean[:] = x[:, None, :2] + gen.normal(0, 0.6, (n, 6, 2))
        mine, twin = BallTracker(n, BallParams()), BallTracker(n, BallParams())
        for b in (mine, twin):
            b.x, b.P, b.exists, b.age = x.copy(), P.copy(), exists.copy(), np.full(n, 0.5)
        mine.predict_among(0.05, poses, tracks.mean, tracks.cov, tracks.alive, cmd, model)
        contact = kernels.ball_contact(twin.x, poses, tracks.mean, tracks.cov, tracks.alive, BallParams().contact_distance)
        twin.predict(0.05, contact=contact, kick=oracles.own_kicks(config, poses, twin.x[:, :2], twin.exists, cmd))
        _assert_same(mine, twin)
    assert kicked > 20


@pytest.mark.parametrize("balls", [True, False])
def test_predict_filters_equals_the_three_predictions(balls):
    """EKFBelief's one prediction call against SelfLocalizer.predict, BallTracker.predict_among
    and TrackBank.predict in turn (the ball among the predicted poses), on a match's filters
    mid-game (with ball estimates, kicks commanded) and with no ball estimate at all."""
    env = EKFBelief(robocup_env.parallel_env(team_size=4))
    env.reset(seed=2)
    gen = np.random.default_rng(2)
    for _ in range(25):
        env.step({a: gen.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
    if not balls:
        env.balls.exists[:] = False
    assert env.balls.exists.any() == balls and env.tracks.alive.any()
    n, dt = len(env.possible_agents), env.config.dt
    odo = np.ascontiguousarray(gen.normal(0, 0.02, (n, 3)))
    cmd = gen.uniform(0, 1, n)
    loc, bt, tb = copy.deepcopy(env.localizer), copy.deepcopy(env.balls), copy.deepcopy(env.tracks)
    ball_before, cov_before = env.balls.P.copy(), env.tracks.cov.copy()
    stages.predict_filters(*env.localizer.prediction_args(odo, dt),
                           *env.balls.motion_args(dt, env.localizer.x, env.tracks.mean, env.tracks.cov, env.tracks.alive,
                                                  cmd, env._kick_model),
                           *env.tracks.prediction_args(dt))
    loc.predict(odo, dt)
    bt.predict_among(dt, loc.x, tb.mean, tb.cov, tb.alive, cmd, env._kick_model)
    tb.predict(dt)
    for got, want in ((env.localizer, loc), (env.balls, bt), (env.tracks, tb)):
        for name in ("x", "P", "age", "exists", "mean", "cov", "alive"):
            if hasattr(want, name):
                np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert not np.array_equal(env.tracks.cov, cov_before)  # every part predicted
    assert np.array_equal(env.balls.P, ball_before) != balls


def test_mean_pool_equals_the_numpy_pooling():
    """Every camera frame of a 6 v 6 match: the same team balls, clusters and rows."""
    env = MeanFusionBelief(robocup_env.parallel_env(team_size=6))
    env.reset(seed=3)
    gen = np.random.default_rng(3)
    clusters = 0
    for _ in range(60):
        acts = {a: gen.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        obs, _, _, _, infos = env.env.step(acts)
        pc = env._percepts(obs)
        loc = env.localizer
        own = loc.x[:, :2] + gen.normal(0, 0.1, (len(loc.x), 2))
        got = mean_stages.mean_pool(env.team_signs, own, loc.x, loc.P, pc.ball_seen, pc.ball_z, pc.ball_var, pc.rb_seen,
                                    pc.rb_z, pc.rb_var, pc.rb_team, pc.rb_ident, 0.5)
        want = oracles.mean_pool(env.team_signs, own, loc.x, loc.P, pc, 0.5)
        for x, y in zip(got, want):
            np.testing.assert_array_equal(x, y)
        clusters += len(got[3])
        env.estimate_step(obs, infos, acts)
    assert clusters > 100
