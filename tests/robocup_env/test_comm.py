"""The team radio: latency, Gilbert-Elliott loss, the SPL budget, broadcast scope, determinism."""

import math

import numpy as np
import pytest

import robocup_env
from robocup_env import Channel, Delivery, make_config


def agents_of(team_size):
    return [f"blue_{i}" for i in range(team_size)] + [f"red_{i}" for i in range(team_size)]


def channel(team_size=2, seed=0, **overrides):
    cfg = make_config(team_size=team_size, **overrides)
    ch = Channel(cfg, agents_of(team_size))
    ch.reset(np.random.default_rng(seed))
    return ch


LOSSLESS = {"comm.loss_good": 0.0, "comm.loss_bad": 0.0}
BIG_BUDGET = {"comm.budget_per_game": 10**7}


def latencies(n=4000, seed=1, **overrides):
    ch = channel(seed=seed, **LOSSLESS, **BIG_BUDGET, **overrides)
    for k in range(n):
        assert ch.send("blue_0", k.to_bytes(4, "little"))
    ch.advance(10.0)
    got = ch.receive("blue_1")
    assert len(got) == n
    return ch, np.array([d.arrival_time - d.sent_time for d in got])


def test_latency_bounds_median_and_tail_fraction():
    ch, lat = latencies()
    cc = ch.config.comm
    assert lat.min() >= cc.base_latency and lat.max() <= cc.max_latency
    body = lat[lat <= cc.late_after]
    # exponential jitter: median base + jitter ln 2 = 0.0708 s (standard error about 0.0005 s)
    assert abs(np.median(body) - (cc.base_latency + cc.latency_jitter * math.log(2))) < 0.003
    tail = lat[lat > cc.late_after]
    # the tail is the late deliveries: fraction tail_prob = 0.03 (standard error 0.0027)
    assert abs(len(tail) / len(lat) - cc.tail_prob) < 0.012
    assert ch.counts("blue_1")["late"] == len(tail) and ch.counts("blue_1")["delivered"] == len(lat)
    # log-uniform between late_after and max_latency: median sqrt(0.5 * 2) = 1 s (log SE about 0.06)
    assert abs(np.log(np.median(tail))) < 0.25


def test_every_delay_is_capped_at_max_latency():
    _, lat = latencies(n=2000, **{"comm.latency_jitter": 1.0, "comm.tail_prob": 0.0})
    assert lat.max() == 2.0
    # exponential of scale 1 s beyond 0.05 s exceeds 2 s with probability exp(-1.95) = 0.142
    assert abs(np.mean(lat == 2.0) - math.exp(-1.95)) < 0.03


def test_arrivals_come_in_arrival_order_and_only_when_due():
    ch = channel(seed=3, **LOSSLESS, **BIG_BUDGET)
    for k in range(200):
        ch.send("blue_0", bytes([k]))
    ch.advance(0.0)
    assert ch.receive("blue_1") == []  # every latency is >= base_latency > 0
    ch.advance(0.1)
    first = ch.receive("blue_1")
    ch.advance(10.0)
    rest = ch.receive("blue_1")
    assert all(d.arrival_time <= 0.1 for d in first) and all(d.arrival_time > 0.1 for d in rest)
    arrivals = [d.arrival_time for d in first + rest]
    assert len(arrivals) == 200 and arrivals == sorted(arrivals)
    assert ch.receive("blue_1") == [] and ch.time == 10.0


def ge_stationary(cc):
    pi_bad = cc.p_good_to_bad / (cc.p_good_to_bad + cc.p_bad_to_good)
    return pi_bad, pi_bad * cc.loss_bad + (1 - pi_bad) * cc.loss_good


def test_long_run_loss_rate_is_the_gilbert_elliott_stationary_value_and_losses_cluster():
    periods = 20000
    ch = channel(team_size=4, seed=5, **BIG_BUDGET)
    for k in range(periods):  # one message per control period, 3 receivers each
        ch.send("blue_0", k.to_bytes(4, "little"))
        ch.advance((k + 1) * 0.1)
    ch.advance(periods * 0.1 + 5.0)
    cc = ch.config.comm
    pi_bad, expected = ge_stationary(cc)
    lost = np.ones((3, periods), dtype=bool)
    for r, receiver in enumerate(["blue_1", "blue_2", "blue_3"]):
        for d in ch.receive(receiver):
            lost[r, int.from_bytes(d.payload, "little")] = False
        assert ch.counts(receiver)["lost"] == lost[r].sum()
    assert abs(expected - 0.0704) < 1e-3
    assert abs(lost.mean() - expected) < 0.012  # standard error about 0.003 (bursts)
    # P(loss | loss one period before): one chain step after a loss
    post_bad = pi_bad * cc.loss_bad / expected
    next_bad = post_bad * (1 - cc.p_bad_to_good) + (1 - post_bad) * cc.p_good_to_bad
    p_cond = next_bad * cc.loss_bad + (1 - next_bad) * cc.loss_good  # 0.40
    observed = (lost[:, 1:] & lost[:, :-1]).sum() / lost[:, :-1].sum()
    assert observed > 3 * lost.mean()
    assert abs(observed - p_cond) < 0.06


def test_budget_is_exact_per_team_and_a_refused_send_is_counted():
    cfg = make_config(team_size=3, max_cycles=300)  # 1200 * 30 s / 1200 s = 30 messages
    assert cfg.message_budget == 30
    assert make_config().message_budget == 600 and make_config(max_cycles=1).message_budget == 1
    ch = Channel(cfg, agents_of(3))
    ch.reset(np.random.default_rng(0))
    results = [ch.send(f"blue_{k % 3}", b"m") for k in range(30)]
    assert results == [True] * 30 and ch.budget_left("blue") == 0
    assert ch.send("blue_2", b"m") is False and ch.send("blue_2", b"m") is False
    assert (ch.counts("blue_2")["sent"], ch.counts("blue_2")["refused"], ch.counts("blue_0")["refused"]) == (10, 2, 0)
    tc = ch.team_counts("blue")
    assert (tc["sent"], tc["refused"], tc["budget"], tc["used"], tc["remaining"]) == (30, 2, 30, 30, 0)
    assert ch.budget_left("red") == 30 and ch.send("red_0", b"m") is True  # the other team's budget
    ch.advance(10.0)
    tc = ch.team_counts("blue")
    assert tc["delivered"] + tc["lost"] == 60  # 30 accepted sends x 2 teammates each
    every = ch.all_counts()  # the env's infos[agent]["comm"]: each agent's counts and its team's budget use
    assert [{k: v for k, v in c.items() if not k.startswith("team_")} for c in every] == [ch.counts(a) for a in ch.agents]
    assert [(c["team_used"], c["team_remaining"]) for c in every] == [(30, 0)] * 3 + [(1, 29)] * 3
    every[0]["sent"] = -1
    assert ch.counts("blue_0")["sent"] == 10  # fresh dicts
    with pytest.raises(ValueError, match="unknown team 'green'"):
        ch.budget_left("green")


def test_payload_type_and_size_are_checked():
    ch = channel()
    assert ch.send("blue_0", bytes(128))
    with pytest.raises(ValueError) as err:
        ch.send("blue_0", bytes(129))
    assert "'blue_0'" in str(err.value) and "129 B" in str(err.value) and "comm.max_payload=128" in str(err.value)
    with pytest.raises(TypeError) as err:
        ch.send("red_1", "hello")
    assert "'red_1'" in str(err.value) and "str" in str(err.value)
    with pytest.raises(ValueError, match="unknown sender 'blue_7'"):
        ch.send("blue_7", b"x")
    assert ch.counts("blue_0")["sent"] == 1 and ch.counts("red_1")["sent"] == 0


def test_channel_refuses_use_before_reset():
    ch = Channel(make_config(team_size=1), agents_of(1))
    with pytest.raises(RuntimeError, match="before reset"):
        ch.send("blue_0", b"x")
    with pytest.raises(RuntimeError, match="before reset"):
        ch.advance(0.1)


def test_only_teammates_receive():
    ch = channel(team_size=3, seed=2, **LOSSLESS)
    assert ch.send("blue_1", b"hi")
    ch.advance(5.0)
    got = {a: ch.receive(a) for a in agents_of(3)}
    assert [d.sender for d in got["blue_0"]] == ["blue_1"] and [d.sender for d in got["blue_2"]] == ["blue_1"]
    assert got["blue_1"] == [] and all(got[f"red_{i}"] == [] for i in range(3))
    assert isinstance(got["blue_0"][0], Delivery) and got["blue_0"][0].payload == b"hi"
    # with loss, over many sends from everyone: never to oneself, never across teams
    ch = channel(team_size=3, seed=4, **BIG_BUDGET)
    for k in range(100):
        for a in agents_of(3):
            ch.send(a, a.encode())
        ch.advance((k + 1) * 0.1)
    ch.advance(20.0)
    for a in agents_of(3):
        senders = [d.sender for d in ch.receive(a)]
        assert a not in senders and all(ch.team_of(s) == ch.team_of(a) for s in senders)
        assert len(senders) + ch.counts(a)["lost"] == 200  # 2 teammates x 100 sends


def test_receive_all_pops_every_inbox_in_agent_order_like_receive():
    got = []
    for popped in ("each", "all"):
        ch = channel(team_size=3, seed=5, **BIG_BUDGET)
        out = []
        for k in range(60):
            ch.send(f"blue_{k % 3}", k.to_bytes(2, "little"))
            ch.send(f"red_{k % 2}", (1000 + k).to_bytes(2, "little"))
            ch.advance((k + 1) * 0.1)
            out.append([ch.receive(a) for a in ch.agents] if popped == "each" else ch.receive_all())
        got.append(out)
        assert ch.receive_all() == [[] for _ in ch.agents]  # popped: nothing twice
    assert got[0] == got[1]
    per_agent = [sum(len(step[i]) for step in got[1]) for i in range(6)]
    assert all(n > 20 for n in per_agent)  # every inbox received (and the senders' teammates only)
    assert all(ch_team == "red" for step in got[1] for d in step[4] for ch_team in [d.sender.rsplit("_", 1)[0]])


def run_sends(seed):
    ch = channel(team_size=3, seed=seed, **BIG_BUDGET)
    out = []
    for k in range(300):
        ch.send(f"blue_{k % 3}", k.to_bytes(2, "little"))
        ch.advance((k + 1) * 0.1)
        out += [(a, d) for a in ("blue_0", "blue_1", "blue_2") for d in ch.receive(a)]
    return out


def test_same_seed_gives_identical_deliveries():
    a, b, c = run_sends(9), run_sends(9), run_sends(10)
    assert len(a) > 500 and a == b
    assert a != c


def test_env_channel_and_comm_infos():
    env = robocup_env.parallel_env(team_size=2, max_cycles=300)
    ch = env.unwrapped.channel
    assert isinstance(ch, Channel)
    _, infos = env.reset(seed=3)
    assert infos["blue_1"]["comm"] == {"sent": 0, "refused": 0, "delivered": 0, "lost": 0, "late": 0,
                                       "team_used": 0, "team_remaining": 30}
    received = 0
    for k in range(40):
        assert ch.send("blue_0", b"k") is (k < 30)
        _, _, _, _, infos = env.step({a: np.zeros(4) for a in env.agents})
        received += len(ch.receive("blue_1"))
    assert ch.time == pytest.approx(4.0)
    c0, c1 = infos["blue_0"]["comm"], infos["blue_1"]["comm"]
    assert (c0["sent"], c0["refused"], c0["team_used"], c0["team_remaining"]) == (30, 10, 30, 0)
    assert c1["delivered"] == received and c1["delivered"] + c1["lost"] == 30  # 2 s max latency: all arrived
    assert c1["team_used"] == 30 and c1["sent"] == 0
    assert infos["red_0"]["comm"] == {"sent": 0, "refused": 0, "delivered": 0, "lost": 0, "late": 0,
                                      "team_used": 0, "team_remaining": 30}
    _, infos = env.reset(seed=3)
    assert infos["blue_0"]["comm"]["sent"] == 0 and ch.receive("blue_1") == [] and ch.budget_left("blue") == 30


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"biased_agent": "blue_4"}, "faults.biased_agent='blue_4'"),
        ({"ghost_agent": "green_0"}, "faults.ghost_agent='green_0'"),
        ({"base_latency": -0.01}, "comm.base_latency=-0.01"),
        ({"loss_bad": 1.5}, "comm.loss_bad=1.5"),
        ({"p_good_to_bad": -0.1}, "comm.p_good_to_bad=-0.1"),
        ({"max_payload": 0}, "comm.max_payload=0"),
        ({"late_after": 3.0}, "comm.late_after=3.0"),
        ({"bias_mode": "flip"}, "faults.bias_mode='flip'"),
        ({"burst_loss_periods": ((2.0, 1.0),)}, "faults.burst_loss_periods=((2.0, 1.0),)"),
        ({"ghost_detection_prob": 2}, "faults.ghost_detection_prob=2"),
    ],
)
def test_invalid_comm_and_faults_config_names_field_and_value(overrides, message):
    with pytest.raises(ValueError) as err:
        robocup_env.parallel_env(team_size=4, **overrides)
    assert message in str(err.value)
