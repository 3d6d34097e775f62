"""The team message codec and receiver: sizes, quantisation, covariance safety, rejection of bad bytes."""

import dataclasses
import math
import re
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import estimators.messages as messages_module
from estimators import (
    MAX_MESSAGE_BYTES,
    REJECTION_REASONS,
    MessageError,
    MessageReceiver,
    RobotReport,
    TeamMessage,
    decode_message,
    encode_message,
    message_size,
)
from estimators.messages import SIGMA_MAX, SIGMA_MIN, SIGMA_STEP, decode_row, encode_arrays, message_row

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def cov_from(sigmas, factor=None):
    """Covariance with the given sigmas and the correlation of the factor (None: uncorrelated)."""
    s = np.asarray(sigmas, float)
    if factor is None:
        return np.diag(s**2)
    a = np.asarray(factor, float).reshape(s.size, -1)
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    return np.outer(s, s) * (a @ a.T)


def make_message(n_robots=10, has_ball=True, seed=0, **changes):
    rng = np.random.default_rng(seed)
    robots = tuple(RobotReport(position=rng.uniform(-4, 4, 2), cov=cov_from(rng.uniform(0.05, 1, 2), rng.normal(size=4)),
                               team=(1, -1, 0)[i % 3], ident=(i % 14) if i % 4 else -1) for i in range(n_robots))
    fields = dict(sender=3, team=1, time=61.37, seq=1234, pose=(1.234, -2.5, 0.7),
                  pose_cov=cov_from([0.1, 0.2, 0.05], rng.normal(size=9)),
                  ball=(0.5, -0.25, 1.5, -0.5) if has_ball else None,
                  ball_cov=cov_from([0.3, 0.2, 0.5, 0.4], rng.normal(size=16)) if has_ball else None,
                  ball_age=1.25 if has_ball else 0.0, robots=robots, flags=0xA5)
    fields.update(changes)
    return TeamMessage(**fields)


def corr_eigenvalue(cov):
    """Smallest eigenvalue of the correlation matrix of cov."""
    d = 1 / np.sqrt(np.diag(cov))
    return np.linalg.eigvalsh(cov * np.outer(d, d))[0]


def dominates(big, small):
    """big - small is positive semi-definite (relative tolerance 1e-9 of the diagonal)."""
    d = 1 / np.sqrt(np.diag(big))
    return np.linalg.eigvalsh((big - small) * np.outer(d, d))[0] >= -1e-9


# ---------------------------------------------------------------------------------------- sizes


def test_size_table_of_the_module_doc():
    assert message_size(False, 0) == 22
    assert message_size(True, 0) == 38
    assert [message_size(True, k) - message_size(True, 0) for k in (1, 2, 3, 4)] == [7, 13, 20, 26]  # 52 bits each
    assert message_size(True, 10) == 103
    assert message_size(True, 13) == 123 and message_size(True, 14) == 129
    assert message_size(False, 15) == 120
    for ball in (False, True):
        for k in (0, 1, 2, 7, 10):
            assert len(encode_message(make_message(k, ball))) == message_size(ball, k)


def test_full_message_fits_in_128_bytes():
    data = encode_message(make_message(10, True))
    assert len(data) == 103 <= MAX_MESSAGE_BYTES
    assert len(decode_message(data).robots) == 10


@pytest.mark.parametrize("ball,max_bytes,kept", [(True, 128, 13), (False, 128, 15), (True, 60, 3), (True, 38, 0)])
def test_trailing_robots_that_do_not_fit_are_dropped(ball, max_bytes, kept):
    msg = make_message(40, ball)
    data = encode_message(msg, max_bytes=max_bytes)
    assert len(data) == message_size(ball, kept) <= max_bytes
    dec = decode_message(data)
    assert len(dec.robots) == kept
    for sent, got in zip(msg.robots, dec.robots):   # the first k, in order
        assert np.max(np.abs(got.position - sent.position)) <= 0.005 + 1e-9
        assert (got.team, got.ident) == (sent.team, sent.ident)


# ---------------------------------------------------------------------------------------- round trip

sigma = st.floats(2e-4, 10.0)
unit = st.floats(-1.0, 1.0)


@st.composite
def covs(draw, n):
    sigmas = draw(st.lists(sigma, min_size=n, max_size=n))
    if draw(st.booleans()):
        return cov_from(sigmas)
    factor = draw(st.lists(unit, min_size=n * n, max_size=n * n))
    if min(np.linalg.norm(np.reshape(factor, (n, n)), axis=1)) < 1e-3:
        return cov_from(sigmas)
    return cov_from(sigmas, factor)


@st.composite
def messages(draw):
    coord, speed = st.floats(-12.0, 12.0), st.floats(-6.0, 6.0)
    robots = tuple(RobotReport(position=draw(st.tuples(coord, coord)), cov=draw(covs(2)), team=draw(st.sampled_from([-1, 0, 1])),
                               ident=draw(st.integers(-1, 13))) for _ in range(draw(st.integers(0, 13))))
    has_ball = draw(st.booleans())
    return TeamMessage(sender=draw(st.integers(0, 13)), team=draw(st.integers(0, 1)), time=draw(st.floats(0.0, 7200.0)),
                       seq=draw(st.integers(0, 65535)), pose=draw(st.tuples(coord, coord, st.floats(-math.pi, math.pi))),
                       pose_cov=draw(covs(3)), ball=draw(st.tuples(coord, coord, speed, speed)) if has_ball else None,
                       ball_cov=draw(covs(4)) if has_ball else None, ball_age=draw(st.floats(0.0, 30.0)), robots=robots,
                       flags=draw(st.integers(0, 255)))


def assert_fixed(got, sent, resolution, limit):
    expected = np.clip(sent, -limit, limit - resolution)
    assert np.all(np.abs(np.asarray(got) - expected) <= resolution / 2 + 1e-9), (got, sent)


def assert_cov(got, sent):
    s_sent = np.maximum(np.sqrt(np.diag(sent)), SIGMA_MIN)
    ratio = np.sqrt(np.diag(got)) / s_sent
    offdiag = sent - np.diag(np.diag(sent))
    bound = SIGMA_STEP if not offdiag.any() else SIGMA_STEP * math.sqrt(1 + 2**-4)   # module doc: +3.96 %, +7.2 %
    assert np.all(ratio >= 1 - 1e-12) and np.all(ratio <= bound + 1e-12), ratio
    assert np.array_equal(got, got.T) and np.linalg.eigvalsh(got)[0] > 0
    assert dominates(got, sent)


@SETTINGS
@given(msg=messages())
def test_round_trip_within_quantisation(msg):
    data = encode_message(msg)
    dec = decode_message(data)
    assert (dec.sender, dec.team, dec.seq, dec.flags) == (msg.sender, msg.team, msg.seq, msg.flags)
    assert msg.time - 0.01 < dec.time <= msg.time + 1e-8   # rounded down
    assert_fixed(dec.pose[:2], msg.pose[:2], 0.01, 10.24)
    assert abs(math.remainder(dec.pose[2] - msg.pose[2], 2 * math.pi)) <= math.pi / 1024 + 1e-12
    assert -math.pi < dec.pose[2] <= math.pi
    assert_cov(dec.pose_cov, msg.pose_cov)
    assert (dec.ball is None) == (msg.ball is None)
    if msg.ball is not None:
        assert_fixed(dec.ball[:2], msg.ball[:2], 0.01, 10.24)
        assert_fixed(dec.ball[2:], msg.ball[2:], 0.01, 5.12)
        assert_cov(dec.ball_cov, msg.ball_cov)
        expected_age = min(msg.ball_age, 25.5)
        assert expected_age - 1e-7 <= dec.ball_age < expected_age + 0.1   # rounded up
    assert len(dec.robots) == len(msg.robots)
    for got, sent in zip(dec.robots, msg.robots):
        assert_fixed(got.position, sent.position, 0.01, 10.24)
        assert_cov(got.cov, sent.cov)
        assert (got.team, got.ident) == (sent.team, sent.ident)
    again = decode_message(encode_message(dec))
    dec_covs = [dec.pose_cov, *([] if dec.ball is None else [dec.ball_cov]), *(r.cov for r in dec.robots)]
    if min(corr_eigenvalue(c) for c in dec_covs) > 1.01e-3:    # no correlation shrink on decoding (module doc)
        assert encode_message(dec) == data                     # then decoded values are fixed points of the codec
    else:                                                      # else re-sending stays conservative
        again_covs = [again.pose_cov, *([] if dec.ball is None else [again.ball_cov]), *(r.cov for r in again.robots)]
        assert all(dominates(a, b) for a, b in zip(again_covs, dec_covs))


def test_documented_sigma_precision_of_random_4x4_covariances():
    rng = np.random.default_rng(7)
    ratios = []
    for _ in range(500):   # Wishart with 4 degrees of freedom (often nearly singular), sigmas 1 cm .. 3 m
        a = rng.normal(size=(4, 4))
        cov = cov_from(np.exp(rng.uniform(np.log(0.01), np.log(3.0), 4)), a)
        got = decode_message(encode_message(make_message(0, ball_cov=cov))).ball_cov
        assert dominates(got, cov)
        ratios.append(np.max(np.sqrt(np.diag(got) / np.diag(cov))))
    ratios = np.array(ratios)
    assert np.all(ratios >= 1.0)
    assert np.mean(ratios <= SIGMA_STEP * math.sqrt(1 + 2**-6) + 1e-12) >= 0.99   # module doc: +4.77 %
    assert np.max(ratios) <= SIGMA_STEP * math.sqrt(1 + 2**-4) + 1e-12            # +7.2 %
    assert 0.4 <= np.mean(ratios <= SIGMA_STEP + 1e-12) <= 0.8                    # a = 0 for about 60 %


def test_singular_and_tiny_covariances_decode_positive_definite_and_dominating():
    for cov in (np.ones((2, 2)), np.zeros((2, 2)), np.array([[1e-8, 0], [0, 4.0]]), 0.01 * np.ones((2, 2))):
        got = decode_message(encode_message(make_message(1, robots=(RobotReport((0, 0), cov, 1),)))).robots[0].cov
        assert np.linalg.eigvalsh(got)[0] > 0 and dominates(got, cov)
        assert np.all(np.sqrt(np.diag(got)) >= SIGMA_MIN)
    big = decode_message(encode_message(make_message(1, robots=(RobotReport((0, 0), np.diag([1e4, 1.0]), 1),)))).robots[0]
    assert np.sqrt(big.cov[0, 0]) == pytest.approx(SIGMA_MAX)   # documented saturation at 20 m


def test_honest_message_is_never_from_the_future():
    receiver = MessageReceiver(agent_index=0, team=1)
    for i, t in enumerate((0.3, 0.7, 1.1, 2.9, 1234.5, 7199.9)):
        assert receiver.accept(encode_message(make_message(0, time=t, seq=i)), now=t) is not None
    assert receiver.counts["accepted"] == 6


# ---------------------------------------------------------------------------------------- pinned bytes


def pinned_messages():
    """Three fixed messages whose covariances walk the encoder's shrink ladder (a = 0 .. 1/16 and the fallback)."""
    robots = tuple(RobotReport(p, c, t, i) for p, c, t, i in (
        ((1.234, -2.5), cov_from([0.089, 0.103], [[0.75, 1.63], [0.27, -1.23]]), 1, 4),          # a = 0
        ((-3.3, 0.004), cov_from([0.082, 2.269], [[-0.84, 1.45], [0.57, 2.43]]), -1, 13),       # a = 1/256
        ((12.0, -11.0), cov_from([0.986, 1.003], [[0.42], [1.14]]), 0, -1),                     # rank 1: a = 1/64
        ((0.0, 0.0), np.ones((2, 2)), 1, 0), ((0.5, 0.5), np.zeros((2, 2)), -1, -1),
        ((-0.005, 0.015), np.diag([1e-8, 4.0]), 0, 7),
        ((4.5, -2.25), np.diag([1e4, 1.0]), 1, 2), ((-4.5, 2.25), [[1e4, -50.0], [-50.0, 1.0]], -1, 11),  # beyond 20 m
        ((2.0, 3.0), [[0.04, -0.0399], [-0.0399, 0.04]], 1, 5), ((-1.0, -7.0), [[0.25, 0.1], [0.1, 0.09]], 0, 9)))
    full = TeamMessage(sender=3, team=1, time=61.37, seq=1234, pose=(1.234, -2.5, -2.9),        # pose a = 1/64
                       pose_cov=cov_from([1.724, 0.545, 0.016], [[-0.09, -0.53, -1.35], [-0.09, 0.02, -0.18], [-1.14, -0.6, -0.68]]),
                       ball=(0.5, -0.25, 6.0, -0.5), ball_age=math.inf, robots=robots, flags=0xA5,   # ball a = 1/16
                       ball_cov=cov_from([0.027, 1.413, 0.011, 0.013],
                                         [[0.58, 0.74, -0.49], [0.85, -0.1, -0.4], [2.27, 0.58, -0.55], [-0.9, 1.32, -0.85]]))
    empty = TeamMessage(sender=13, team=0, time=10485.75, seq=65535, pose=(-10.5, 10.235, math.pi),
                        pose_cov=np.diag([0.01, 2.5e-3, 0.04]), ball=None, ball_cov=None)
    truncated = TeamMessage(sender=0, team=1, time=0.004, seq=0, pose=(0.0, 0.0, 0.0),               # pose, ball a = 1/256
                            pose_cov=cov_from([0.845, 1.815, 0.198], [[0.1, -0.84], [0.1, -1.05], [1.79, -0.92]]),
                            ball=(-1.0, 2.0, -0.3, 0.2), ball_age=0.31, robots=robots[::-1], flags=0,
                            ball_cov=cov_from([0.591, 0.013, 0.084, 0.898], [[0.59, -0.45, -0.12, -0.01], [0.13, -0.54, 0.14, -0.36],
                                                                              [-0.27, 0.59, -1.6, -1.37], [0.66, 1.77, -1.61, 0.74]]))
    return full, empty, truncated


PINNED_BYTES = (  # made by the codec of commit 815f369: the wire bytes of a message must never change
    "c1380bfc826952e83df0689f068d21993d68197e77ffce56bc3f43495e366ed9eaff0f7c19d1e26d4d6c001cb2172d7ff002cacdf4f00000"
    "2cac9fd00640c8000002f0000080310007385c7ffeec012c7c387feec02b1904b22626095f39512864d509c4b2e024",
    "c1d7ffffffff8002003ff801dd9624000000c38e288c",
    "c10800000000004c00000002bb0a25f91d13ce0c8f8814a54373b04ceff2f99e3604f39512864d5091904b22626095c7c387feec02b08a761522",
)


def test_pinned_messages_encode_to_the_same_bytes():
    for msg, max_bytes, expected in zip(pinned_messages(), (128, 128, 60), PINNED_BYTES):
        assert encode_message(msg, max_bytes).hex() == expected
    assert [len(decode_message(bytes.fromhex(h)).robots) for h in PINNED_BYTES] == [10, 0, 3]


def reference_decoded(s_codes, c_codes):
    """The decoder's covariance rule in plain numpy: sigmas, correlations, shrink toward I below 1e-3."""
    n = len(s_codes)
    sigmas = SIGMA_MIN * np.exp(np.asarray(s_codes) * (math.log(SIGMA_MAX / SIGMA_MIN) / 255))
    corr = np.eye(n)
    iu = np.triu_indices(n, 1)
    corr[iu] = np.asarray(c_codes) * (1 / 127)
    corr.T[iu] = corr[iu]
    smallest = float(np.linalg.eigvalsh(corr)[0])
    if smallest < 1e-3:
        w = (1e-3 - smallest) / (1.0 - smallest)
        corr = (1.0 - w) * corr + w * np.eye(n)
    cov = sigmas[:, None] * corr * sigmas[None, :]
    return 0.5 * (cov + cov.T)


def reference_round_trip(cov):
    """The encoder's covariance rule of the module doc in plain numpy (eigvalsh for every test), then decoded."""
    n, iu = len(cov), np.triu_indices(len(cov), 1)
    cov = 0.5 * (cov + cov.T)
    target = cov + np.diag(np.maximum(SIGMA_MIN**2 - np.diag(cov), 0.0))
    sigmas = np.sqrt(np.diag(target))
    corr = (target / sigmas[:, None] / sigmas[None, :])[iu]

    def sigma_codes(s):
        ratio = np.log(np.maximum(s, SIGMA_MIN) / SIGMA_MIN) / (math.log(SIGMA_MAX / SIGMA_MIN) / 255)
        return np.clip(np.ceil(ratio - 1e-9), 0, 255).astype(int)

    for a in (0.0, 2.0**-8, 2.0**-6, 2.0**-4, 2.0**-2, 1.0):
        decoded = reference_decoded(sigma_codes(sigmas * math.sqrt(1.0 + a)),
                                    np.clip(np.rint(corr / (1.0 + a) / (1 / 127)), -127, 127).astype(int))
        scale = 1.0 / np.sqrt(np.diag(decoded))
        if np.linalg.eigvalsh((decoded - target) * scale[:, None] * scale[None, :])[0] >= -1e-9:
            return decoded
    return reference_decoded(sigma_codes(sigmas * math.sqrt(n)), np.zeros(len(corr), int))


@st.composite
def hard_covs(draw, n):
    """Covariances near the codec's decisions: sigmas on or next to code boundaries, rank-deficient, nearly +-1 correlated."""
    codes = st.integers(0, 255).map(lambda k: SIGMA_MIN * SIGMA_STEP**k)
    nudge = st.sampled_from([1.0, 1 + 1e-12, 1 - 1e-12, 1 + 3.88e-11, 1 + 4e-11, 1 + 1e-6])
    sigmas = [draw(st.one_of(sigma, st.builds(lambda s, f: s * f, codes, nudge))) for _ in range(n)]
    rank = draw(st.integers(1, n))
    factor = np.reshape(draw(st.lists(unit, min_size=n * rank, max_size=n * rank)), (n, rank))
    if draw(st.booleans()):
        factor = factor + draw(st.sampled_from([1.0, -1.0])) * np.ones((n, rank))   # strongly correlated
    if min(np.linalg.norm(factor, axis=1)) < 1e-3:
        return cov_from(sigmas)
    return cov_from(sigmas, factor)


NEAR_SINGULAR_CORR = np.array([[127, 100, 120], [100, 127, 120], [120, 120, 127]]) / 127   # exact correlation codes


@SETTINGS
@given(pose_cov=hard_covs(3), ball_cov=hard_covs(4), robot_cov=hard_covs(2))
@example(pose_cov=NEAR_SINGULAR_CORR * np.outer([0.1, 0.2, 0.05], [0.1, 0.2, 0.05]), ball_cov=np.ones((4, 4)),
         robot_cov=np.full((2, 2), 0.04))
def test_decoded_covariances_are_those_of_the_plain_numpy_rule_bit_for_bit(pose_cov, ball_cov, robot_cov):
    msg = make_message(0, pose_cov=pose_cov, ball_cov=ball_cov, robots=(RobotReport((0.0, 0.0), robot_cov, 1),))
    dec = decode_message(encode_message(msg))
    for got, sent in ((dec.pose_cov, pose_cov), (dec.ball_cov, ball_cov), (dec.robots[0].cov, robot_cov)):
        assert np.array_equal(got, reference_round_trip(sent)), (got, sent)


def with_pose_cov_codes(data, codes):
    """``data`` with the 6 pose covariance codes (bits 94..141) replaced, CRC recomputed."""
    nbits = 8 * (len(data) - 4)
    shift = nbits - 94 - 48
    body = int.from_bytes(data[:-4], "big") & ~(((1 << 48) - 1) << shift) | (int.from_bytes(bytes(c & 0xFF for c in codes), "big") << shift)
    payload = body.to_bytes(len(data) - 4, "big")
    return payload + zlib.crc32(payload).to_bytes(4, "big")


@pytest.mark.parametrize("corr_codes", [(100, 120, 120), (-100, -120, 120), (126, 126, -126), (30, -40, 50)])
def test_received_correlations_are_shrunk_exactly_when_nearly_singular(corr_codes):
    corr = np.eye(3)
    corr[np.triu_indices(3, 1)] = np.array(corr_codes) / 127
    smallest = np.linalg.eigvalsh(corr + corr.T - np.eye(3))[0]
    data = with_pose_cov_codes(encode_message(make_message(2)), (10, 20, 30, *corr_codes))
    got = decode_message(data).pose_cov
    assert np.array_equal(got, reference_decoded((10, 20, 30), corr_codes))
    assert corr_eigenvalue(got) == pytest.approx(max(smallest, 1e-3), rel=1e-9)   # shrunk to 1e-3 only when below


def test_decoded_robot_arrays_are_read_only_and_numpy_integers_encode():
    msg = make_message(3, robots=(RobotReport((1.0, 2.0), np.eye(2), np.int64(-1), np.int64(13)),))
    dec = decode_message(encode_message(msg))
    assert (dec.robots[0].team, dec.robots[0].ident) == (-1, 13)
    for arr in (dec.robots[0].position, dec.robots[0].cov, dec.pose_cov, dec.ball_cov):
        assert arr.dtype == np.float64 and not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
    assert dec == decode_message(encode_message(dec)) and dec.robots[0].cov.shape == (2, 2)


# ---------------------------------------------------------------------------------------- bad bytes


@SETTINGS
@given(data=st.binary(max_size=200))
def test_random_bytes_are_rejected(data):
    with pytest.raises(MessageError) as err:
        decode_message(data)
    assert err.value.reason in ("truncated", "oversized", "bad_magic", "corrupted")


@SETTINGS
@given(ball=st.booleans(), n_robots=st.integers(0, 13), body=st.binary(min_size=130, max_size=130))
def test_random_bodies_with_valid_length_and_crc_decode_or_are_corrupted(ball, n_robots, body):
    size = message_size(ball, n_robots)
    if size > MAX_MESSAGE_BYTES:
        return
    random_bits = int.from_bytes(body[:8], "big") & ((1 << 56) - 1) & ~(0x1F << 2)   # all but magic, has_ball, count
    head = (0xC1 << 56) | random_bits | (int(ball) << 6) | (n_robots << 2)
    payload = (head.to_bytes(8, "big") + body[8:])[: size - 4]
    data = payload + zlib.crc32(payload).to_bytes(4, "big")
    try:
        msg = decode_message(data)
    except MessageError as err:
        assert err.reason == "corrupted"
    else:
        assert len(msg.robots) == n_robots and (msg.ball is not None) == ball
        assert np.linalg.eigvalsh(msg.pose_cov)[0] > 0


@pytest.mark.parametrize("n_robots,ball", [(0, False), (10, True)])
def test_every_single_bit_flip_is_rejected(n_robots, ball):
    data = encode_message(make_message(n_robots, ball))
    reasons = {}
    for bit in range(8 * len(data)):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 0x80 >> (bit % 8)
        with pytest.raises(MessageError) as err:
            decode_message(bytes(flipped))
        reasons[err.value.reason] = reasons.get(err.value.reason, 0) + 1
    # the magic byte (8 bits), has_ball and the robot count (5 bits) change the length; the CRC catches the rest.
    # No ball, 0 robots: every length flip asks for more bytes. Ball, 10 robots (0b1010): dropping the ball or
    # clearing the 8 or the 2 bit asks for fewer bytes, setting the 4 or the 1 bit for more.
    length_flips = {"truncated": 5} if n_robots == 0 else {"truncated": 2, "oversized": 3}
    assert reasons == {"bad_magic": 8, **length_flips, "corrupted": 8 * len(data) - 13}


# ---------------------------------------------------------------------------------------- receiver


def test_every_rejection_reason_is_counted_once():
    rx = MessageReceiver(agent_index=2, team=1, max_age=2.5)
    assert rx.counts == {"accepted": 0, **{r: 0 for r in REJECTION_REASONS}}
    good = encode_message(make_message(2, time=10.0, seq=100))
    assert rx.accept(good, now=10.5) == decode_message(good)
    corrupt = bytearray(good)
    corrupt[-1] ^= 1
    cases = [
        ("truncated", good[:-1], 10.5), ("oversized", good + b"\x00", 10.5), ("bad_magic", b"\x00" + good[1:], 10.5),
        ("corrupted", bytes(corrupt), 10.5), ("other_team", encode_message(make_message(2, team=0, seq=101)), 61.5),
        ("from_self", encode_message(make_message(2, sender=2, seq=101)), 61.5), ("replayed", good, 10.6),
        ("out_of_order", encode_message(make_message(2, time=10.2, seq=99)), 10.6),
        ("too_old", encode_message(make_message(2, time=10.0, seq=101)), 12.51),
        ("from_future", encode_message(make_message(2, time=10.7, seq=101)), 10.6),
    ]
    for reason, data, now in cases:
        assert rx.accept(data, now=now) is None, reason
    assert rx.counts == {"accepted": 1, **{r: 1 for r in REJECTION_REASONS}}
    assert rx.accept(encode_message(make_message(2, time=10.7, seq=101)), now=10.7) is not None  # rejections kept no state
    rx.reset()
    assert rx.counts == {"accepted": 0, **{r: 0 for r in REJECTION_REASONS}}
    assert rx.accept(good, now=10.5) is not None      # history forgotten


def test_sequence_numbers_wrap_as_serial_numbers():
    rx = MessageReceiver(agent_index=0, team=1)
    seqs = (65534, 65535, 0, 65535, 1, 32769, 32768, 1, 16, 40000)
    accepted = [rx.accept(encode_message(make_message(0, seq=seq)), now=61.37) is not None for seq in seqs]
    # 0 follows 65535; 65535 again is a replay; 32769 is exactly 2^15 after 1 (undefined: counted as older);
    # 32768 is newer than 1; 16 is older than 32768 (by 32752); 40000 is newer
    assert accepted == [True, True, True, False, True, False, True, False, False, True]
    assert (rx.counts["accepted"], rx.counts["replayed"], rx.counts["out_of_order"]) == (6, 2, 2)


@SETTINGS
@given(data=st.binary(max_size=160))
def test_receiver_never_raises_for_bad_bytes(data):
    rx = MessageReceiver(agent_index=0, team=0)
    assert rx.accept(data, now=1.0) is None
    assert rx.counts["accepted"] == 0 and sum(rx.counts.values()) == 1


def test_receiver_argument_errors():
    with pytest.raises(TypeError, match="needs bytes, got str"):
        MessageReceiver(0, 0).accept("hello", now=0.0)
    with pytest.raises(ValueError, match=re.escape("invalid MessageReceiver.accept: now=nan (must be a finite number)")):
        MessageReceiver(0, 0).accept(b"", now=math.nan)
    with pytest.raises(TypeError, match="needs bytes, got NoneType"):
        decode_message(None)
    for kwargs, text in (({"agent_index": 14, "team": 0}, "agent_index=14"), ({"agent_index": 0, "team": 2}, "team=2"),
                         ({"agent_index": 0, "team": 0, "max_age": 0.0}, "max_age=0.0")):
        with pytest.raises(ValueError, match=re.escape(f"invalid MessageReceiver: {text}")):
            MessageReceiver(**kwargs)
    with pytest.raises(ValueError, match="invalid MessageError: reason='lost'"):
        MessageError("lost")


# ---------------------------------------------------------------------------------------- encoder errors

NOT_PSD = np.diag([1.0, -1.0, 1.0])
ASYMMETRIC = np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]])
NAN_COV = np.array([[1.0, 0], [0, np.nan]])
ROBOT = RobotReport((0, 0), np.eye(2), 1)
BAD = [  # changes to a valid message, field name, value as quoted, why
    ({"sender": 14}, "sender", 14, "must be in 0..13"), ({"sender": -1}, "sender", -1, "must be in 0..13"),
    ({"team": 2}, "team", 2, "must be in 0..1"), ({"seq": 65536}, "seq", 65536, "must be in 0..65535"),
    ({"seq": 1.5}, "seq", 1.5, "must be an integer"), ({"flags": 256}, "flags", 256, "must be in 0..255"),
    ({"time": -0.5}, "time", -0.5, "must be a number in [0, 10485.75] s"),
    ({"time": math.nan}, "time", math.nan, "must be a number in [0, 10485.75] s"),
    ({"time": 20000.0}, "time", 20000.0, "must be a number in [0, 10485.75] s"),
    ({"pose": (0.0, math.nan, 0.0)}, "pose", np.array([0.0, math.nan, 0.0]), "must be finite"),
    ({"ball": (0.0, 0.0, math.inf, 0.0)}, "ball", np.array([0.0, 0.0, math.inf, 0.0]), "must be finite"),
    ({"ball_age": -1.0}, "ball_age", -1.0, "must be a number >= 0"),
    ({"ball_age": math.nan}, "ball_age", math.nan, "must be a number >= 0"),
    ({"pose_cov": NOT_PSD}, "pose_cov", NOT_PSD, "must be positive semi-definite; smallest eigenvalue -1"),
    ({"pose_cov": ASYMMETRIC}, "pose_cov", ASYMMETRIC, "must be symmetric"),
    ({"robots": (RobotReport((0, 0), np.eye(2), team=2),)}, "robots[0].team", 2, "must be in -1..1"),
    ({"robots": (ROBOT, RobotReport((0, 0), np.eye(2), 1, ident=14))}, "robots[1].ident", 14, "must be in 0..13 or one of (-1,)"),
    ({"robots": (ROBOT, RobotReport((0, 0), NAN_COV, 1))}, "robots[1].cov", NAN_COV, "must be finite"),
    ({"robots": (ROBOT, "robot")}, "robots[1]", "robot", "must be a RobotReport"),
]


@pytest.mark.parametrize("changes,name,value,why", BAD, ids=[f"{b[1]}={b[2]!r}"[:30] for b in BAD])
def test_encoder_errors_name_field_and_value(changes, name, value, why):
    msg = make_message(0, **changes)
    with pytest.raises(ValueError) as err:
        encode_message(msg)
    assert str(err.value) == f"invalid TeamMessage: {name}={value!r} ({why})"


def test_construction_and_budget_errors():
    with pytest.raises(ValueError, match=re.escape("invalid TeamMessage: pose has shape (2,) (must be (3,))")):
        make_message(0, pose=(1.0, 2.0))
    with pytest.raises(ValueError, match=re.escape("invalid TeamMessage: ball=None with ball_cov=")):
        make_message(0, ball=None)
    with pytest.raises(ValueError, match=re.escape("invalid RobotReport: cov has shape (3, 3) (must be (2, 2))")):
        RobotReport((0, 0), np.eye(3), 1)
    with pytest.raises(ValueError, match=re.escape("invalid max_bytes=129 (must be an integer in 38..128 for a message with")):
        encode_message(make_message(0), max_bytes=129)
    with pytest.raises(ValueError, match=re.escape("invalid max_bytes=21 (must be an integer in 22..128 for a message without")):
        encode_message(make_message(0, has_ball=False), max_bytes=21)


# ---------------------------------------------------------------------------------------- compiled encoder
# encode_arrays (codec_kernels.encode_body): the bytes of encode_message of the same message,
# always, and the kernel deciding by itself wherever encode_message needs no numpy reference


def message_fields(msg):
    """``encode_arrays``' arguments of a TeamMessage (its flags must be 0)."""
    r = msg.robots
    return (msg.sender, msg.team, float(msg.time), msg.seq, msg.pose, msg.pose_cov, msg.ball, msg.ball_cov,
            float(msg.ball_age), np.array([x.position for x in r]).reshape(-1, 2), np.array([x.cov for x in r]).reshape(-1, 2, 2),
            np.array([x.team for x in r], dtype=np.int64), np.array([x.ident for x in r], dtype=np.int64))


@pytest.fixture
def decided(monkeypatch):
    """[messages the kernel encoded, messages it left to encode_message, calls of
    encode_message's numpy references]."""
    counts = [0, 0, 0]
    kernel = messages_module.encode_body

    def counting(*args):
        n = kernel(*args)
        counts[0 if n >= 0 else 1] += 1
        return n

    monkeypatch.setattr(messages_module, "encode_body", counting)
    def counted(f):
        def reference(*args):
            counts[2] += 1
            return f(*args)
        return reference

    for name in ("_check_cov", "_sigma_codes", "_corr_matrix", "_dominates_exact"):
        monkeypatch.setattr(messages_module, name, counted(getattr(messages_module, name)))
    return counts


def test_the_kernel_decides_exactly_where_encode_message_needs_no_reference(decided):
    """Of 600 random messages (0 to 15 robots; one in three with a rank-deficient ball or
    pose covariance) every one gets encode_message's bytes, and the kernel encodes a
    message itself exactly when encode_message decides it without its numpy references
    (a shrunk correlation matrix, a code or test too close to call); so do the pinned
    messages."""
    gen = np.random.default_rng(0)
    kinds = np.zeros(2, dtype=int)  # decided by the kernel, left to encode_message
    for t in range(600):
        msg = make_message(int(gen.integers(0, 16)), bool(gen.integers(2)), seed=t, flags=0)
        if t % 3 == 0:
            a = gen.normal(size=(4, int(gen.integers(1, 4))))
            msg = dataclasses.replace(msg, ball_cov=a @ a.T if msg.ball is not None else None)
            a = gen.normal(size=(3, int(gen.integers(1, 3)))) * 10 ** gen.uniform(-3, 1)
            msg = dataclasses.replace(msg, pose_cov=a @ a.T)
        refs = decided[2]
        want = encode_message(msg)
        plain = decided[2] == refs
        before = decided[0]
        assert encode_arrays(*message_fields(msg)) == want, t
        assert (decided[0] > before) == plain, t
        kinds[0 if plain else 1] += 1
    assert (kinds > 100).all(), kinds
    for msg in pinned_messages():
        msg = dataclasses.replace(msg, flags=0)
        assert encode_arrays(*message_fields(msg)) == encode_message(msg)


@pytest.mark.parametrize("change, match", [
    (dict(pose=(0.0, math.nan, 0.0)), r"(?s)pose=.*must be finite"),
    (dict(seq=65536), r"seq=65536 \(must be in 0\.\.65535\)"),
    (dict(sender=14), r"sender=14 \(must be in 0\.\.13\)"),
    (dict(time=-0.5), r"time=-0\.5 \(must be a number"),
    (dict(ball_age=math.nan), r"ball_age=nan \(must be a number >= 0\)"),
    (dict(pose_cov=np.diag([1.0, -1.0, 1.0])), r"(?s)pose_cov=.*positive semi-definite"),
    (dict(ball_cov=np.array([[1.0, 0.5, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])), r"(?s)ball_cov=.*symmetric"),
])
def test_encode_arrays_raises_encode_messages_errors(change, match):
    msg = dataclasses.replace(make_message(2, flags=0), **change)
    with pytest.raises(ValueError, match=match):
        encode_message(msg)
    with pytest.raises(ValueError, match=match):
        encode_arrays(*message_fields(msg))


def test_encode_arrays_checks_its_robot_arrays():
    args = list(message_fields(make_message(3, flags=0)))
    args[-1] = args[-1][:2]
    with pytest.raises(ValueError, match=r"invalid message arrays: 3 positions, 3 covs, 3 teams and 2 idents"):
        encode_arrays(*args)
    args = list(message_fields(make_message(1, flags=0)))
    args[-3] = np.array([[[1.0, 0.0], [0.0, math.inf]]])
    with pytest.raises(ValueError, match=r"(?s)robots\[0\]\.cov=.*must be finite"):
        encode_arrays(*args)
    assert len(encode_arrays(*message_fields(make_message(0, flags=0, pose_cov=cov_from([0.1, 0.2, 0.3]))))) == 38


# ---------------------------------------------------------------------------------------- compiled decoder
# decode_row (codec_kernels.decode_body): the header fields and message_row of decode_message's
# message, bit for bit, or its error; the kernel decoding by itself wherever decode_message needs no
# numpy reference


def reference_row(data):
    """(sender, team, seq, message_row's bytes) of decode_message(data), or its error's reason."""
    try:
        msg = decode_message(data)
    except MessageError as err:
        return err.reason
    return msg.sender, msg.team, msg.seq, message_row(msg).tobytes()


def row_of(data):
    """decode_row(data) as reference_row gives it."""
    try:
        sender, team, seq, row = decode_row(data)
    except MessageError as err:
        return err.reason
    assert not row.flags.writeable
    return sender, team, seq, row.tobytes()


def test_decode_row_is_message_row_of_decode_message(monkeypatch):
    """Of 600 random messages (0 to 15 robots; one in three with a rank-deficient ball or
    pose covariance) decode_row gives the fields and row of decode_message's message, bit
    for bit (the position sigma is numpy's eigvalsh), and the kernel decodes a message
    itself exactly when decode_message needs no numpy reference (a shrunk correlation
    matrix): both happen often."""
    decided, references = [0, 0], [0]
    kernel, shrink = messages_module.decode_body, messages_module._corr_matrix

    def counting(*args):
        got = kernel(*args)
        decided[0 if got[0] else 1] += 1
        return got

    def counted(*args):
        references[0] += 1
        return shrink(*args)

    monkeypatch.setattr(messages_module, "decode_body", counting)
    monkeypatch.setattr(messages_module, "_corr_matrix", counted)
    gen = np.random.default_rng(1)
    for t in range(600):
        msg = make_message(int(gen.integers(0, 16)), bool(gen.integers(2)), seed=1000 + t)
        if t % 3 == 0:
            a = gen.normal(size=(4, int(gen.integers(1, 4))))
            msg = dataclasses.replace(msg, ball_cov=a @ a.T if msg.ball is not None else None)
            a = gen.normal(size=(3, int(gen.integers(1, 3)))) * 10 ** gen.uniform(-3, 1)
            msg = dataclasses.replace(msg, pose_cov=a @ a.T)
        data = encode_message(msg)
        before, refs = decided[0], references[0]
        want = reference_row(data)
        assert row_of(data) == want, t
        assert (decided[0] > before) == (references[0] == refs), t
    assert min(decided) > 25, decided


@SETTINGS
@given(ball=st.booleans(), n_robots=st.integers(0, 15), body=st.binary(min_size=130, max_size=130))
def test_decode_row_of_random_bodies_with_valid_length_and_crc(ball, n_robots, body):
    """Random bits that pass the frame checks (invalid codes, saturated correlations) give
    decode_message's row or its error."""
    size = message_size(ball, n_robots)
    if size > MAX_MESSAGE_BYTES:
        return
    random_bits = int.from_bytes(body[:8], "big") & ((1 << 56) - 1) & ~(0x1F << 2)
    head = (0xC1 << 56) | random_bits | (int(ball) << 6) | (n_robots << 2)
    payload = (head.to_bytes(8, "big") + body[8:])[: size - 4]
    data = payload + zlib.crc32(payload).to_bytes(4, "big")
    assert row_of(data) == reference_row(data)


@SETTINGS
@given(data=st.binary(max_size=160))
def test_decode_row_rejects_bad_bytes_as_decode_message(data):
    assert row_of(data) == reference_row(data) == row_of(bytearray(data))
    with pytest.raises(TypeError, match="decode_row needs bytes, got str"):
        decode_row("hello")


def test_accept_row_decides_and_counts_as_accept():
    """Two receivers, one fed through accept and one through accept_row, agree on every
    message of a stream with every rejection reason (repeated, reordered, late, early,
    other team, from itself, corrupted, cut): the same verdicts, the same counts, and
    each accepted row is the accepted message's message_row."""
    gen = np.random.default_rng(3)
    a, b = MessageReceiver(agent_index=1, team=1), MessageReceiver(agent_index=1, team=1)
    sent, seqs = [], [0] * 5
    for t in range(1500):
        now = 0.05 * t
        if sent and gen.random() < 0.2:
            data = sent[int(gen.integers(len(sent)))]  # a replay, or superseded
        else:
            sender = int(gen.integers(0, 5))
            seqs[sender] = (seqs[sender] + int(gen.integers(1, 3))) % 65536
            seq = seqs[sender] if gen.random() < 0.9 else int(gen.integers(0, 65536))
            msg = make_message(int(gen.integers(0, 5)), bool(gen.integers(2)), seed=t, sender=sender,
                               team=int(gen.random() < 0.95), seq=seq, time=max(round(now + gen.uniform(-2.9, 0.1), 2), 0.0))
            data = encode_message(msg)
            sent.append(data)
        if gen.random() < 0.08:
            k = int(gen.integers(len(data)))
            data = (data[:-3], data + b"\x00", b"\x00" + data[1:], data[:k] + bytes([data[k] ^ 4]) + data[k + 1:])[t % 4]
        msg, got = a.accept(data, now), b.accept_row(data, now)
        assert (msg is None) == (got is None), t
        if msg is not None:
            assert got[:2] == (msg.sender, msg.time) and got[2].tobytes() == message_row(msg).tobytes()
    assert a.counts == b.counts
    assert all(v > 10 for v in a.counts.values()), a.counts
    good = encode_message(make_message(1, time=61.0, seq=7, sender=0))
    got = MessageReceiver(agent_index=1, team=1).accept_row(bytearray(good), 62)  # any bytes-like, any real now
    assert got[:2] == (0, 61.0) and got[2].tobytes() == message_row(decode_message(good)).tobytes()
    with pytest.raises(TypeError, match="MessageReceiver.accept_row needs bytes, got str"):
        b.accept_row("hello", now=0.0)
    with pytest.raises(ValueError, match=re.escape("invalid MessageReceiver.accept_row: now=nan (must be a finite number)")):
        b.accept_row(b"", now=math.nan)


def test_the_receivers_forget_the_oldest_of_more_than_256_sequence_numbers():
    """Past 256 accepted messages of one sender the oldest sequence numbers are forgotten,
    alike in accept and accept_row: a forgotten one is superseded (out_of_order), a
    remembered one a replay."""
    a, b = MessageReceiver(agent_index=1, team=1), MessageReceiver(agent_index=1, team=1)
    for seq in range(1, 301):
        data = encode_message(make_message(0, time=3.0, seq=seq, sender=0))
        assert a.accept(data, 3.1) is not None and b.accept_row(data, 3.1) is not None
    for seq, reason in ((10, "out_of_order"), (100, "replayed"), (300, "replayed")):
        data = encode_message(make_message(0, time=3.0, seq=seq, sender=0))
        assert a.accept(data, 3.1) is None and b.accept_row(data, 3.1) is None
        assert a.counts[reason] == b.counts[reason] > 0, reason
    assert a.counts == b.counts and a.counts["accepted"] == 300
    assert (a.counts["out_of_order"], a.counts["replayed"]) == (1, 2)


def test_the_row_sigma_is_numpys_eigvalsh():
    """largest_eigenvalue2 (the row's position sigma, squared) is numpy's eigvalsh, bit for
    bit: on the decoded 2 x 2 pose covariances of every correlation code with every fifth
    pair of sigma codes (all 16.7 million pairs and codes agreed when this was written), on
    random, nearly singular and equal-diagonal ones, and on diagonal ones."""
    from numba import njit

    from estimators.linalg import largest_eigenvalue2

    @njit(cache=False)
    def largest(m, out):
        for k in range(len(m)):
            out[k] = largest_eigenvalue2(m[k, 0, 0], m[k, 1, 0], m[k, 1, 1])

    u = np.array(messages_module._SIGMAS)
    r = np.arange(-127, 128) * messages_module.CORRELATION_STEP
    u0, u1, rr = (x.ravel() for x in np.meshgrid(u[::5], u, r, indexing="ij"))
    xy = 0.5 * ((u0 * rr) * u1 + (u1 * rr) * u0)  # messages._decoded_rows
    gen = np.random.default_rng(0)
    n = 200_000
    a, c = 10 ** gen.uniform(-7, 3, (2, n))
    rho = np.concatenate([gen.uniform(-1, 1, n // 2), np.sign(gen.normal(size=n // 2)) * (1 - 10 ** gen.uniform(-16, -1, n // 2))])
    c[::4] = a[::4]
    b = rho * np.sqrt(a * c)
    b[::7] = 0.0
    m = np.empty((len(u0) + n, 2, 2))
    m[:, 0, 0], m[:, 1, 1] = np.concatenate([u0 * u0, a]), np.concatenate([u1 * u1, c])
    m[:, 0, 1] = m[:, 1, 0] = np.concatenate([xy, b])
    got = np.empty(len(m))
    largest(m, got)
    assert np.array_equal(got.view(np.int64), np.linalg.eigvalsh(m)[:, -1].view(np.int64))
    for k in range(0, len(m), 100_003):  # one matrix at a time, as message_row calls it
        assert got[k] == np.linalg.eigvalsh(m[k])[-1]
