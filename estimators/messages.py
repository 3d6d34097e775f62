"""The team message: a bit-packed binary codec for the 128-byte radio, and its validating receiver.

A :class:`TeamMessage` (the sender's pose, ball and tracked robots, all in the field frame)
is packed by :func:`encode_message` into at most :data:`MAX_MESSAGE_BYTES` and unpacked by
:func:`decode_message`; :class:`MessageReceiver` also rejects messages of the other team,
from itself, replayed, superseded, stale or from the future, and counts why.

Wire format (big-endian bit order; one byte of magic and version, the fields, zero bits up
to a whole byte, then ``zlib.crc32`` of every byte before it as 4 bytes):

=========================  ====  ==========================  =======================================
field                      bits  resolution                  range (encoding)
=========================  ====  ==========================  =======================================
magic + version            8     -                           0xC1 (magic 0xC, version 1)
sender                     4     1                           0..13
team                       1     -                           0 blue, 1 red
time                       20    10 ms (rounded down)        0..10485.75 s (2.9 h); beyond: error
seq                        16    1                           0..65535
flags                      8     -                           0..255
has_ball                   1     -                           ball block present
n_robots                   4     1                           0..15 robot blocks
pose x, y                  2x11  1 cm (nearest)              -10.24..10.23 m (saturated)
pose theta                 10    2 pi / 1024 (nearest)       (-pi, pi]
pose sigmas, correlations  6x8   see below                   xx, yy, tt; xy, xt, yt
ball x, y                  2x11  1 cm                        -10.24..10.23 m (saturated)
ball vx, vy                2x10  1 cm/s                      -5.12..5.11 m/s (saturated)
ball sigmas, correlations  10x8  see below                   4 sigmas; 01, 02, 03, 12, 13, 23
ball age                   8     0.1 s (rounded up)          0..25.5 s (saturated, inf allowed)
robot x, y (each robot)    2x11  1 cm                        -10.24..10.23 m (saturated)
robot sigmas, correlation  3x8   see below                   xx, yy; xy
robot team                 2     -                           0 unknown, 1 teammate, 2 opponent
robot ident                4     -                           0..13, 15 unknown
CRC-32                     32    -                           of all bytes before it
=========================  ====  ==========================  =======================================

Sizes: 22 B with no ball and no robot, 38 B with a ball, plus 52 bits (6.5 B) per robot
rounded up to whole bytes: pose, ball and 10 robots take 103 B; at most 13 robots fit in
128 B with a ball, 15 (the count's limit) without.

Covariances are sent as standard deviations and correlation coefficients. A standard
deviation (in its component's unit: m, rad or m/s) is log-quantised over [1 mm, 20 m] in
255 steps of ratio :data:`SIGMA_STEP` (1.0396) and rounded UP; smaller ones are sent as
1 mm, larger ones as 20 m (more than twice the field's length: nothing is known). A
correlation is sent in steps of 1/127 (nearest). Decoding is never overconfident: the
encoder picks the smallest shrink ``a`` in (0, 1/256, 1/64, 1/16, 1/4, 1) for which the
decoded covariance dominates the original (``P_decoded - P`` positive semi-definite), by
sending the covariance of ``P + a diag(P)`` (sigmas times ``sqrt(1 + a)``, correlations
divided by ``1 + a``), or else sigmas times ``sqrt(n)`` with no correlations. So a decoded
sigma is within +0..+3.96 % of the original when ``a = 0`` (always for uncorrelated
components), +0..+4.77 % with ``a <= 1/64``, +0..+7.2 % with ``a = 1/16``. Measured on
500 random 4x4 covariances (Wishart, 4 degrees of freedom: often nearly singular): a = 0
for 62 %, a <= 1/64 for all (0.15 % of 2000 needed 1/16). The decoder shrinks correlations toward 0 when
rounding left the correlation matrix's smallest eigenvalue below 1e-3, so decoded
covariances are always symmetric positive definite.
"""

from __future__ import annotations

import math
import numbers
import zlib
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["MAX_MESSAGE_BYTES", "RobotReport", "TeamMessage", "encode_message", "decode_message", "message_size",
           "MessageError", "REJECTION_REASONS", "MessageReceiver", "SIGMA_MIN", "SIGMA_MAX", "SIGMA_STEP"]

MAX_MESSAGE_BYTES = 128
MAX_AGENTS = 14                     # senders and identities 0..13
MAGIC_VERSION = 0xC1
POSITION_RESOLUTION = 0.01          # m
VELOCITY_RESOLUTION = 0.01          # m/s
HEADING_RESOLUTION = 2 * math.pi / 1024  # rad
TIME_RESOLUTION = 0.01              # s
BALL_AGE_RESOLUTION = 0.1           # s
SIGMA_MIN, SIGMA_MAX = 1e-3, 20.0   # m, rad or m/s
_SIGMA_CODES = 255
_LOG_STEP = math.log(SIGMA_MAX / SIGMA_MIN) / _SIGMA_CODES
SIGMA_STEP = math.exp(_LOG_STEP)    # ratio of consecutive sigma codes, 1.0396
CORRELATION_STEP = 1 / 127
_SHRINKS = (0.0, 2.0**-8, 2.0**-6, 2.0**-4, 2.0**-2, 1.0)
_MIN_CORR_EIGENVALUE = 1e-3
_UPPER = {n: np.triu_indices(n, 1) for n in (2, 3, 4)}   # correlation order: upper triangle, row by row
_HEADER_BITS, _POSE_BITS, _BALL_BITS, _ROBOT_BITS, _CRC_BYTES = 62, 80, 130, 52, 4
_MAX_ROBOTS = 15
_TIME_TICKS = (1 << 20) - 1
_TEAM_CODES = {0: 0, 1: 1, -1: 2}   # RobotReport.team -> 2-bit code
_UNKNOWN_IDENT = 15

REJECTION_REASONS = ("truncated", "oversized", "bad_magic", "corrupted", "other_team", "from_self",
                     "replayed", "out_of_order", "too_old", "from_future")


def _as_array(owner: str, name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """A read-only float64 copy of ``value`` of the given shape, or ValueError naming the field."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"invalid {owner}: {name}={value!r} (must be a numeric array of shape {shape})") from None
    if arr.shape != shape:
        raise ValueError(f"invalid {owner}: {name} has shape {arr.shape} (must be {shape})")
    arr.setflags(write=False)
    return arr


def _equal(a, b) -> bool:
    """Value equality of two dataclass instances whose fields may hold arrays."""
    if type(a) is not type(b):
        return NotImplemented
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        same = np.array_equal(x, y) if isinstance(x, np.ndarray) or isinstance(y, np.ndarray) else x == y
        if not same:
            return False
    return True


@dataclass(frozen=True)
class RobotReport:
    """One other robot the sender tracks, in the field frame.

    Attributes:
        position: (2,) x, y in m.
        cov: (2, 2) covariance of the position, m^2.
        team: +1 the sender's teammate, -1 an opponent, 0 unknown.
        ident: index in ``env.possible_agents`` when known, else -1.
    """

    position: np.ndarray
    cov: np.ndarray
    team: int
    ident: int = -1

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _as_array("RobotReport", "position", self.position, (2,)))
        object.__setattr__(self, "cov", _as_array("RobotReport", "cov", self.cov, (2, 2)))

    __eq__ = _equal
    __hash__ = None


@dataclass(frozen=True)
class TeamMessage:
    """What one robot tells its teammates (field frame, SI units; arrays are read-only copies).

    Attributes:
        sender: index of the sender in ``env.possible_agents`` (0..13).
        team: 0 blue, 1 red.
        time: seconds since reset when the message was made.
        seq: per-sender sequence number, 0..65535 (wraps).
        pose: (3,) the sender's own x, y (m), theta (rad) estimate.
        pose_cov: (3, 3) its covariance.
        ball: (4,) x, y (m), vx, vy (m/s) of the sender's ball estimate, or None.
        ball_cov: (4, 4) its covariance, or None (exactly when ``ball`` is None).
        ball_age: seconds since the sender's ball estimate was last updated by its own camera.
        robots: the other robots the sender tracks, most important first.
        flags: 8 bits for the sender's use.
    """

    sender: int
    team: int
    time: float
    seq: int
    pose: np.ndarray
    pose_cov: np.ndarray
    ball: np.ndarray | None
    ball_cov: np.ndarray | None
    ball_age: float = 0.0
    robots: tuple[RobotReport, ...] = ()
    flags: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", _as_array("TeamMessage", "pose", self.pose, (3,)))
        object.__setattr__(self, "pose_cov", _as_array("TeamMessage", "pose_cov", self.pose_cov, (3, 3)))
        if (self.ball is None) != (self.ball_cov is None):
            raise ValueError(f"invalid TeamMessage: ball={self.ball!r} with ball_cov={self.ball_cov!r} "
                             "(give both or neither)")
        if self.ball is not None:
            object.__setattr__(self, "ball", _as_array("TeamMessage", "ball", self.ball, (4,)))
            object.__setattr__(self, "ball_cov", _as_array("TeamMessage", "ball_cov", self.ball_cov, (4, 4)))
        object.__setattr__(self, "robots", tuple(self.robots))

    __eq__ = _equal
    __hash__ = None


class MessageError(ValueError):
    """A received message was rejected; ``reason`` is one of :data:`REJECTION_REASONS`."""

    def __init__(self, reason: str, detail: str = "") -> None:
        if reason not in REJECTION_REASONS:
            raise ValueError(f"invalid MessageError: reason={reason!r} (must be one of {REJECTION_REASONS})")
        super().__init__(f"message rejected ({reason}){': ' + detail if detail else ''}")
        self.reason = reason


# ----------------------------------------------------------------------------- validation

def _fail(name: str, value, why: str):
    raise ValueError(f"invalid TeamMessage: {name}={value!r} ({why})")


def _check_int(name: str, value, low: int, high: int, allowed: tuple[int, ...] = ()) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _fail(name, value, "must be an integer")
    if not (low <= value <= high or value in allowed):
        _fail(name, value, f"must be in {low}..{high}" + (f" or one of {allowed}" if allowed else ""))
    return int(value)


def _check_finite(name: str, value) -> None:
    if not np.all(np.isfinite(value)):
        _fail(name, value, "must be finite")


def _check_cov(name: str, cov: np.ndarray) -> np.ndarray:
    """The symmetrised ``cov``, or ValueError when it is not finite, symmetric and PSD."""
    _check_finite(name, cov)
    scale = max(float(np.max(np.abs(cov))), 1e-300)
    if np.max(np.abs(cov - cov.T)) > 1e-6 * scale:
        _fail(name, cov, "must be symmetric")
    sym = 0.5 * (cov + cov.T)
    smallest = float(np.linalg.eigvalsh(sym)[0])
    if smallest < -1e-9 * scale:
        _fail(name, cov, f"must be positive semi-definite; smallest eigenvalue {smallest:.3g}")
    return sym


# ----------------------------------------------------------------------------- bits

class _Bits:
    """Big-endian bit writer/reader over one Python integer."""

    def __init__(self, value: int = 0, nbits: int = 0) -> None:
        self.value, self.nbits, self.pos = value, nbits, 0

    def put(self, code: int, nbits: int) -> None:
        self.value = (self.value << nbits) | (code & ((1 << nbits) - 1))
        self.nbits += nbits

    def take(self, nbits: int, signed: bool = False) -> int:
        self.pos += nbits
        code = (self.value >> (self.nbits - self.pos)) & ((1 << nbits) - 1)
        return code - (1 << nbits) if signed and code >> (nbits - 1) else code


def _fixed(value: float, resolution: float, nbits: int) -> int:
    """Nearest signed code of ``value`` in steps of ``resolution``, saturated to ``nbits``."""
    half = 1 << (nbits - 1)
    return int(min(max(round(value / resolution), -half), half - 1))


def _sigma_codes(sigmas: np.ndarray) -> np.ndarray:
    """Codes of standard deviations, rounded up (1e-9 of a step of slack keeps decoded sigmas fixed points)."""
    ratio = np.log(np.maximum(sigmas, SIGMA_MIN) / SIGMA_MIN) / _LOG_STEP
    return np.clip(np.ceil(ratio - 1e-9), 0, _SIGMA_CODES).astype(np.int64)


def _cov_from_codes(sigma_codes: np.ndarray, corr_codes: np.ndarray) -> np.ndarray:
    """(n, n) covariance from n sigma codes and the n(n-1)/2 correlation codes of its upper triangle."""
    n = sigma_codes.size
    sigmas = SIGMA_MIN * np.exp(sigma_codes * _LOG_STEP)
    corr = np.eye(n)
    iu = _UPPER[n]
    corr[iu] = corr_codes * CORRELATION_STEP
    corr.T[iu] = corr[iu]
    smallest = float(np.linalg.eigvalsh(corr)[0])
    if smallest < _MIN_CORR_EIGENVALUE:            # shrink toward I: eigenvalues (1 - w) lam + w
        w = (_MIN_CORR_EIGENVALUE - smallest) / (1.0 - smallest)
        corr = (1.0 - w) * corr + w * np.eye(n)
    cov = sigmas[:, None] * corr * sigmas[None, :]
    return 0.5 * (cov + cov.T)                       # exactly symmetric


def _cov_codes(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sigma and correlation codes of ``cov`` whose decoded covariance dominates it (module doc)."""
    n = cov.shape[0]
    floor = np.maximum(SIGMA_MIN**2 - np.diag(cov), 0.0)
    target = cov + np.diag(floor)                   # sigmas of at least SIGMA_MIN; target >= cov
    sigmas = np.sqrt(np.diag(target))
    corr = (target / sigmas[:, None] / sigmas[None, :])[_UPPER[n]]
    for a in _SHRINKS:                              # send P + a diag(P): dominates P by a diag(P)
        s_codes = _sigma_codes(sigmas * math.sqrt(1.0 + a))
        c_codes = np.clip(np.rint(corr / (1.0 + a) / CORRELATION_STEP), -127, 127).astype(np.int64)
        decoded = _cov_from_codes(s_codes, c_codes)
        scale = 1.0 / np.sqrt(np.diag(decoded))
        if np.linalg.eigvalsh((decoded - target) * scale[:, None] * scale[None, :])[0] >= -1e-9:
            return s_codes, c_codes
    return _sigma_codes(sigmas * math.sqrt(n)), np.zeros(corr.size, np.int64)  # diag(n P) >= P


def _put_cov(bits: _Bits, cov: np.ndarray) -> None:
    for code in np.concatenate(_cov_codes(cov)):
        bits.put(int(code), 8)


def _take_cov(bits: _Bits, n: int) -> np.ndarray:
    s_codes = np.array([bits.take(8) for _ in range(n)])
    c_codes = np.array([bits.take(8, signed=True) for _ in range(n * (n - 1) // 2)])
    if np.any(c_codes < -127):
        raise MessageError("corrupted", "correlation code -128")
    return _cov_from_codes(s_codes, c_codes)


# ----------------------------------------------------------------------------- codec

def message_size(has_ball: bool, n_robots: int) -> int:
    """Bytes of an encoded message with or without a ball block and ``n_robots`` robot blocks."""
    bits = _HEADER_BITS + _POSE_BITS + (_BALL_BITS if has_ball else 0) + _ROBOT_BITS * n_robots
    return (bits + 7) // 8 + _CRC_BYTES


def _check_message(msg: TeamMessage) -> None:
    """ValueError naming the field and value for anything :func:`encode_message` cannot encode."""
    _check_int("sender", msg.sender, 0, MAX_AGENTS - 1)
    _check_int("team", msg.team, 0, 1)
    _check_int("seq", msg.seq, 0, 65535)
    _check_int("flags", msg.flags, 0, 255)
    if not (isinstance(msg.time, numbers.Real) and 0 <= msg.time <= _TIME_TICKS * TIME_RESOLUTION):
        _fail("time", msg.time, f"must be a number in [0, {_TIME_TICKS * TIME_RESOLUTION}] s")
    _check_finite("pose", msg.pose)
    if msg.ball is not None:
        _check_finite("ball", msg.ball)
    if not (isinstance(msg.ball_age, numbers.Real) and msg.ball_age >= 0):   # NaN fails too; inf saturates
        _fail("ball_age", msg.ball_age, "must be a number >= 0")
    for i, robot in enumerate(msg.robots):
        if not isinstance(robot, RobotReport):
            _fail(f"robots[{i}]", robot, "must be a RobotReport")
        _check_finite(f"robots[{i}].position", robot.position)
        _check_int(f"robots[{i}].team", robot.team, -1, 1)
        _check_int(f"robots[{i}].ident", robot.ident, 0, MAX_AGENTS - 1, allowed=(-1,))


def _put_ball(bits: _Bits, msg: TeamMessage, cov: np.ndarray) -> None:
    for value, res, n in zip(msg.ball, (POSITION_RESOLUTION,) * 2 + (VELOCITY_RESOLUTION,) * 2, (11, 11, 10, 10)):
        bits.put(_fixed(value, res, n), n)
    _put_cov(bits, cov)
    bits.put(math.ceil(min(msg.ball_age / BALL_AGE_RESOLUTION, 255.0) - 1e-6), 8)   # rounded up: never younger


def _put_robot(bits: _Bits, robot: RobotReport, cov: np.ndarray) -> None:
    bits.put(_fixed(robot.position[0], POSITION_RESOLUTION, 11), 11)
    bits.put(_fixed(robot.position[1], POSITION_RESOLUTION, 11), 11)
    _put_cov(bits, cov)
    bits.put(_TEAM_CODES[robot.team], 2)
    bits.put(_UNKNOWN_IDENT if robot.ident < 0 else robot.ident, 4)


def encode_message(msg: TeamMessage, max_bytes: int = MAX_MESSAGE_BYTES) -> bytes:
    """Pack ``msg`` (format in the module doc) into at most ``max_bytes`` bytes.

    Args:
        msg: the message; arrays in the field frame, SI units.
        max_bytes: budget in bytes, at least :func:`message_size` of ``msg`` with no robots.

    Returns:
        :func:`message_size` ``(msg.ball is not None, k)`` bytes, ``k`` the number of robots
        packed: the first ones of ``msg.robots`` that fit (at most 15); later ones are dropped.

    Raises:
        ValueError: naming the field and value that cannot be encoded (NaN, out of range,
            a covariance that is not symmetric positive semi-definite), or a ``max_bytes``
            outside [:func:`message_size` of this message with no robots, 128].
    """
    has_ball = msg.ball is not None
    smallest = message_size(has_ball, 0)
    if isinstance(max_bytes, bool) or not (isinstance(max_bytes, numbers.Integral) and smallest <= max_bytes <= MAX_MESSAGE_BYTES):
        raise ValueError(f"invalid max_bytes={max_bytes!r} (must be an integer in {smallest}..{MAX_MESSAGE_BYTES} "
                         f"for a message {'with' if has_ball else 'without'} a ball)")
    _check_message(msg)
    pose_cov = _check_cov("pose_cov", msg.pose_cov)
    ball_cov = _check_cov("ball_cov", msg.ball_cov) if has_ball else None
    robot_covs = [_check_cov(f"robots[{i}].cov", r.cov) for i, r in enumerate(msg.robots)]
    free_bits = 8 * (max_bytes - _CRC_BYTES) - _HEADER_BITS - _POSE_BITS - (_BALL_BITS if has_ball else 0)
    n_robots = min(len(msg.robots), _MAX_ROBOTS, free_bits // _ROBOT_BITS)
    bits = _Bits()
    for code, n in ((MAGIC_VERSION, 8), (msg.sender, 4), (msg.team, 1),
                    (math.floor(msg.time / TIME_RESOLUTION + 1e-6), 20),   # rounded down: never from the future
                    (msg.seq, 16), (msg.flags, 8), (int(has_ball), 1), (n_robots, 4),
                    (_fixed(msg.pose[0], POSITION_RESOLUTION, 11), 11), (_fixed(msg.pose[1], POSITION_RESOLUTION, 11), 11),
                    (round(msg.pose[2] / HEADING_RESOLUTION) % 1024, 10)):
        bits.put(int(code), n)
    _put_cov(bits, pose_cov)
    if has_ball:
        _put_ball(bits, msg, ball_cov)
    for robot, cov in zip(msg.robots[:n_robots], robot_covs):
        _put_robot(bits, robot, cov)
    bits.put(0, -bits.nbits % 8)
    body = bits.value.to_bytes(bits.nbits // 8, "big")
    return body + zlib.crc32(body).to_bytes(_CRC_BYTES, "big")


def _check_frame(data: bytes) -> tuple[bool, int]:
    """Reject by length, magic and CRC (in that order); return (has_ball, n_robots) from the header."""
    size = len(data)
    if size > MAX_MESSAGE_BYTES:
        raise MessageError("oversized", f"{size} B > {MAX_MESSAGE_BYTES} B")
    if size == 0:
        raise MessageError("truncated", "0 B")
    if data[0] != MAGIC_VERSION:
        raise MessageError("bad_magic", f"first byte 0x{data[0]:02x} (expected 0x{MAGIC_VERSION:02x})")
    if size < message_size(False, 0):
        raise MessageError("truncated", f"{size} B < {message_size(False, 0)} B (the smallest message)")
    header = _Bits(int.from_bytes(data[:8], "big"), 64)
    header.take(57)
    has_ball, n_robots = bool(header.take(1)), header.take(4)
    expected = message_size(has_ball, n_robots)
    if size != expected:
        raise MessageError("truncated" if size < expected else "oversized",
                           f"{size} B for a header implying {expected} B")
    if zlib.crc32(data[:-_CRC_BYTES]) != int.from_bytes(data[-_CRC_BYTES:], "big"):
        raise MessageError("corrupted", "CRC-32 mismatch")
    return has_ball, n_robots


def decode_message(data: bytes) -> TeamMessage:
    """Unpack a message made by :func:`encode_message`.

    Returns:
        The message, values at the resolutions of the module doc, covariances symmetric
        positive definite and at least the sender's (``P_decoded - P`` PSD).

    Raises:
        TypeError: ``data`` is not bytes-like.
        MessageError: ``data`` is not a valid message (``reason`` says why: truncated,
            oversized, bad_magic or corrupted, the last also for a valid CRC over invalid codes).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"decode_message needs bytes, got {type(data).__name__}")
    data = bytes(data)
    has_ball, n_robots = _check_frame(data)
    bits = _Bits(int.from_bytes(data[:-_CRC_BYTES], "big"), 8 * (len(data) - _CRC_BYTES))
    bits.take(8)
    sender, team, ticks, seq, flags = bits.take(4), bits.take(1), bits.take(20), bits.take(16), bits.take(8)
    bits.take(5)
    if sender >= MAX_AGENTS:
        raise MessageError("corrupted", f"sender code {sender}")
    x, y = bits.take(11, True) * POSITION_RESOLUTION, bits.take(11, True) * POSITION_RESOLUTION
    theta = bits.take(10) * HEADING_RESOLUTION
    pose = (x, y, theta - 2 * math.pi if theta > math.pi else theta)
    pose_cov = _take_cov(bits, 3)
    ball = ball_cov = None
    ball_age = 0.0
    if has_ball:
        ball = tuple(bits.take(n, True) * res for n, res in ((11, POSITION_RESOLUTION), (11, POSITION_RESOLUTION),
                                                              (10, VELOCITY_RESOLUTION), (10, VELOCITY_RESOLUTION)))
        ball_cov = _take_cov(bits, 4)
        ball_age = bits.take(8) * BALL_AGE_RESOLUTION
    robots = tuple(_take_robot(bits) for _ in range(n_robots))
    return TeamMessage(sender=sender, team=team, time=ticks * TIME_RESOLUTION, seq=seq, pose=pose, pose_cov=pose_cov,
                       ball=ball, ball_cov=ball_cov, ball_age=ball_age, robots=robots, flags=flags)


def _take_robot(bits: _Bits) -> RobotReport:
    position = (bits.take(11, True) * POSITION_RESOLUTION, bits.take(11, True) * POSITION_RESOLUTION)
    cov = _take_cov(bits, 2)
    team_code, ident = bits.take(2), bits.take(4)
    if team_code == 3 or ident == MAX_AGENTS:
        raise MessageError("corrupted", f"robot team code {team_code}, ident code {ident}")
    return RobotReport(position=position, cov=cov, team=(0, 1, -1)[team_code], ident=-1 if ident == _UNKNOWN_IDENT else ident)


# ----------------------------------------------------------------------------- receiver

class MessageReceiver:
    """Validation state of one receiving robot.

    :meth:`accept` decodes a message and rejects it, in this order, when the bytes are
    invalid (``truncated``, ``oversized``, ``bad_magic``, ``corrupted``), when it comes
    from the other team (``other_team``) or from this robot (``from_self``), when its
    ``seq`` was already accepted from that sender (``replayed``) or is older than the
    newest accepted one (``out_of_order``: serial-number arithmetic modulo 2^16 as in
    RFC 1982, a difference of exactly 2^15 counting as older; every message carries the
    sender's whole latest state, so an older one is superseded), when ``now - time >
    max_age`` (``too_old``) or ``time > now + 1e-6`` (``from_future``). Only accepted
    messages change the state.

    Args:
        agent_index: index of the receiving robot in ``env.possible_agents`` (0..13).
        team: its team, 0 blue or 1 red.
        max_age: oldest message accepted, s (> 0).

    Attributes:
        counts: "accepted" and every reason of :data:`REJECTION_REASONS` -> number of
            messages since construction or the last :meth:`reset`.
    """

    _MEMORY = 256   # accepted sequence numbers remembered per sender

    def __init__(self, agent_index: int, team: int, max_age: float = 2.5) -> None:
        for name, value, high in (("agent_index", agent_index, MAX_AGENTS - 1), ("team", team, 1)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 0 <= value <= high:
                raise ValueError(f"invalid MessageReceiver: {name}={value!r} (must be an integer in 0..{high})")
        if isinstance(max_age, bool) or not isinstance(max_age, numbers.Real) or not 0 < max_age < math.inf:
            raise ValueError(f"invalid MessageReceiver: max_age={max_age!r} (must be a finite number > 0)")
        self.agent_index, self.team, self.max_age = int(agent_index), int(team), float(max_age)
        self.reset()

    def reset(self) -> None:
        """Forget every sender's sequence numbers and zero the counts (call on env reset)."""
        self.counts: dict[str, int] = {"accepted": 0, **{reason: 0 for reason in REJECTION_REASONS}}
        self._newest: dict[int, int] = {}
        self._seen: dict[int, deque[int]] = {}

    def accept(self, data: bytes, now: float) -> TeamMessage | None:
        """The decoded message if it passes every check (class doc), else None with the reason counted.

        Args:
            data: the received payload.
            now: the receiver's time, s since reset.

        Raises:
            TypeError: ``data`` is not bytes-like (bad bytes never raise).
            ValueError: ``now`` is not a finite number.
        """
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"MessageReceiver.accept needs bytes, got {type(data).__name__}")
        if isinstance(now, bool) or not isinstance(now, numbers.Real) or not math.isfinite(now):
            raise ValueError(f"invalid MessageReceiver.accept: now={now!r} (must be a finite number)")
        try:
            msg = decode_message(data)
        except MessageError as err:
            return self._reject(err.reason)
        reason = self._reason(msg, float(now))
        if reason is not None:
            return self._reject(reason)
        self._newest[msg.sender] = msg.seq
        self._seen.setdefault(msg.sender, deque(maxlen=self._MEMORY)).append(msg.seq)
        self.counts["accepted"] += 1
        return msg

    def _reason(self, msg: TeamMessage, now: float) -> str | None:
        if msg.team != self.team:
            return "other_team"
        if msg.sender == self.agent_index:
            return "from_self"
        if msg.seq in self._seen.get(msg.sender, ()):
            return "replayed"
        newest = self._newest.get(msg.sender)
        if newest is not None and not 0 < (msg.seq - newest) % 65536 < 32768:
            return "out_of_order"
        if now - msg.time > self.max_age:
            return "too_old"
        if msg.time > now + 1e-6:
            return "from_future"
        return None

    def _reject(self, reason: str) -> None:
        self.counts[reason] += 1
        return None
