"""The team message's encoder and decoder, one compiled call each (numba, ``@njit(cache=True)``).

:func:`encode_body` packs a message's fields, given as arrays, into the bytes that
:func:`estimators.messages.encode_message` makes of the same message (all but the CRC),
repeating its plain-float arithmetic operation for operation: the sigma and correlation
codes, the covariance tests by LDL' pivots and the shrink steps of
:func:`~estimators.messages._cov_codes` and :func:`~estimators.messages._robot_codes`.
Wherever :func:`~estimators.messages.encode_message` would ask its numpy reference (a
test or a code too close to call, a correlation matrix that decoding shrinks) or would
raise (a value it cannot encode), :func:`encode_body` returns -1 and the caller encodes
the message with :func:`~estimators.messages.encode_message` itself: so the bytes are
always that function's. Where the Python code calls ``math.hypot`` (Python's own, which
rounds some inputs otherwise than C's), the kernel's "too close to call" band is twice
as wide, so every verdict it takes itself is the Python one.

:func:`decode_body` turns a payload that passed the frame checks into the row of floats
of :func:`estimators.messages.message_row` (what the fused wrapper's ``keep_reports``
reads), with :func:`~estimators.messages.decode_message`'s operations; where that would
raise (an invalid code) or shrink a correlation matrix by its numpy reference, it
declines and the caller decodes in Python. Both directions live here: they share the
codec's tables and the LDL' test of a correlation matrix.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import hypot, largest_eigenvalue2
from .report_kernels import ROW_HEAD, ROW_ROBOT, ROW_WIDTH

__all__ = ["encode_body", "decode_body"]


@njit(cache=True)
def _put(buf, pos, value, nbits):
    """Write the low ``nbits`` of ``value`` (non-negative int) at bit ``pos`` of ``buf``
    (big-endian bit order); return the next bit position."""
    for b in range(nbits - 1, -1, -1):
        if (value >> b) & 1:
            buf[pos >> 3] |= np.uint8(128 >> (pos & 7))
        pos += 1
    return pos


@njit(cache=True)
def _fixed(value, resolution, nbits):
    """``messages._fixed``: the nearest code (half to even), saturated, two's complement."""
    half = 1 << (nbits - 1)
    r = np.rint(value / resolution)
    r = min(max(r, -half), half - 1)
    return int(r) & ((half << 1) - 1)


@njit(cache=True)
def _positive_definite(m, n, shift):
    """``messages._positive_definite`` of the lower triangle of ``m`` (n, n), n in 2..4."""
    p0 = m[0, 0] - shift
    if not p0 > 0.0:
        return False
    l10 = m[1, 0] / p0
    p1 = (m[1, 1] - shift) - l10 * m[1, 0]
    if not p1 > 0.0:
        return False
    if n == 2:
        return True
    l20 = m[2, 0] / p0
    a21 = m[2, 1] - l20 * m[1, 0]
    p2 = (m[2, 2] - shift) - l20 * m[2, 0] - (a21 / p1) * a21
    if not p2 > 0.0:
        return False
    if n == 3:
        return True
    l30 = m[3, 0] / p0
    a31 = m[3, 1] - l30 * m[1, 0]
    a32 = m[3, 2] - l30 * m[2, 0] - (a31 / p1) * a21
    return (m[3, 3] - shift) - l30 * m[3, 0] - (a31 / p1) * a31 - (a32 / p2) * a32 > 0.0


@njit(cache=True)
def _above(m, n, bound, tol, size):
    """``messages._lowest_eigenvalue_above``: 1 surely above, 0 surely below, -1 too close to call."""
    if not (1e-100 <= size <= 1e100):
        return -1
    if _positive_definite(m, n, bound + tol):
        return 1
    return 0 if not _positive_definite(m, n, bound - tol) else -1


@njit(cache=True)
def _checked(cov, n, sym):
    """``messages._checked_rows`` into ``sym`` (n, n); False where it would ask the reference (or raise)."""
    scale = 0.0
    for i in range(n):
        for j in range(n):
            v = cov[i, j]
            if not math.isfinite(v):
                return False
            scale = max(scale, abs(v))
    scale = max(scale, 1e-300)
    asym = 0.0
    for i in range(n):
        for j in range(i):
            asym = max(asym, abs(cov[i, j] - cov[j, i]))
    if not asym <= 1e-6 * scale:
        return False
    for i in range(n):
        for j in range(n):
            sym[i, j] = 0.5 * (cov[i, j] + cov[j, i])
    return _above(sym, n, -1e-9 * scale, 1e-11 * scale, scale) == 1


@njit(cache=True)
def _sigma_code(ratio, shift):
    """``messages._sigma_codes_fast`` of one ratio: the code, or -1 near a code boundary."""
    ratio = ratio + shift
    code = math.ceil(ratio)
    if not (1e-10 < code - ratio < 1.0 - 1e-10):
        return -1
    return min(code, 255)


@njit(cache=True)
def _corr_code(c, factor, step):
    c = np.rint(c / factor / step)
    return int(min(max(c, -127.0), 127.0))


@njit(cache=True)
def _cov_codes(sym, n, c, out):
    """``messages._cov_codes`` of ``sym`` (n, n; n = 3, 4) into ``out`` (n sigma codes, then
    the correlation codes of the upper triangle row by row); False where the Python code
    would ask its reference. ``c``: the codec's constants (:func:`encode_body`)."""
    sigmas_table, shrinks, step, smin, smin2, log_step = c[0], c[1], c[2], c[3], c[4], c[5]
    n_corr = n * (n - 1) // 2
    target = np.empty(n)
    sig = np.empty(n)
    ratio = np.empty(n)
    corr = np.empty(n_corr)
    codes = np.empty(n + n_corr, dtype=np.int64)
    failed = np.full(n + n_corr, -1000, dtype=np.int64)
    dec = np.zeros((n, n))
    diff = np.zeros((n, n))
    s = np.empty(n)
    scale = np.empty(n)
    for i in range(n):
        d = sym[i, i]
        x = smin2[0] - d
        target[i] = d + (0.0 if 0.0 > x else x)
        sig[i] = math.sqrt(target[i])
        ratio[i] = math.log((smin[0] if smin[0] > sig[i] else sig[i]) / smin[0]) / log_step[0] - 1e-9
    q = 0
    for i in range(n):
        for j in range(i + 1, n):
            corr[q] = (sym[i, j] / sig[i]) / sig[j]
            q += 1
    for r in range(shrinks.shape[0]):
        factor, shift = shrinks[r, 1], shrinks[r, 2]
        for i in range(n):
            code = _sigma_code(ratio[i], shift)
            if code < 0:
                return False
            codes[i] = code
        for q in range(n_corr):
            codes[n + q] = _corr_code(corr[q], factor, step[0])
        same = True
        for k in range(n + n_corr):
            same = same and codes[k] == failed[k]
        if same:
            continue
        # the decoded covariance (messages._decoded_rows), unless decoding shrinks its correlations
        for i in range(n):
            s[i] = sigmas_table[codes[i]]
        for i in range(n):
            for j in range(n):
                dec[i, j] = 1.0 if i == j else 0.0
        q = 0
        for i in range(n):
            for j in range(i + 1, n):
                dec[i, j] = dec[j, i] = codes[n + q] * step[0]
                q += 1
        if not _positive_definite(dec, n, 1e-3 + 1e-9):
            return False
        for i in range(n):
            for j in range(n):
                dec[i, j] = s[i] * s[i] if i == j else 0.0
        q = 0
        for i in range(n):
            for j in range(i + 1, n):
                rr = codes[n + q] * step[0]
                dec[i, j] = dec[j, i] = 0.5 * ((s[i] * rr) * s[j] + (s[j] * rr) * s[i])
                q += 1
        # messages._dominates
        for i in range(n):
            scale[i] = 1.0 / math.sqrt(dec[i, i])
        size = 0.0
        for i in range(n):
            for j in range(i):
                diff[i, j] = ((dec[i, j] - sym[i, j]) * scale[i]) * scale[j]
            diff[i, i] = ((dec[i, i] - target[i]) * scale[i]) * scale[i]
            row = 0.0
            for j in range(i + 1):
                row = max(row, abs(diff[i, j])) if j > 0 else abs(diff[i, j])
            size = max(size, row) if i > 0 else row
        size = 1.0 + size
        verdict = _above(diff, n, -1e-9, 1e-11 * size, size)
        if verdict < 0:
            return False
        if verdict == 1:
            for k in range(n + n_corr):
                out[k] = codes[k]
            return True
        for k in range(n + n_corr):
            failed[k] = codes[k]
    shift = c[6][n]  # log(sqrt(n)) in steps
    for i in range(n):
        code = _sigma_code(ratio[i], shift)
        if code < 0:
            return False
        out[i] = code
    for q in range(n_corr):
        out[n + q] = 0
    return True


@njit(cache=True)
def _robot_codes(a, q, d, c, out):
    """``messages._robot_codes`` of [[a, q], [q, d]] into ``out`` (3,); False where the Python
    code would ask its reference (or its ``math.hypot`` might round the verdict otherwise)."""
    sigmas_table, shrinks, step, smin, smin2, log_step, sat = c[0], c[1], c[2], c[3], c[4], c[5], c[7]
    S2, smin0, ls = smin2[0], smin[0], log_step[0]
    t0 = a if a >= S2 else a + (S2 - a)
    t1 = d if d >= S2 else d + (S2 - d)
    s0, s1 = math.sqrt(t0), math.sqrt(t1)
    r0 = math.log((s0 if s0 > smin0 else smin0) / smin0) / ls - 1e-9
    r1 = math.log((s1 if s1 > smin0 else smin0) / smin0) / ls - 1e-9
    k = (q / s0) / s1
    f0, f1, f2 = -1000, -1000, -1000
    for r in range(shrinks.shape[0]):
        factor, shift = shrinks[r, 1], shrinks[r, 2]
        c0, c1 = _sigma_code(r0, shift), _sigma_code(r1, shift)
        if c0 < 0 or c1 < 0:
            return False
        cc = _corr_code(k, factor, step[0])
        if c0 == f0 and c1 == f1 and cc == f2:
            continue
        f0, f1, f2 = c0, c1, cc
        u0, u1 = sigmas_table[c0], sigmas_table[c1]
        if cc == 127 or cc == -127:  # the decoder's shrunk correlation matrix (messages._SATURATED_CORR)
            w = 0 if cc < 0 else 1
            d00 = (u0 * sat[w, 0]) * u0
            d01 = 0.5 * ((u0 * sat[w, 1]) * u1 + (u1 * sat[w, 2]) * u0)
            d11 = (u1 * sat[w, 3]) * u1
        else:
            rr = cc * step[0]
            d00, d01, d11 = u0 * u0, 0.5 * ((u0 * rr) * u1 + (u1 * rr) * u0), u1 * u1
        v0, v1 = 1.0 / math.sqrt(d00), 1.0 / math.sqrt(d11)
        m00, m11, m10 = ((d00 - t0) * v0) * v0, ((d11 - t1) * v1) * v1, ((d01 - q) * v1) * v0
        size = 1.0 + abs(m00) + abs(m11) + abs(m10)
        smallest = 0.5 * (m00 + m11) - hypot(0.5 * (m00 - m11), m10)
        if size <= 1e100 and abs(smallest + 1e-9) > 2e-11 * size:
            if smallest > -1e-9:
                out[0], out[1], out[2] = c0, c1, cc
                return True
        else:
            return False
    shift = c[6][2]
    c0, c1 = _sigma_code(r0, shift), _sigma_code(r1, shift)
    if c0 < 0 or c1 < 0:
        return False
    out[0], out[1], out[2] = c0, c1, 0
    return True


@njit(cache=True)
def _robot_cov(cov, out):
    """``messages._robot_cov`` of ``cov`` (2, 2) as xx, xy, yy into ``out``; False where the
    Python code would ask its reference (its hypot's verdict: a band twice as wide)."""
    a, b, c, d = cov[0, 0], cov[0, 1], cov[1, 0], cov[1, 1]
    scale = max(max(max(abs(a), abs(b)), abs(c)), abs(d))
    if math.isfinite(a + b + c + d) and 1e-100 <= scale <= 1e100 and abs(b - c) <= 1e-6 * scale:
        q = 0.5 * (b + c)
        if 0.5 * (a + d) - hypot(0.5 * (a - d), q) > -0.98e-9 * scale:
            out[0], out[1], out[2] = a, q, d
            return True
    return False


@njit(cache=True)
def encode_body(buf, ints, floats, pose_cov, ball_cov, positions, covs, consts):
    """The bytes of :func:`estimators.messages.encode_message` (128-byte budget) but its
    CRC, written into ``buf`` (128,) uint8 (zeroed here).

    Args:
        ints: (6 + 2 m,) int64: sender, team, seq, flags, has_ball, m, then each robot's
            team (+1, -1, 0) and ident (-1 unknown).
        floats: (9,) time, pose x, y, theta, ball x, y, vx, vy, ball age.
        pose_cov, ball_cov: (3, 3), (4, 4) (the latter ignored without a ball).
        positions, covs: (m, 2), (m, 2, 2) the robots, most important first.
        consts: the codec's tables (``messages._CODEC_CONSTANTS``).

    Returns:
        The body's length in bytes, or -1 where ``encode_message`` must decide (its
        reference, or an error).
    """
    sender, team, seq, flags, has_ball, m = ints[0], ints[1], ints[2], ints[3], ints[4] != 0, ints[5]
    time, ball_age = floats[0], floats[8]
    if not (0 <= sender <= 13 and 0 <= team <= 1 and 0 <= seq <= 65535 and 0 <= flags <= 255):
        return -1
    ticks_max = consts[8][0]
    if not (0.0 <= time <= ticks_max * 0.01):
        return -1
    n_float = 8 if has_ball else 4
    for k in range(1, n_float):
        if not math.isfinite(floats[k]):
            return -1
    if not ball_age >= 0.0:  # NaN fails; inf saturates
        return -1
    for r in range(m):
        if not (math.isfinite(positions[r, 0]) and math.isfinite(positions[r, 1])):
            return -1
        if not (-1 <= ints[6 + 2 * r] <= 1 and -1 <= ints[7 + 2 * r] <= 13):
            return -1
    sym3, sym4 = np.empty((3, 3)), np.empty((4, 4))
    if not _checked(pose_cov, 3, sym3):
        return -1
    if has_ball and not _checked(ball_cov, 4, sym4):
        return -1
    rc = np.empty((m, 3))
    for r in range(m):
        if not _robot_cov(covs[r], rc[r]):
            return -1
    free_bits = 8 * (128 - 4) - 62 - 80 - (130 if has_ball else 0)
    n_robots = min(min(m, 15), free_bits // 52)
    buf[:] = 0
    pos = 0
    pos = _put(buf, pos, 0xC1, 8)
    pos = _put(buf, pos, sender, 4)
    pos = _put(buf, pos, team, 1)
    ticks = int(math.floor(time / 0.01 + 1e-6))
    pos = _put(buf, pos, ticks & ((1 << 20) - 1), 20)
    pos = _put(buf, pos, seq, 16)
    pos = _put(buf, pos, flags, 8)
    pos = _put(buf, pos, 1 if has_ball else 0, 1)
    pos = _put(buf, pos, n_robots, 4)
    pos = _put(buf, pos, _fixed(floats[1], 0.01, 11), 11)
    pos = _put(buf, pos, _fixed(floats[2], 0.01, 11), 11)
    heading = int(np.rint(floats[3] / consts[8][1]))
    pos = _put(buf, pos, ((heading % 1024) + 1024) % 1024, 10)
    codes = np.empty(10, dtype=np.int64)
    if not _cov_codes(sym3, 3, consts, codes):
        return -1
    for k in range(6):
        pos = _put(buf, pos, codes[k] & 0xFF, 8)
    if has_ball:
        pos = _put(buf, pos, _fixed(floats[4], 0.01, 11), 11)
        pos = _put(buf, pos, _fixed(floats[5], 0.01, 11), 11)
        pos = _put(buf, pos, _fixed(floats[6], 0.01, 10), 10)
        pos = _put(buf, pos, _fixed(floats[7], 0.01, 10), 10)
        if not _cov_codes(sym4, 4, consts, codes):
            return -1
        for k in range(10):
            pos = _put(buf, pos, codes[k] & 0xFF, 8)
        a = ball_age / 0.1
        pos = _put(buf, pos, int(math.ceil((255.0 if 255.0 < a else a) - 1e-6)), 8)
    rcode = np.empty(3, dtype=np.int64)
    for r in range(n_robots):
        if not _robot_codes(rc[r, 0], rc[r, 1], rc[r, 2], consts, rcode):
            return -1
        x, y = np.rint(positions[r, 0] / 0.01), np.rint(positions[r, 1] / 0.01)
        pos = _put(buf, pos, int(min(max(x, -1024.0), 1023.0)) & 0x7FF, 11)
        pos = _put(buf, pos, int(min(max(y, -1024.0), 1023.0)) & 0x7FF, 11)
        pos = _put(buf, pos, rcode[0], 8)
        pos = _put(buf, pos, rcode[1], 8)
        pos = _put(buf, pos, rcode[2] & 0xFF, 8)
        t = ints[6 + 2 * r]
        pos = _put(buf, pos, 0 if t == 0 else (1 if t == 1 else 2), 2)
        ident = ints[7 + 2 * r]
        pos = _put(buf, pos, 15 if ident < 0 else ident, 4)
    return (pos + 7) // 8


# ---------------------------------------------------------------------- the decoder
@njit(cache=True)
def _get(data, pos, nbits):
    """The ``nbits`` bits of ``data`` (uint8) from bit ``pos`` on (big-endian) as a non-negative int."""
    value = 0
    for b in range(pos, pos + nbits):
        value = (value << 1) | ((int(data[b >> 3]) >> (7 - (b & 7))) & 1)  # int: uint8 arithmetic would wrap
    return value


@njit(cache=True)
def _signed(code, nbits):
    half = 1 << (nbits - 1)
    return (code ^ half) - half


@njit(cache=True)
def _decoded_cov(data, pos, n, c, row, at):
    """``messages._cov_array`` of the n sigma and n (n - 1) / 2 correlation codes at bit
    ``pos`` (n = 3, 4), written row-major into ``row[at:at + n * n]``; False where it
    raises (a code -128) or shrinks the correlations (by its numpy reference)."""
    sigmas_table, step = c[0], c[2][0]
    s = np.empty(n)
    corr = np.eye(n)
    for i in range(n):
        s[i] = sigmas_table[_get(data, pos + 8 * i, 8)]
    q = n
    for i in range(n):
        for j in range(i + 1, n):
            code = _signed(_get(data, pos + 8 * q, 8), 8)
            if code == -128:
                return False
            corr[i, j] = corr[j, i] = code * step
            q += 1
    if not _positive_definite(corr, n, 1e-3 + 1e-9):  # messages._corr_rows: shrunk
        return False
    for i in range(n):
        for j in range(n):
            if i == j:
                row[at + n * i + j] = s[i] * s[i]
            else:
                r = corr[i, j]
                a, b = (i, j) if i < j else (j, i)
                row[at + n * i + j] = 0.5 * ((s[a] * r) * s[b] + (s[b] * r) * s[a])
    return True


@njit(cache=True)
def decode_body(data, c):
    """The message of the frame-checked bytes ``data`` (uint8: length, magic and CRC as
    ``messages._check_frame`` accepts them) as :func:`estimators.messages.message_row`
    makes it of :func:`~estimators.messages.decode_message`'s result, with the same
    plain-float operations (``messages._decoded_rows``, ``_robot_decoded``; the position
    sigma by :func:`~estimators.linalg.largest_eigenvalue2`).

    Args:
        data: (n,) uint8 the whole payload.
        c: the codec's tables (``messages._CODEC_CONSTANTS``).

    Returns:
        (ok, sender, team, seq, row (:data:`~estimators.report_kernels.ROW_WIDTH`,)): ok
        False where ``decode_message`` would raise or ask its numpy reference (a shrunk
        correlation matrix), and the caller decodes with it.
    """
    row = np.zeros(ROW_WIDTH)
    sender, team, seq = _get(data, 8, 4), _get(data, 12, 1), _get(data, 33, 16)
    has_ball, m = _get(data, 57, 1), _get(data, 58, 4)
    if sender >= 14:
        return False, sender, team, seq, row
    row[0] = _get(data, 13, 20) * 0.01
    row[3], row[4], row[5] = sender, has_ball, m
    row[6] = _signed(_get(data, 62, 11), 11) * 0.01
    row[7] = _signed(_get(data, 73, 11), 11) * 0.01
    theta = _get(data, 84, 10) * c[8][1]
    row[8] = theta - 2 * math.pi if theta > math.pi else theta
    if not _decoded_cov(data, 94, 3, c, row, 9):
        return False, sender, team, seq, row
    row[2] = math.sqrt(largest_eigenvalue2(row[9], row[12], row[13]))  # np.linalg.eigvalsh(pose_cov[:2, :2])[-1]
    pos = 142
    if has_ball:
        row[18] = _signed(_get(data, pos, 11), 11) * 0.01
        row[19] = _signed(_get(data, pos + 11, 11), 11) * 0.01
        row[20] = _signed(_get(data, pos + 22, 10), 10) * 0.01
        row[21] = _signed(_get(data, pos + 32, 10), 10) * 0.01
        if not _decoded_cov(data, pos + 42, 4, c, row, 22):
            return False, sender, team, seq, row
        row[1] = _get(data, pos + 122, 8) * 0.1
        pos += 130
    sigmas_table, step, sat = c[0], c[2][0], c[7]
    for k in range(m):
        o = ROW_HEAD + ROW_ROBOT * k
        row[o] = _signed(_get(data, pos, 11), 11) * 0.01
        row[o + 1] = _signed(_get(data, pos + 11, 11), 11) * 0.01
        u0, u1 = sigmas_table[_get(data, pos + 22, 8)], sigmas_table[_get(data, pos + 30, 8)]
        cc = _signed(_get(data, pos + 38, 8), 8)
        team_code, ident = _get(data, pos + 46, 2), _get(data, pos + 48, 4)
        if cc == -128 or team_code == 3 or ident == 14:
            return False, sender, team, seq, row
        if cc == 127 or cc == -127:  # messages._SATURATED_CORR
            w = 0 if cc < 0 else 1
            xx = (u0 * sat[w, 0]) * u0
            xy = 0.5 * ((u0 * sat[w, 1]) * u1 + (u1 * sat[w, 2]) * u0)
            yy = (u1 * sat[w, 3]) * u1
        else:
            r = cc * step
            xx, xy, yy = u0 * u0, 0.5 * ((u0 * r) * u1 + (u1 * r) * u0), u1 * u1
        row[o + 2], row[o + 3], row[o + 4], row[o + 5] = xx, xy, xy, yy
        row[o + 6] = 0.0 if team_code == 0 else (1.0 if team_code == 1 else -1.0)
        pos += 52
    return True, sender, team, seq, row
