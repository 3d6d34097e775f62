"""FusedEKFBelief: API and pickling, determinism, the messages it sends, its budget,
robustness to bad payloads, trust, delayed reports, the team ball and the trust overlay."""

import math
import pickle

import cloudpickle
import numpy as np
import pytest

import robocup_env
from estimators import (
    MAX_MESSAGE_BYTES,
    REJECTION_REASONS,
    ChiSquareTrust,
    EKFBelief,
    FusedEKFBelief,
    FusionParams,
    TeamMessage,
    TrustAssessor,
    TrustParams,
    decode_message,
    encode_message,
)
from estimators.messages import BALL_AGE_RESOLUTION, HEADING_RESOLUTION, POSITION_RESOLUTION, SIGMA_MIN, SIGMA_STEP, TIME_RESOLUTION
from robocup_env.geometry import wrap_angle

STILL = np.zeros(4, np.float32)
#: a radio that neither loses nor delays (each test that uses it says why)
LOSSLESS = {"comm.loss_good": 0.0, "comm.loss_bad": 0.0, "comm.base_latency": 0.0, "comm.latency_jitter": 0.0,
            "comm.tail_prob": 0.0}
#: blue_1 faces the ball 1.5 m ahead, blue_0 (and the reds) face away from it
BALL_SCENE = {"poses": {"blue_0": (-1.0, 1.5, math.pi), "blue_1": (-0.5, 0.0, 0.0), "red_0": (3.0, 2.5, 0.0),
                        "red_1": (3.0, -2.5, 0.0)}, "ball": (1.0, 0.0)}


def random_actions(env, rng):
    return {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}


def record_sends(env):
    """Wrap ``env.channel.send``: the returned list gets one dict per call (time, sender,
    payload, whether accepted, and the sender's own estimates at that moment)."""
    sent, send = [], env.channel.send

    def recording(agent, payload):
        i = env.possible_agents.index(agent)
        ok = send(agent, payload)
        sent.append({"time": env.channel.time, "sender": agent, "payload": payload, "ok": ok,
                     "pose": env.localizer.x[i].copy(), "pose_cov": env.localizer.P[i].copy(),
                     "ball": env.balls.x[i].copy() if env.balls.exists[i] else None, "ball_age": float(env.balls.age[i])})
        return ok

    env.channel.send = recording
    return sent


# ---------------------------------------------------------------------------------------------- API


def test_pickles_by_constructor_arguments():
    fusion, trust = FusionParams(min_interval=2.0, pose_threshold=0.5), TrustParams(window=6.0)
    kw = {"fusion": fusion, "trust": trust, "assessment": "chi2", "overlay_agent": "red_1"}
    env = FusedEKFBelief(robocup_env.parallel_env(team_size=2, max_cycles=50), **kw)
    env.reset(seed=4)
    for _ in range(15):
        env.step({a: STILL for a in env.agents})
    for blob in (pickle.dumps(env), cloudpickle.dumps(env)):
        clone = pickle.loads(blob)
        assert type(clone) is FusedEKFBelief and clone._ctor_kwargs == env._ctor_kwargs
        assert clone.fusion_params == fusion and clone.trust_params == trust and clone.assessment == "chi2"
        assert isinstance(clone.assessor, ChiSquareTrust) and clone.overlay_agent == "red_1"
        assert clone.config.team_size == 2 and clone.config.message_budget == 5  # 50 cycles: 1200 x 5 s / 1200 s
        assert clone.env.unwrapped is not env.env.unwrapped and clone.channel is clone.env.unwrapped.channel
        assert not clone.beliefs  # fresh, un-reset
        fresh = FusedEKFBelief(robocup_env.parallel_env(team_size=2, max_cycles=50), **kw)
        for w in (clone, fresh):
            w.reset(seed=9)
            for _ in range(12):
                obs, *_ = w.step({a: STILL for a in w.agents})
            w.last = (np.stack([obs[a] for a in w.possible_agents]), w.comm_stats())
        assert np.array_equal(clone.last[0], fresh.last[0]) and clone.last[1] == fresh.last[1]
        assert clone.last[1]["sent"] > 0


def test_belief_of_an_unknown_agent_raises():
    env = FusedEKFBelief(robocup_env.parallel_env(team_size=2))
    with pytest.raises(RuntimeError, match=r"belief\(\) called before reset\(\)"):
        env.belief("blue_0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"unknown agent 'blue_9'; expected one of \['blue_0', 'blue_1', 'red_0', 'red_1'\]"):
        env.belief("blue_9")
    assert env.belief("red_1").agent == "red_1" and set(env.belief("red_1").trust) == {"red_0"}


def test_unknown_assessment_is_rejected():
    with pytest.raises(ValueError, match=r"invalid FusedEKFBelief: assessment='bogus' \(must be one of \('ds', 'chi2', 'none'\)\)"):
        FusedEKFBelief(robocup_env.parallel_env(team_size=2), assessment="bogus")
    assert isinstance(FusedEKFBelief(robocup_env.parallel_env(team_size=2)).assessor, TrustAssessor)


# ---------------------------------------------------------------------------------------------- determinism


def _trajectory(seed, steps=150):
    env = FusedEKFBelief(robocup_env.parallel_env())
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = []
    for _ in range(steps):
        out.append((np.stack([obs[a] for a in env.possible_agents]), env.comm_stats(), env.picture.trust))
        obs, *_ = env.step(random_actions(env, rng))
    return out


def test_same_seed_same_beliefs_and_comm_counts():
    a, b, other = _trajectory(0), _trajectory(0), _trajectory(1)
    for k, (x, y) in enumerate(zip(a, b)):
        assert np.array_equal(x[0], y[0]), f"belief vectors differ at step {k}"
        assert x[1] == y[1], f"comm_stats differ at step {k}"
        assert np.array_equal(x[2], y[2], equal_nan=True), f"trust differs at step {k}"
    last = a[-1][1]
    assert last["sent"] >= 10 and last["delivered"] >= 20  # the runs did talk
    assert sum(not np.array_equal(x[0], z[0]) for x, z in zip(a, other)) >= 140  # another seed: another match


# ---------------------------------------------------------------------------------------------- messages


def test_payloads_fit_and_decode_to_the_senders_own_estimates():
    env = FusedEKFBelief(robocup_env.parallel_env())
    sent = record_sends(env)
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(300):
        env.step(random_actions(env, rng))
    assert len(sent) >= 40 and {r["sender"] for r in sent} == set(env.possible_agents)
    seqs = {a: [] for a in env.possible_agents}
    for r in sent:
        assert r["ok"] and isinstance(r["payload"], bytes) and len(r["payload"]) <= MAX_MESSAGE_BYTES
        m = decode_message(r["payload"])
        i = env.possible_agents.index(r["sender"])
        assert m.sender == i and m.team == (0 if r["sender"].startswith("blue") else 1)
        assert 0.0 <= r["time"] - m.time < TIME_RESOLUTION + 1e-9  # 10 ms, rounded down
        assert np.abs(m.pose[:2] - r["pose"][:2]).max() <= POSITION_RESOLUTION / 2 + 1e-9  # 1 cm, nearest
        assert abs(wrap_angle(m.pose[2] - r["pose"][2])) <= HEADING_RESOLUTION / 2 + 1e-9
        # never overconfident, and sigmas at most one log step (times the sqrt(3) fallback) larger
        assert np.linalg.eigvalsh(m.pose_cov - r["pose_cov"]).min() >= -1e-12
        sig, sig0 = np.sqrt(np.diag(m.pose_cov)), np.maximum(np.sqrt(np.diag(r["pose_cov"])), SIGMA_MIN)
        assert (sig <= sig0 * SIGMA_STEP * math.sqrt(3) + 1e-12).all()
        assert (m.ball is None) == (r["ball"] is None)
        if m.ball is not None:
            assert np.abs(m.ball - r["ball"]).max() <= POSITION_RESOLUTION / 2 + 1e-9  # 1 cm, 1 cm/s
            assert 0.0 <= m.ball_age - min(r["ball_age"], 25.5) <= BALL_AGE_RESOLUTION + 1e-9  # rounded up
        seqs[r["sender"]].append(m.seq)
    for a, s in seqs.items():
        assert s == list(range(len(s))), a  # each accepted send is the sender's next sequence number


# ---------------------------------------------------------------------------------------------- budget


def _team_used(env):
    return {t: env.channel.team_counts(t)["used"] for t in ("blue", "red")}


def test_short_match_stays_on_budget_and_pace():
    env = FusedEKFBelief(robocup_env.parallel_env(max_cycles=300))
    env.reset(seed=0)
    cfg, fp = env.config, env.fusion_params
    budget, T = cfg.message_budget, cfg.max_cycles * cfg.dt
    assert budget == 30
    rng = np.random.default_rng(0)
    while env.agents:
        env.step(random_actions(env, rng))
        t = env.unwrapped.truth().time
        for team, used in _team_used(env).items():
            assert used <= budget, (t, team, used)
            assert used <= budget * min(1.0, (t + fp.pacing_slack) / T) + 1e-9, (t, team, used)  # even pace + slack
        assert env.comm_stats()["refused"] == 0
    assert min(_team_used(env).values()) >= 15  # measured 26 and 24


@pytest.fixture(scope="module")
def full_game():
    """A whole 20-minute game with random actions: the team counts after every step."""
    env = FusedEKFBelief(robocup_env.parallel_env(max_cycles=12000))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    used, refused = [], []
    while env.agents:
        env.step(random_actions(env, rng))
        used.append(_team_used(env))
        refused.append(env.comm_stats()["refused"])
    return env, used, refused


@pytest.mark.slow
def test_full_game_never_exceeds_the_budget(full_game):
    env, used, refused = full_game
    assert env.config.message_budget == 1200 and len(used) == 12000
    assert max(max(u.values()) for u in used) <= 1200
    assert max(refused) == 0  # the wrapper paces itself: the radio never had to refuse


@pytest.mark.slow
def test_full_game_uses_most_of_the_budget(full_game):
    _, used, _ = full_game
    assert min(used[-1].values()) >= 0.6 * 1200, used[-1]


# ---------------------------------------------------------------------------------------------- robustness


def _real_message_of_blue_1():
    """A lossless 4 v 4 match stepped for at least 3 s and until blue_1's latest message
    reached its teammates; returns the env and that payload."""
    env = FusedEKFBelief(robocup_env.parallel_env(**LOSSLESS))
    sent = record_sends(env)
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def last():
        return [r for r in sent if r["sender"] == "blue_1" and r["ok"]][-1:]

    while env.channel.time < 3.0 or not last() or last()[0]["time"] >= env.channel.time:
        env.step(random_actions(env, rng))
    payload = last()[0]["payload"]
    for k in (0, 2, 3):  # every teammate accepted it and keeps it as blue_1's report
        assert env.rep_ok[k, 1] and env.rep_time[k, 1] == pytest.approx(decode_message(payload).time)
    return env, payload


def _forged(real: bytes, **changes) -> bytes:
    m = decode_message(real)
    fields = {f: getattr(m, f) for f in ("sender", "team", "time", "seq", "pose", "pose_cov", "ball", "ball_cov", "ball_age",
                                         "robots")}
    fields.update(changes)
    return encode_message(TeamMessage(**fields))


def _flip(data: bytes, byte: int, bit: int = 3) -> bytes:
    b = bytearray(data)
    b[byte] ^= 1 << bit
    return bytes(b)


BAD_PAYLOADS = {
    "garbage": (lambda real, now: b"garbage", "bad_magic"),
    "truncated": (lambda real, now: real[: len(real) // 2], "truncated"),
    "bit_flip": (lambda real, now: _flip(real, 10), "corrupted"),  # a pose bit: the CRC no longer matches
    "replay": (lambda real, now: real, "replayed"),
    "other_team": (lambda real, now: _forged(real, team=1, seq=(decode_message(real).seq + 100) % 65536, time=now),
                   "other_team"),
    "from_future": (lambda real, now: _forged(real, seq=(decode_message(real).seq + 100) % 65536, time=now + 5.0),
                    "from_future"),
    "too_old": (lambda real, now: _forged(real, seq=(decode_message(real).seq + 100) % 65536, time=now - 3.0),
                "too_old"),
}


@pytest.mark.parametrize("kind", sorted(BAD_PAYLOADS))
def test_bad_payloads_are_rejected_and_counted(kind):
    env, real = _real_message_of_blue_1()
    make, reason = BAD_PAYLOADS[kind]
    now = env.channel.time  # >= 3 s: a message of 3 s ago is beyond max_age (2.5 s)
    before = [dict(r.counts) for r in env.receivers]
    rejected, report = env.comm_stats()["rejected"], (env.rep_time[:, 1].copy(), env.rep_pose[:, 1].copy())
    assert env.channel.send("blue_1", make(real, now))
    env.step({a: STILL for a in env.agents})
    for k, r in enumerate(env.receivers):
        delta = {q: r.counts[q] - before[k][q] for q in REJECTION_REASONS}
        expected = {q: int(q == reason and env.possible_agents[k] in ("blue_0", "blue_2", "blue_3")) for q in REJECTION_REASONS}
        assert delta == expected, (env.possible_agents[k], delta)
    assert env.comm_stats()["rejected"] == rejected + 3
    assert np.array_equal(env.rep_time[:, 1], report[0]) and np.array_equal(env.rep_pose[:, 1], report[1])
    assert all(np.isfinite(env.belief(a).self_pose.mean).all() for a in env.possible_agents)


# ---------------------------------------------------------------------------------------------- trust


@pytest.mark.parametrize("assessment", ["ds", "chi2", "none"])
def test_trust_holds_the_teammates(assessment):
    env = FusedEKFBelief(robocup_env.parallel_env(), assessment=assessment)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    values = []
    for _ in range(120):
        env.step(random_actions(env, rng))
        for a in env.possible_agents:
            t = env.belief(a).trust
            assert set(t) == set(env.layout.teammates_of(a))
            assert all(0.0 <= v <= 1.0 for v in t.values())
            values += t.values()
    values = np.array(values)
    if assessment == "none":
        assert (values == 1.0).all()
    elif assessment == "ds":
        assert np.unique(values).size >= 10 and values.min() < 0.8 < values.max()  # evidence moved it off the prior 0.8


def _mean_trust_over_run(seed, steps=300):
    """(mean trust of blue_2's healthy teammates in blue_2, mean of their trust in one another),
    blue_2's self-localisation mirrored from the start, 4 v 4 random walkers on the truth."""
    from benchmarks.yardsticks import truth_driven_steps

    base = robocup_env.parallel_env(max_cycles=steps, **{"faults.biased_agent": "blue_2", "faults.bias_mode": "mirror",
                                                         "faults.start_time": 0.0})
    env = FusedEKFBelief(base)
    faulty, healthy = [], []
    for _ in truth_driven_steps(env, seed, steps):
        for a in ("blue_0", "blue_1", "blue_3"):
            t = env.belief(a).trust
            faulty.append(t["blue_2"])
            healthy += [v for m, v in t.items() if m != "blue_2"]
    err = np.hypot(*(env.belief("blue_2").self_pose.mean[:2] - base.truth().poses[2, :2]))
    return np.mean(faulty), np.mean(healthy), err


def test_mirrored_teammate_is_trusted_less():
    res = [_mean_trust_over_run(seed) for seed in range(3)]
    assert all(err > 2.0 for _, _, err in res)  # the fault took hold: blue_2 believes it stands on the other half
    faulty, healthy = np.mean([r[0] for r in res]), np.mean([r[1] for r in res])
    assert faulty < healthy - 0.1, res


def test_teammate_reporting_a_far_ball_is_flagged():
    """blue_0 sees the ball; forged messages "of blue_1" put it 3 m away: blue_1 is flagged
    (two strongly inconsistent ball reports are enough, see estimators.trust) and its ball
    is not used, while the honest blue_2 stays trusted."""
    poses = {"blue_0": (-0.5, 0.0, 0.0), "blue_1": (-3.0, 2.0, math.pi), "blue_2": (-3.0, -2.0, math.pi),
             "red_0": (3.5, 2.5, 0.0), "red_1": (3.5, -2.5, 0.0), "red_2": (3.5, 0.0, 0.0)}
    env = FusedEKFBelief(robocup_env.parallel_env(team_size=3, **LOSSLESS, **{"camera.ghost_ball_rate": 0.0}))
    env.reset(seed=0, options={"poses": poses, "ball": (1.0, 0.0)})
    cov3, cov4 = np.diag([0.01, 0.01, 0.001]), np.diag([0.01, 0.01, 0.01, 0.01])
    for k in range(30):
        now = env.channel.time
        if k % 5 == 0:
            msg = TeamMessage(1, 0, now, 1000 + k, poses["blue_1"], cov3, np.array([1.0, 3.0, 0.0, 0.0]), cov4, 0.0)
            assert env.channel.send("blue_1", encode_message(msg))
        env.step({a: STILL for a in env.agents})
    b = env.belief("blue_0")
    assert b.trust["blue_1"] < TrustParams().flag_threshold <= b.trust["blue_2"], b.trust
    assert b.ball is not None and np.hypot(*(b.ball.mean[:2] - (1.0, 0.0))) < 0.3


# ---------------------------------------------------------------------------------------------- delays and the team ball


def _ball_scene(wrapper, latency, steps=40):
    """BALL_SCENE (2 v 2, no loss, no jitter, no ghost balls) with ``latency`` s of delay;
    per step: time, blue_1 has a ball, blue_0's ball error (None without one); and the sends."""
    over = {**LOSSLESS, "comm.base_latency": latency, "camera.ghost_ball_rate": 0.0}
    env = wrapper(robocup_env.parallel_env(team_size=2, **over))
    sent = record_sends(env)
    env.reset(seed=0, options=BALL_SCENE)
    rows = []
    for _ in range(steps):
        truth = env.unwrapped.truth()
        b0 = env.belief("blue_0").ball
        err = None if b0 is None else float(np.hypot(*(b0.mean[:2] - truth.ball[:2])))
        rows.append((truth.time, env.belief("blue_1").ball is not None, err))
        env.step({a: STILL for a in env.agents})
    return rows, sent


def _first(rows, test):
    return next(t for t, *rest in rows if test(*rest))


@pytest.mark.parametrize("latency", [0.0, 0.5])
def test_delayed_reports_arrive_and_are_used(latency):
    rows, sent = _ball_scene(FusedEKFBelief, latency)
    first_report = min(r["time"] for r in sent if r["sender"] == "blue_1" and r["ball"] is not None)
    arrival = _first(rows, lambda seen1, err: err is not None)
    # a message sent at t reaches the first step at or after t + latency (never the step it was sent in)
    assert arrival == pytest.approx(first_report + max(latency, 0.1))
    assert all(err is not None and err < 0.5 for t, _, err in rows if t >= arrival)


def test_delayed_ball_report_within_a_second_of_the_first_sighting():
    rows, _ = _ball_scene(FusedEKFBelief, 0.5)
    sighting = _first(rows, lambda seen1, err: seen1)
    arrival = _first(rows, lambda seen1, err: err is not None)
    assert arrival <= sighting + 1.0 + 1e-9, (sighting, arrival)


def test_team_ball_adds_what_the_camera_could_not():
    rows, _ = _ball_scene(FusedEKFBelief, 0.0)
    assert _first(rows, lambda seen1, err: err is not None) <= 2.0
    assert rows[-1][2] is not None and rows[-1][2] < 0.5
    ekf_rows, _ = _ball_scene(EKFBelief, 0.0)
    assert all(err is None for *_, err in ekf_rows)  # blue_0 alone never has the ball
    assert sum(seen1 for _, seen1, _ in ekf_rows) >= 35  # while blue_1 has it nearly all the time


# ---------------------------------------------------------------------------------------------- render


def _frame(wrapper, **kw):
    base = robocup_env.parallel_env(team_size=2, render_mode="rgb_array")
    env = base if wrapper is None else wrapper(base, **kw)
    env.reset(seed=0)
    for _ in range(20):
        env.step({a: STILL for a in env.agents})
    return env, env.render()


def _count(frame, colour):
    return int(np.all(frame == np.array(colour, np.uint8), axis=-1).sum())


def test_render_draws_trust_colours():
    _, raw = _frame(None)
    _, ekf = _frame(EKFBelief)
    env, fused = _frame(FusedEKFBelief, assessment="none")
    assert raw.shape == fused.shape and fused.dtype == np.uint8
    green = (0, 255, 0)  # trust 1.0
    assert _count(raw, green) == 0 and _count(ekf, green) == 0
    assert "blue_1" in env.belief("blue_0").teammates and _count(fused, green) > 50
    env, fused = _frame(FusedEKFBelief)
    t = env.belief("blue_0").trust["blue_1"]
    colour = (int(255 * (1 - t)), int(255 * t), 0)  # green trusted .. red flagged
    assert 0 < t < 1 and _count(raw, colour) == 0 and _count(fused, colour) > 50, (t, colour)


def test_messages_made_before_a_kickoff_are_dropped_after_it():
    """A goal restores the formation: reports still in flight describe the world before it
    and must not be used (they are counted as rejected)."""
    fusion = FusionParams(min_interval=0.1, max_interval=0.1, pacing_slack=200.0, ball_reserve=3.0)
    env = FusedEKFBelief(robocup_env.parallel_env(max_cycles=3000), fusion=fusion)
    env.reset(seed=0, options={"ball": (2.5, 0.3, 2.5, 0.0), "poses": {"red_0": (0.0, 2.5, 0.0)}})
    zero = {a: np.zeros(4, np.float32) for a in env.agents}
    for _ in range(60):
        _, _, _, _, infos = env.step(zero)
        if infos["blue_0"]["goal"]:
            break
    assert infos["blue_0"]["goal"] == "blue" and infos["blue_0"]["kickoff"]
    assert env.discarded > 0 and env.comm_stats()["rejected"] >= env.discarded
    truth = env.unwrapped.truth()
    b = env.belief("blue_1")
    for mate, e in b.teammates.items():  # everyone stands in the formation, and blue_1 knows it
        assert np.hypot(*(e.mean - truth.poses[env.possible_agents.index(mate), :2])) < 0.2, mate


def test_trust_windows_start_small_even_for_a_short_send_interval():
    """The windows' arrays start at the bound of reports a pair can get in a window, at
    most 256 items, and grow when a pair holds more: a short ``min_interval`` does not
    allocate hundreds of MB up front."""
    default = FusedEKFBelief(robocup_env.parallel_env(team_size=4))
    assert default.shifts.capacity == 17 * 13  # (15 robots + 2) items x ((10 s + 2.5 s) / 1 s + 1) reports
    fast = FusedEKFBelief(robocup_env.parallel_env(team_size=4), fusion=FusionParams(min_interval=0.01))
    assert fast.shifts.capacity == 256
    fast.reset(seed=0)
    for _ in range(30):
        fast.step({a: np.zeros(4, np.float32) for a in fast.agents})
    assert fast.comm_stats()["sent"] > 0
