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

Both directions compute in plain Python floats (about 0.12 ms to encode and 0.04 ms to
decode a message with a ball and 10 robots): eigenvalue tests in closed form (2x2) or by
LDL' pivots (3x3, 4x4), with margins a thousand times their rounding or more, ``math.log`` in
place of ``np.log``; whenever a test or a code is too close to call, the straightforward
numpy formulation (``np.linalg.eigvalsh``) decides, so the bytes and decoded values are
exactly those of that formulation. The hot paths skip the message objects:
:func:`encode_arrays` encodes the fields as arrays and :func:`decode_row` decodes into one
row of floats (:func:`message_row`), each in one compiled call
(:mod:`estimators.codec_kernels`) that hands over to the Python codec wherever that would
ask its numpy reference or raise.
"""

from __future__ import annotations

import functools
import math
import numbers
import zlib
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from .codec_kernels import decode_body, encode_body
from .report_kernels import ROW_HEAD, ROW_ROBOT, ROW_WIDTH

__all__ = ["MAX_MESSAGE_BYTES", "RobotReport", "TeamMessage", "encode_message", "encode_arrays", "decode_message", "message_size",
           "message_row", "decode_row",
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
_SHRINK_STEPS = tuple((math.sqrt(1.0 + a), 1.0 + a, math.log(math.sqrt(1.0 + a)) / _LOG_STEP) for a in _SHRINKS)
_SQRT2 = math.sqrt(2.0)
_SIGMA_MIN2 = SIGMA_MIN**2
_NEAR_ONE = 1.0 - 1e-10
_SQRT2_SHIFT = math.log(_SQRT2) / _LOG_STEP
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
    if type(value) is not int and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
        _fail(name, value, "must be an integer")
    if not (low <= value <= high or value in allowed):
        _fail(name, value, f"must be in {low}..{high}" + (f" or one of {allowed}" if allowed else ""))
    return int(value)


def _check_finite(name: str, value: np.ndarray) -> None:
    if not all(map(math.isfinite, value.ravel().tolist())):
        _fail(name, value, "must be finite")


def _check_cov(name: str, cov: np.ndarray) -> np.ndarray:
    """The symmetrised ``cov``, or ValueError when it is not finite, symmetric and PSD (the reference check)."""
    _check_finite(name, cov)
    scale = max(float(np.max(np.abs(cov))), 1e-300)
    if np.max(np.abs(cov - cov.T)) > 1e-6 * scale:
        _fail(name, cov, "must be symmetric")
    sym = 0.5 * (cov + cov.T)
    smallest = float(np.linalg.eigvalsh(sym)[0])
    if smallest < -1e-9 * scale:
        _fail(name, cov, f"must be positive semi-definite; smallest eigenvalue {smallest:.3g}")
    return sym


def _checked_rows(name: str, cov: np.ndarray) -> list[list[float]]:
    """:func:`_check_cov` as (n, n) nested lists: decided in plain floats, by the reference when in doubt."""
    rows = cov.tolist()
    flat = [v for row in rows for v in row]
    if all(map(math.isfinite, flat)):
        n, scale = len(rows), max(max(map(abs, flat)), 1e-300)
        if max(abs(rows[i][j] - rows[j][i]) for i in range(n) for j in range(i)) <= 1e-6 * scale:
            sym = [[0.5 * (rows[i][j] + rows[j][i]) for j in range(n)] for i in range(n)]   # as 0.5 (cov + cov')
            if _lowest_eigenvalue_above(sym, -1e-9 * scale, 1e-11 * scale, scale):
                return sym
    return _check_cov(name, cov).tolist()   # raises, or decides a PSD test too close to call


# ----------------------------------------------------------------------------- eigenvalue tests

def _positive_definite(m: list[list[float]], shift: float) -> bool:
    """Whether every pivot of the LDL' factorisation of ``m - shift I`` ((n, n), n in 2..4, lower triangle read) is > 0."""
    p0 = m[0][0] - shift
    if not p0 > 0.0:
        return False
    l10 = m[1][0] / p0
    p1 = (m[1][1] - shift) - l10 * m[1][0]
    if not p1 > 0.0:
        return False
    if len(m) == 2:
        return True
    l20 = m[2][0] / p0
    a21 = m[2][1] - l20 * m[1][0]                    # Schur complements, unrolled
    p2 = (m[2][2] - shift) - l20 * m[2][0] - (a21 / p1) * a21
    if not p2 > 0.0:
        return False
    if len(m) == 3:
        return True
    l30 = m[3][0] / p0
    a31 = m[3][1] - l30 * m[1][0]
    a32 = m[3][2] - l30 * m[2][0] - (a31 / p1) * a21
    return (m[3][3] - shift) - l30 * m[3][0] - (a31 / p1) * a31 - (a32 / p2) * a32 > 0.0


def _lowest_eigenvalue_above(rows: list[list[float]], bound: float, tol: float, size: float) -> bool | None:
    """Whether the smallest eigenvalue of the symmetric ``rows`` is above ``bound``; None when too close to call.

    True when it is surely above ``bound + tol``, False when surely below ``bound - tol`` (a
    factorisation's rounding, about 1e-15 ``size``, is far below ``tol``), None in between or
    when ``size`` (the largest magnitude of an entry) is outside [1e-100, 1e100], where
    plain floats could under- or overflow: then the caller asks ``np.linalg.eigvalsh``.
    """
    if not 1e-100 <= size <= 1e100:
        return None
    if _positive_definite(rows, bound + tol):
        return True
    return False if not _positive_definite(rows, bound - tol) else None


# ----------------------------------------------------------------------------- covariance codes

def _sigma_codes(sigmas: np.ndarray) -> np.ndarray:
    """Codes of standard deviations, rounded up (1e-9 of a step of slack keeps decoded sigmas fixed points)."""
    ratio = np.log(np.maximum(sigmas, SIGMA_MIN) / SIGMA_MIN) / _LOG_STEP
    return np.clip(np.ceil(ratio - 1e-9), 0, _SIGMA_CODES).astype(np.int64)


def _log_ratios(sigmas: list[float]) -> list[float]:
    """Sigmas in steps above SIGMA_MIN, less the 1e-9 of slack of :func:`_sigma_codes`."""
    return [math.log(max(s, SIGMA_MIN) / SIGMA_MIN) / _LOG_STEP - 1e-9 for s in sigmas]


def _sigma_codes_fast(sigmas: list[float], ratios: list[float], root: float, shift: float) -> list[int]:
    """:func:`_sigma_codes` of ``sigmas * root`` from their :func:`_log_ratios` (``shift`` = log(root) in steps).

    A ratio here differs from the reference's (``np.log`` of the scaled sigma) by about 1e-13
    at most, so away from a code boundary both round up to the same code; within 1e-10 of one
    the reference decides.
    """
    codes = []
    for ratio in ratios:
        ratio += shift
        code = math.ceil(ratio)
        if not 1e-10 < code - ratio < _NEAR_ONE:      # near a code boundary
            return _sigma_codes(np.array(sigmas) * root).tolist()
        codes.append(code if code < _SIGMA_CODES else _SIGMA_CODES)
    return codes


def _corr_matrix(corr_codes: np.ndarray, n: int) -> np.ndarray:
    """(n, n) decoded correlation matrix, shrunk toward I when its smallest eigenvalue is below 1e-3."""
    corr = np.eye(n)
    iu = _UPPER[n]
    corr[iu] = corr_codes * CORRELATION_STEP
    corr.T[iu] = corr[iu]
    smallest = float(np.linalg.eigvalsh(corr)[0])
    if smallest < _MIN_CORR_EIGENVALUE:            # shrink toward I: eigenvalues (1 - w) lam + w
        w = (_MIN_CORR_EIGENVALUE - smallest) / (1.0 - smallest)
        corr = (1.0 - w) * corr + w * np.eye(n)
    return corr


_SIGMAS = tuple((SIGMA_MIN * np.exp(np.arange(_SIGMA_CODES + 1) * _LOG_STEP)).tolist())   # decoded sigma of each code
_PAIRS = {n: tuple(zip(*(iu.tolist() for iu in _UPPER[n]))) for n in (2, 3, 4)}
_SATURATED_CORR = {c: _corr_matrix(np.array([c]), 2).tolist() for c in (-127, 127)}    # the only shrunk 2x2 ones


def _corr_rows(corr_codes: list[int], n: int) -> list[list[float]] | None:
    """The (n, n) decoded correlation matrix of :func:`_corr_matrix` (n = 3, 4), or None when it is not shrunk.

    Not shrunk when the LDL' pivots of ``corr - (1e-3 + 1e-9) I`` are positive (rounding about
    1e-15), else decided by the reference.
    """
    r = [code * CORRELATION_STEP for code in corr_codes]
    if n == 3:
        rows = [[1.0, r[0], r[1]], [r[0], 1.0, r[2]], [r[1], r[2], 1.0]]
    else:
        rows = [[1.0, r[0], r[1], r[2]], [r[0], 1.0, r[3], r[4]], [r[1], r[3], 1.0, r[5]], [r[2], r[4], r[5], 1.0]]
    if _positive_definite(rows, _MIN_CORR_EIGENVALUE + 1e-9):
        return None
    return _corr_matrix(np.array(corr_codes), n).tolist()


def _decoded_rows(sigma_codes: list[int], corr_codes: list[int]) -> list[list[float]]:
    """(n, n) covariance (n = 3, 4) from n sigma codes and the n(n-1)/2 correlation codes of its upper triangle.

    Exactly symmetric: ``0.5 (C + C')`` of ``C = sigma_i corr_ij sigma_j``, in this order of operations.
    """
    n = len(sigma_codes)
    s = [_SIGMAS[code] for code in sigma_codes]
    k = _corr_rows(corr_codes, n)
    rows = [[si * si if i == j else 0.0 for j in range(n)] for i, si in enumerate(s)]   # (s 1) s, twice, halved
    if k is None:
        for (i, j), code in zip(_PAIRS[n], corr_codes):
            r = code * CORRELATION_STEP
            rows[i][j] = rows[j][i] = 0.5 * ((s[i] * r) * s[j] + (s[j] * r) * s[i])
        return rows
    for i in range(n):
        for j in range(i + 1):
            rows[i][j] = rows[j][i] = 0.5 * ((s[i] * k[i][j]) * s[j] + (s[j] * k[j][i]) * s[i])   # the same sum both ways
    return rows


def _dominates_exact(decoded: list[list[float]], sym: list[list[float]], scale: list[float]) -> bool:
    """The reference test: ``decoded - target`` PSD, scaled by the decoded sigmas, with -1e-9 of slack."""
    sym_arr, scale_arr = np.array(sym), np.array(scale)
    target = sym_arr + np.diag(np.maximum(SIGMA_MIN**2 - np.diag(sym_arr), 0.0))
    return bool(np.linalg.eigvalsh((np.array(decoded) - target) * scale_arr[:, None] * scale_arr[None, :])[0] >= -1e-9)


def _dominates(decoded: list[list[float]], sym: list[list[float]], target_diag: list[float]) -> bool:
    """:func:`_dominates_exact` by LDL' pivots in plain floats, by the reference when too close to call."""
    scale = [1.0 / math.sqrt(row[i]) for i, row in enumerate(decoded)]
    diff = [[((d - t) * v) * w for d, t, w in zip(row, sym_row[:i], scale)] + [((row[i] - target_diag[i]) * v) * v]
            for i, (row, sym_row, v) in enumerate(zip(decoded, sym, scale))]   # lower triangle of (D - T) / (s s')
    size = 1.0 + max(max(map(abs, row)) for row in diff)
    verdict = _lowest_eigenvalue_above(diff, -1e-9, 1e-11 * size, size)
    return _dominates_exact(decoded, sym, scale) if verdict is None else verdict


def _cov_codes(sym: list[list[float]]) -> list[int]:
    """Sigma then correlation codes of the symmetric ``sym`` whose decoded covariance dominates it (module doc)."""
    n = len(sym)
    target_diag = [d + max(_SIGMA_MIN2 - d, 0.0) for d in (sym[i][i] for i in range(n))]   # sigmas >= SIGMA_MIN
    sigmas = [math.sqrt(t) for t in target_diag]
    ratios = _log_ratios(sigmas)
    corr = [(sym[i][j] / sigmas[i]) / sigmas[j] for i, j in _PAIRS[n]]
    failed = None
    for root, factor, shift in _SHRINK_STEPS:         # send P + a diag(P): dominates P by a diag(P)
        codes = _sigma_codes_fast(sigmas, ratios, root, shift)
        for c in corr:
            c = round(c / factor / CORRELATION_STEP)
            codes.append(127 if c > 127 else -127 if c < -127 else c)
        if codes != failed:                            # the same codes as the last step fail the same way
            if _dominates(_decoded_rows(codes[:n], codes[n:]), sym, target_diag):
                return codes
            failed = codes
    root = math.sqrt(n)                                # diag(n P) >= P
    return _sigma_codes_fast(sigmas, ratios, root, math.log(root) / _LOG_STEP) + [0] * len(corr)


def _robot_cov(index: int, cov: np.ndarray) -> tuple[float, float, float]:
    """:func:`_check_cov` of a (2, 2) covariance as its symmetrised xx, xy, yy; closed form, the reference in doubt."""
    (a, b), (c, d) = cov.tolist()
    scale = max(abs(a), abs(b), abs(c), abs(d))
    if math.isfinite(a + b + c + d) and 1e-100 <= scale <= 1e100 and abs(b - c) <= 1e-6 * scale:
        q = 0.5 * (b + c)
        if 0.5 * (a + d) - math.hypot(0.5 * (a - d), q) > -0.99e-9 * scale:   # smallest eigenvalue, +-1e-15 scale
            return a, q, d
    (a, q), (_, d) = _check_cov(f"robots[{index}].cov", cov).tolist()   # raises, or decides a PSD test too close to call
    return a, q, d


def _robot_decoded(s0: int, s1: int, c: int) -> tuple[float, float, float]:
    """The (2, 2) case of :func:`_decoded_rows` (same operations) as its xx, xy, yy."""
    u0, u1 = _SIGMAS[s0], _SIGMAS[s1]
    if c == 127 or c == -127:
        (k00, k01), (k10, k11) = _SATURATED_CORR[c]
        return (u0 * k00) * u0, 0.5 * ((u0 * k01) * u1 + (u1 * k10) * u0), (u1 * k11) * u1
    r = c * CORRELATION_STEP
    return u0 * u0, 0.5 * ((u0 * r) * u1 + (u1 * r) * u0), u1 * u1


def _robot_codes(a: float, q: float, d: float) -> tuple[int, int, int]:
    """:func:`_cov_codes` of the (2, 2) covariance [[a, q], [q, d]], unrolled, eigenvalues in closed form."""
    t0 = a if a >= _SIGMA_MIN2 else a + (_SIGMA_MIN2 - a)      # a + max(SIGMA_MIN^2 - a, 0), exactly
    t1 = d if d >= _SIGMA_MIN2 else d + (_SIGMA_MIN2 - d)
    s0, s1 = math.sqrt(t0), math.sqrt(t1)
    r0 = math.log((s0 if s0 > SIGMA_MIN else SIGMA_MIN) / SIGMA_MIN) / _LOG_STEP - 1e-9     # as _log_ratios
    r1 = math.log((s1 if s1 > SIGMA_MIN else SIGMA_MIN) / SIGMA_MIN) / _LOG_STEP - 1e-9
    k = (q / s0) / s1
    failed = None
    for root, factor, shift in _SHRINK_STEPS:
        x0, x1 = r0 + shift, r1 + shift
        c0, c1 = math.ceil(x0), math.ceil(x1)
        if 1e-10 < c0 - x0 < _NEAR_ONE and 1e-10 < c1 - x1 < _NEAR_ONE:
            c0, c1 = min(c0, _SIGMA_CODES), min(c1, _SIGMA_CODES)
        else:                                         # near a code boundary (see _sigma_codes_fast)
            c0, c1 = _sigma_codes(np.array((s0, s1)) * root).tolist()
        c = round(k / factor / CORRELATION_STEP)
        c = 127 if c > 127 else -127 if c < -127 else c
        if (c0, c1, c) == failed:                      # the same codes as the last step fail the same way
            continue
        failed = c0, c1, c
        if c == 127 or c == -127:
            d00, d01, d11 = _robot_decoded(c0, c1, c)
        else:                                         # as _robot_decoded
            u0, u1, r = _SIGMAS[c0], _SIGMAS[c1], c * CORRELATION_STEP
            d00, d01, d11 = u0 * u0, 0.5 * ((u0 * r) * u1 + (u1 * r) * u0), u1 * u1
        v0, v1 = 1.0 / math.sqrt(d00), 1.0 / math.sqrt(d11)
        m00, m11, m10 = ((d00 - t0) * v0) * v0, ((d11 - t1) * v1) * v1, ((d01 - q) * v1) * v0
        size = 1.0 + abs(m00) + abs(m11) + abs(m10)
        smallest = 0.5 * (m00 + m11) - math.hypot(0.5 * (m00 - m11), m10)      # +-1e-15 size
        if size <= 1e100 and abs(smallest + 1e-9) > 1e-11 * size:
            if smallest > -1e-9:
                return c0, c1, c
        elif _dominates_exact([[d00, d01], [d01, d11]], [[a, q], [q, d]], [v0, v1]):
            return c0, c1, c
    c0, c1 = _sigma_codes_fast([s0, s1], [r0, r1], _SQRT2, _SQRT2_SHIFT)
    return c0, c1, 0


def _cov_array(codes: bytes, n: int) -> list[list[float]]:
    """Decoded (n, n) covariance rows from its received codes (n unsigned, then signed), or MessageError."""
    c_codes = [c - 256 if c > 127 else c for c in codes[n:]]
    if -128 in c_codes:
        raise MessageError("corrupted", "correlation code -128")
    return _decoded_rows(list(codes[:n]), c_codes)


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
    if not ((type(msg.time) is float or isinstance(msg.time, numbers.Real)) and 0 <= msg.time <= _TIME_TICKS * TIME_RESOLUTION):
        _fail("time", msg.time, f"must be a number in [0, {_TIME_TICKS * TIME_RESOLUTION}] s")
    _check_finite("pose", msg.pose)
    if msg.ball is not None:
        _check_finite("ball", msg.ball)
    if not ((type(msg.ball_age) is float or isinstance(msg.ball_age, numbers.Real)) and msg.ball_age >= 0):   # NaN fails; inf saturates
        _fail("ball_age", msg.ball_age, "must be a number >= 0")
    for i, robot in enumerate(msg.robots):
        if not isinstance(robot, RobotReport):
            _fail(f"robots[{i}]", robot, "must be a RobotReport")
        if not all(map(math.isfinite, robot.position.tolist())):
            _fail(f"robots[{i}].position", robot.position, "must be finite")
        if type(robot.team) is not int or not -1 <= robot.team <= 1:        # plain ints in range pass quickly
            _check_int(f"robots[{i}].team", robot.team, -1, 1)
        if type(robot.ident) is not int or not -1 <= robot.ident < MAX_AGENTS:
            _check_int(f"robots[{i}].ident", robot.ident, 0, MAX_AGENTS - 1, allowed=(-1,))


def _fixed(value: float, resolution: float, nbits: int) -> int:
    """Nearest signed code of ``value`` in steps of ``resolution``, saturated to ``nbits`` (two's complement)."""
    half = 1 << (nbits - 1)
    return int(min(max(round(value / resolution), -half), half - 1)) & ((half << 1) - 1)


def _put_codes(value: int, codes: list[int]) -> int:
    """``value`` followed by the 8-bit ``codes`` (signed ones in two's complement)."""
    for code in codes:
        value = (value << 8) | (code & 0xFF)
    return value


def _put_ball(value: int, msg: TeamMessage, cov: list[list[float]]) -> int:
    x, y, vx, vy = msg.ball.tolist()
    value = (value << 42) | (_fixed(x, POSITION_RESOLUTION, 11) << 31) | (_fixed(y, POSITION_RESOLUTION, 11) << 20) | \
        (_fixed(vx, VELOCITY_RESOLUTION, 10) << 10) | _fixed(vy, VELOCITY_RESOLUTION, 10)
    value = _put_codes(value, _cov_codes(cov))
    return (value << 8) | math.ceil(min(msg.ball_age / BALL_AGE_RESOLUTION, 255.0) - 1e-6)   # rounded up: never younger


def _put_robot(value: int, robot: RobotReport, cov: tuple[float, float, float]) -> int:
    x, y = robot.position.tolist()
    x, y = round(x / POSITION_RESOLUTION), round(y / POSITION_RESOLUTION)       # as _fixed, 11 bits
    c0, c1, c = _robot_codes(*cov)
    value = (value << 46) | ((min(max(x, -1024), 1023) & 0x7FF) << 35) | ((min(max(y, -1024), 1023) & 0x7FF) << 24) | \
        (c0 << 16) | (c1 << 8) | (c & 0xFF)
    return (value << 6) | (_TEAM_CODES[robot.team] << 4) | (_UNKNOWN_IDENT if robot.ident < 0 else int(robot.ident))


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
    pose_cov = _checked_rows("pose_cov", msg.pose_cov)
    ball_cov = _checked_rows("ball_cov", msg.ball_cov) if has_ball else None
    robot_covs = [_robot_cov(i, r.cov) for i, r in enumerate(msg.robots)]
    free_bits = 8 * (max_bytes - _CRC_BYTES) - _HEADER_BITS - _POSE_BITS - (_BALL_BITS if has_ball else 0)
    n_robots = min(len(msg.robots), _MAX_ROBOTS, free_bits // _ROBOT_BITS)
    ticks = math.floor(msg.time / TIME_RESOLUTION + 1e-6)   # rounded down: never from the future
    value = (MAGIC_VERSION << 54) | (int(msg.sender) << 50) | (int(msg.team) << 49) | ((ticks & _TIME_TICKS) << 29) | \
        (int(msg.seq) << 13) | (int(msg.flags) << 5) | (int(has_ball) << 4) | n_robots
    x, y, theta = msg.pose.tolist()
    value = (value << 32) | (_fixed(x, POSITION_RESOLUTION, 11) << 21) | (_fixed(y, POSITION_RESOLUTION, 11) << 10) | \
        (round(theta / HEADING_RESOLUTION) % 1024)
    value = _put_codes(value, _cov_codes(pose_cov))
    if has_ball:
        value = _put_ball(value, msg, ball_cov)
    for robot, cov in zip(msg.robots[:n_robots], robot_covs):
        value = _put_robot(value, robot, cov)
    nbits = _HEADER_BITS + _POSE_BITS + (_BALL_BITS if has_ball else 0) + _ROBOT_BITS * n_robots
    body = (value << (-nbits % 8)).to_bytes((nbits + 7) // 8, "big")
    return body + zlib.crc32(body).to_bytes(_CRC_BYTES, "big")


#: the tables of the compiled encoder (:func:`estimators.codec_kernels.encode_body`): the
#: decoded sigma of each code, the shrink steps, the correlation step, SIGMA_MIN, its square,
#: the log step, log(sqrt(n)) in steps (at index n), the decoder's saturated 2 x 2
#: correlation matrices (k00 k01 k10 k11 of the codes -127 and 127), the largest time tick
#: and the heading resolution
_CODEC_CONSTANTS = (np.array(_SIGMAS), np.array(_SHRINK_STEPS), np.array([CORRELATION_STEP]), np.array([SIGMA_MIN]),
                    np.array([_SIGMA_MIN2]), np.array([_LOG_STEP]),
                    np.array([0.0, 0.0] + [math.log(math.sqrt(n)) / _LOG_STEP for n in (2, 3, 4)]),
                    np.array([np.ravel(_SATURATED_CORR[c]) for c in (-127, 127)]),
                    np.array([float(_TIME_TICKS), HEADING_RESOLUTION]))
_NO_BALL_COV = np.eye(4)


def encode_arrays(sender: int, team: int, time: float, seq: int, pose: np.ndarray, pose_cov: np.ndarray,
                  ball: np.ndarray | None, ball_cov: np.ndarray | None, ball_age: float, positions: np.ndarray,
                  covs: np.ndarray, teams: np.ndarray, idents: np.ndarray) -> bytes:
    """:func:`encode_message` of the message with these fields (128-byte budget, flags 0),
    without building it: the same bytes, from one compiled call
    (:func:`~estimators.codec_kernels.encode_body`) where that decides every code itself,
    else from :func:`encode_message` of the :class:`TeamMessage` (which also raises the
    errors it documents).

    Args:
        sender, team, time, seq, pose, pose_cov, ball, ball_cov, ball_age: as :class:`TeamMessage`.
        positions, covs, teams, idents: (m, 2), (m, 2, 2), (m,), (m,) the robots (the
            fields of :class:`RobotReport`), most important first.
    """
    m = len(teams)
    if not len(positions) == len(covs) == len(idents) == m:
        raise ValueError(f"invalid message arrays: {len(positions)} positions, {len(covs)} covs, {m} teams and "
                         f"{len(idents)} idents (must be as many)")
    has_ball = ball is not None
    plain = (type(sender) is int and type(team) is int and type(seq) is int and isinstance(time, float)
             and isinstance(ball_age, float) and has_ball == (ball_cov is not None) and np.shape(pose) == (3,)
             and np.shape(pose_cov) == (3, 3) and (not has_ball or (np.shape(ball) == (4,) and np.shape(ball_cov) == (4, 4)))
             and np.shape(positions) == (m, 2) and np.shape(covs) == (m, 2, 2) and np.shape(idents) == (m,)
             and np.asarray(teams).dtype.kind == "i" and np.asarray(idents).dtype.kind == "i")
    if plain and -1 <= sender <= 99 and -1 <= team <= 99 and -1 <= seq <= 1 << 20:  # no int64 overflow
        ints = np.empty(6 + 2 * m, dtype=np.int64)
        ints[:6] = sender, team, seq, 0, has_ball, m
        ints[6::2], ints[7::2] = teams, idents
        floats = np.empty(9)
        floats[0], floats[1:4], floats[8] = time, pose, ball_age
        floats[4:8] = ball if has_ball else 0.0
        c = np.ascontiguousarray
        buffer = np.zeros(MAX_MESSAGE_BYTES, dtype=np.uint8)
        n = encode_body(buffer, ints, floats, c(pose_cov, dtype=float), c(ball_cov if has_ball else _NO_BALL_COV, dtype=float),
                        c(positions, dtype=float).reshape(m, 2), c(covs, dtype=float).reshape(m, 2, 2), _CODEC_CONSTANTS)
        if n >= 0:
            body = buffer[:n].tobytes()
            return body + zlib.crc32(body).to_bytes(_CRC_BYTES, "big")
    robots = tuple(RobotReport(p, c, t, i) for p, c, t, i in zip(positions, covs, teams, idents))
    return encode_message(TeamMessage(sender, team, time, seq, pose, pose_cov, ball, ball_cov, ball_age, robots))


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
    has_ball, n_robots = bool(data[7] & 0x40), (data[7] >> 2) & 0xF     # header bits 57 and 58..61
    expected = message_size(has_ball, n_robots)
    if size != expected:
        raise MessageError("truncated" if size < expected else "oversized",
                           f"{size} B for a header implying {expected} B")
    if zlib.crc32(data[:-_CRC_BYTES]) != int.from_bytes(data[-_CRC_BYTES:], "big"):
        raise MessageError("corrupted", "CRC-32 mismatch")
    return has_ball, n_robots


def _signed(code: int, nbits: int) -> int:
    half = 1 << (nbits - 1)
    return (code ^ half) - half


def _frozen(cls, **values):
    """An instance of the frozen dataclass ``cls`` holding ``values`` as they are (already valid, read-only arrays)."""
    obj = object.__new__(cls)
    obj.__dict__.update(values)     # frozen: __setattr__ refuses, the instance dict does not
    return obj


def _read_only(rows) -> np.ndarray:
    arr = np.array(rows, dtype=np.float64)
    arr.setflags(write=False)
    return arr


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
    return _decode(bytes(data))


@functools.lru_cache(maxsize=64)
def _decode(data: bytes) -> TeamMessage:
    """:func:`decode_message` of ``bytes``, cached: a payload reaches every teammate of its
    sender, and the message (frozen, read-only arrays) is the same for all of them."""
    has_ball, n_robots = _check_frame(data)
    nbits = 8 * (len(data) - _CRC_BYTES)
    value = int.from_bytes(data[:-_CRC_BYTES], "big")
    head = value >> (nbits - _HEADER_BITS - _POSE_BITS)          # header and pose blocks, 142 bits
    sender = (head >> 130) & 0xF
    if sender >= MAX_AGENTS:
        raise MessageError("corrupted", f"sender code {sender}")
    theta = ((head >> 48) & 0x3FF) * HEADING_RESOLUTION
    pose = (_signed((head >> 69) & 0x7FF, 11) * POSITION_RESOLUTION, _signed((head >> 58) & 0x7FF, 11) * POSITION_RESOLUTION,
            theta - 2 * math.pi if theta > math.pi else theta)
    pose_cov = _cov_array((head & ((1 << 48) - 1)).to_bytes(6, "big"), 3)
    pos = _HEADER_BITS + _POSE_BITS
    ball = ball_cov = None
    ball_age = 0.0
    if has_ball:
        pos += _BALL_BITS
        block = (value >> (nbits - pos)) & ((1 << _BALL_BITS) - 1)
        ball = _read_only([_signed(block >> 119, 11) * POSITION_RESOLUTION, _signed((block >> 108) & 0x7FF, 11) * POSITION_RESOLUTION,
                           _signed((block >> 98) & 0x3FF, 10) * VELOCITY_RESOLUTION,
                           _signed((block >> 88) & 0x3FF, 10) * VELOCITY_RESOLUTION])
        ball_cov = _read_only(_cov_array(((block >> 8) & ((1 << 80) - 1)).to_bytes(10, "big"), 4))
        ball_age = (block & 0xFF) * BALL_AGE_RESOLUTION
    robots = _take_robots(value, nbits - pos, n_robots)
    return _frozen(TeamMessage, sender=sender, team=(head >> 129) & 1, time=((head >> 109) & _TIME_TICKS) * TIME_RESOLUTION,
                   seq=(head >> 93) & 0xFFFF, pose=_read_only(pose), pose_cov=_read_only(pose_cov), ball=ball,
                   ball_cov=ball_cov, ball_age=ball_age, robots=robots, flags=(head >> 85) & 0xFF)


def _take_robots(value: int, below: int, n_robots: int) -> tuple[RobotReport, ...]:
    """The ``n_robots`` robot blocks of the body ``value``, the first one starting ``below`` bits above its end."""
    positions, covs, labels = [], [], []
    for k in range(n_robots):
        block = (value >> (below - _ROBOT_BITS * (k + 1))) & ((1 << _ROBOT_BITS) - 1)
        x, y, c = block >> 41, (block >> 30) & 0x7FF, (block >> 6) & 0xFF
        positions += ((x ^ 0x400) - 0x400) * POSITION_RESOLUTION, ((y ^ 0x400) - 0x400) * POSITION_RESOLUTION
        if c == 0x80:
            raise MessageError("corrupted", "correlation code -128")
        xx, xy, yy = _robot_decoded((block >> 22) & 0xFF, (block >> 14) & 0xFF, (c ^ 0x80) - 0x80)
        covs += xx, xy, xy, yy
        team_code, ident = (block >> 4) & 3, block & 0xF
        if team_code == 3 or ident == MAX_AGENTS:
            raise MessageError("corrupted", f"robot team code {team_code}, ident code {ident}")
        labels.append(((0, 1, -1)[team_code], -1 if ident == _UNKNOWN_IDENT else ident))
    if not n_robots:
        return ()
    positions, covs = _read_only(positions).reshape(n_robots, 2), _read_only(covs).reshape(n_robots, 2, 2)
    return tuple(_frozen(RobotReport, position=p, cov=c, team=team, ident=ident)   # read-only views of one block
                 for p, c, (team, ident) in zip(positions, covs, labels))


def message_row(msg: TeamMessage) -> np.ndarray:
    """``msg`` as one row of floats (:data:`~estimators.report_kernels.ROW_WIDTH`, the layout
    of :func:`~estimators.report_kernels.keep_reports`): time, ball age, the largest position
    sigma (``sqrt(eigvalsh(pose_cov[:2, :2])[-1])``), sender, has ball, number of robots,
    pose, pose_cov, ball and ball_cov (zeros without a ball), then per robot (the first 15)
    its x, y, covariance and team."""
    row = np.zeros(ROW_WIDTH)
    robots = msg.robots[:_MAX_ROBOTS]
    row[:6] = msg.time, msg.ball_age, 0.0, msg.sender, msg.ball is not None, len(robots)
    row[6:9], row[9:18] = msg.pose, msg.pose_cov.ravel()
    row[2] = np.sqrt(np.linalg.eigvalsh(msg.pose_cov[:2, :2])[-1])
    if msg.ball is not None:
        row[18:22], row[22:38] = msg.ball, msg.ball_cov.ravel()
    if robots:
        block = row[ROW_HEAD:ROW_HEAD + ROW_ROBOT * len(robots)].reshape(len(robots), ROW_ROBOT)
        block[:, :2] = [r.position for r in robots]
        block[:, 2:6] = [r.cov.ravel() for r in robots]
        block[:, 6] = [r.team for r in robots]
    return row


def decode_row(data: bytes) -> tuple[int, int, int, np.ndarray]:
    """:func:`decode_message` of ``data`` as its sender, team, seq and :func:`message_row`
    (read-only; the time in column 0), without building the message: from one compiled
    call (:func:`~estimators.codec_kernels.decode_body`, the same numbers) where that
    decodes the bytes itself, else from :func:`decode_message`, whose errors it raises."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"decode_row needs bytes, got {type(data).__name__}")
    sender, team, seq, _, row = _decode_row(bytes(data))
    return sender, team, seq, row


@functools.lru_cache(maxsize=64)
def _decode_row(data: bytes) -> tuple[int, int, int, float, np.ndarray]:
    """:func:`decode_row` of ``bytes`` with the time as a float before the row, cached as
    :func:`_decode` is."""
    _check_frame(data)
    ok, sender, team, seq, row = decode_body(np.frombuffer(data, dtype=np.uint8).copy(), _CODEC_CONSTANTS)
    if not ok:  # an invalid code, or correlations the decoder shrinks
        msg = _decode(data)
        sender, team, seq, row = msg.sender, msg.team, msg.seq, message_row(msg)
    row.setflags(write=False)
    return sender, team, seq, float(row[0]), row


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
        self._seen: dict[int, tuple[deque[int], set[int]]] = {}  # per sender: the last _MEMORY seqs, in order and as a set

    def accept(self, data: bytes, now: float) -> TeamMessage | None:
        """The decoded message if it passes every check (class doc), else None with the reason counted.

        Args:
            data: the received payload.
            now: the receiver's time, s since reset.

        Raises:
            TypeError: ``data`` is not bytes-like (bad bytes never raise).
            ValueError: ``now`` is not a finite number.
        """
        self._check_call("accept", data, now)
        try:
            msg = decode_message(data)
        except MessageError as err:
            return self._reject(err.reason)
        return msg if self._admit(msg.sender, msg.team, msg.seq, msg.time, float(now)) else None

    def accept_row(self, data: bytes, now: float) -> tuple[int, float, np.ndarray] | None:
        """:meth:`accept` (the same checks, counts and errors), the accepted message given as
        its sender, time and :func:`decode_row`'s row (read-only) instead of a
        :class:`TeamMessage`."""
        if type(data) is not bytes or not (isinstance(now, float) and math.isfinite(now)):  # else plainly valid
            self._check_call("accept_row", data, now)
            data, now = bytes(data), float(now)
        try:
            sender, team, seq, time, row = _decode_row(data)
        except MessageError as err:
            return self._reject(err.reason)
        return (sender, time, row) if self._admit(sender, team, seq, time, now) else None

    @staticmethod
    def _check_call(name: str, data, now) -> None:
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"MessageReceiver.{name} needs bytes, got {type(data).__name__}")
        if isinstance(now, bool) or not isinstance(now, numbers.Real) or not math.isfinite(now):
            raise ValueError(f"invalid MessageReceiver.{name}: now={now!r} (must be a finite number)")

    def _admit(self, sender: int, team: int, seq: int, time: float, now: float) -> bool:
        """The checks of a decoded message's header fields (class doc, in its order): True,
        and the state updated, when it passes; else False with the reason counted."""
        seen, newest = self._seen.get(sender), self._newest.get(sender)
        if team != self.team:
            reason = "other_team"
        elif sender == self.agent_index:
            reason = "from_self"
        elif seen is not None and seq in seen[1]:
            reason = "replayed"
        elif newest is not None and not 0 < (seq - newest) % 65536 < 32768:
            reason = "out_of_order"
        elif now - time > self.max_age:
            reason = "too_old"
        elif time > now + 1e-6:
            reason = "from_future"
        else:
            self._newest[sender] = seq
            if seen is None:
                seen = self._seen[sender] = (deque(), set())
            order, members = seen
            if len(order) == self._MEMORY:
                members.discard(order.popleft())
            order.append(seq)
            members.add(seq)
            self.counts["accepted"] += 1
            return True
        self.counts[reason] += 1
        return False

    def _reject(self, reason: str) -> None:
        self.counts[reason] += 1
        return None
