"""Compiled small linear algebra in numpy's order of operations (numba, ``@njit(cache=True)``).

The estimators' kernels (:mod:`estimators.kernels`, :mod:`estimators.models`,
:mod:`estimators.vector_kernels`) build on these so that their numbers equal numpy's bit
for bit: matrix products reproduce OpenBLAS's order (what numpy's ``@`` calls), a fused
multiply-add chain over the inner index from zero (:func:`mm`, :func:`mm_bt`); numpy's
matrix-vector products of width 2 and 3 accumulate in the orders of :func:`mv2` and
:func:`mv3`, and its vector-matrix products without fma (:func:`vm`). ``NUMBA_DISABLE_JIT=1``
runs the same code as Python, with an exact :func:`fma` and C's :func:`hypot`
(:data:`robocup_env.kernels.hypot`).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numba import config, njit, types
from numba.extending import intrinsic

from robocup_env.kernels import hypot

__all__ = ["fma", "hypot", "wrap", "mm", "mm_bt", "mv2", "mv3", "vm", "solve_into", "inverse_into", "PIVOT_DTYPE", "mahalanobis2_2", "spow",
           "largest_eigenvalue2"]

_TWO_PI = 2 * np.pi
_EPS = 2.0**-53  # LAPACK's dlamch("E")

if config.DISABLE_JIT:
    def fma(a, b, c):
        """a * b + c rounded once (exact rational arithmetic; the compiled form uses llvm.fma)."""
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            return a * b + c
        return float(Fraction(a) * Fraction(b) + Fraction(c))
else:
    @intrinsic
    def fma(typingctx, a, b, c):
        """a * b + c rounded once (``llvm.fma.f64``: the hardware fused multiply-add)."""
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):
            d = args[0].type  # the LLVM double type (no llvmlite import of our own)
            fnty = type(builder.function.function_type)(d, [d, d, d])
            return builder.call(builder.module.declare_intrinsic("llvm.fma", [d], fnty), args)

        return sig, codegen


# ---------------------------------------------------------------------- small linear algebra
@njit(cache=True)
def wrap(a):
    """An angle wrapped to (-pi, pi], exactly as :func:`robocup_env.geometry.wrap_angle`."""
    return np.pi - (np.pi - a) % _TWO_PI


@njit(cache=True)
def mm(A, B, out):
    """out = A @ B for small 2-D matrices, in OpenBLAS's order (fma chain over k from 0)."""
    n, k = A.shape
    m = B.shape[1]
    for r in range(n):
        for c in range(m):
            s = 0.0
            for j in range(k):
                s = fma(A[r, j], B[j, c], s)
            out[r, c] = s


@njit(cache=True)
def mm_bt(A, B, out):
    """out = A @ B' for small 2-D matrices (OpenBLAS order, as :func:`mm`)."""
    mm(A, B.T, out)


@njit(cache=True)
def mv2(A, v, out):
    """out = A @ v for (n, 2) A: numpy's order, fma(a0, v0, a1 v1)."""
    for r in range(A.shape[0]):
        out[r] = fma(A[r, 0], v[0], A[r, 1] * v[1])


@njit(cache=True)
def mv3(A, v, out):
    """out = A @ v for (n, 3) A: numpy's order, fma(a2, v2, fma(a0, v0, a1 v1))."""
    for r in range(A.shape[0]):
        out[r] = fma(A[r, 2], v[2], fma(A[r, 0], v[0], A[r, 1] * v[1]))


@njit(cache=True)
def vm(v, A, out):
    """out = v @ A (a row vector times a matrix): numpy's order, a plain sum from 0 (no fma)."""
    k, m = A.shape
    for c in range(m):
        s = 0.0
        for j in range(k):
            s = s + v[j] * A[j, c]
        out[c] = s


# numba's own LAPACK binding of gesv (scipy's LAPACK, what np.linalg.solve calls inside a kernel)
try:
    from numba.np.linalg import _LAPACK, ensure_lapack
    from numba.np.linalg import F_INT_nptype as PIVOT_DTYPE

    ensure_lapack()
    _gesv = _LAPACK().numba_xgesv(types.float64)
except (ImportError, AttributeError):  # a numba without that binding: np.linalg.solve itself, the same bits
    PIVOT_DTYPE, _gesv = np.int32, None

if config.DISABLE_JIT or _gesv is None:
    @njit(cache=True)
    def solve_into(A, B, out, work, rhs, pivots):
        """``out[:] = np.linalg.solve(A, B)`` (see the compiled form)."""
        out[:] = np.linalg.solve(A, B)

    @njit(cache=True)
    def inverse_into(A, out, work, pivots):
        """``out[:] = np.linalg.solve(A, np.eye(n))`` (see the compiled form)."""
        out[:] = np.linalg.solve(A, np.eye(A.shape[0]))
else:
    @njit(cache=True)
    def _column_major(A, out):
        """``A`` (n, m) into ``out`` (m, n) C-contiguous, i.e. A in column-major order, or
        ``np.linalg.LinAlgError`` for an infinite or NaN entry (as ``np.linalg.solve``)."""
        for i in range(A.shape[0]):
            for j in range(A.shape[1]):
                v = A[i, j]
                if not math.isfinite(v):
                    raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
                out[j, i] = v

    @njit(cache=True)
    def _gesv_into(work, rhs, pivots):
        """LAPACK's gesv on the column-major ``work`` (n, n) and ``rhs`` (m, n): the
        solution into ``rhs``, or ``np.linalg.LinAlgError`` for a singular matrix. LAPACK
        writes through the buffers' pointers, so their shapes and layout are checked
        first (``ValueError``)."""
        n = work.shape[0]
        if not (work.shape[1] == n and rhs.shape[1] == n and pivots.shape[0] >= n and work.flags.c_contiguous
                and rhs.flags.c_contiguous and pivots.flags.c_contiguous):
            raise ValueError("linalg: the solve's work (n, n), right-hand side (m, n) and pivots (n,) buffers "
                             "must be C-contiguous and of those shapes")
        if _gesv(ord("d"), n, rhs.shape[0], work.ctypes, n, pivots.ctypes, rhs.ctypes, n) > 0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")

    @njit(cache=True)
    def solve_into(A, B, out, work, rhs, pivots):
        """``out[:] = np.linalg.solve(A, B)`` for A (n, n) and B (n, m), bit for bit (the
        LAPACK gesv that numba's ``np.linalg.solve`` calls, on the same column-major
        copies), into the caller's buffers instead of three new arrays per solve: the
        filters solve dozens of small systems a step. ``work`` (n, n) and ``rhs`` (m, n)
        are C-contiguous scratch, ``pivots`` (n,) of :data:`PIVOT_DTYPE`; ``out`` (n, m)
        may be ``B``; other shapes raise ``ValueError``.
        Raises ``np.linalg.LinAlgError`` as ``np.linalg.solve`` does: for an infinite or
        NaN entry, or a singular ``A``."""
        if not (A.shape[0] == A.shape[1] == B.shape[0] == work.shape[0] and rhs.shape[0] == B.shape[1]
                and out.shape[0] == B.shape[0] and out.shape[1] == B.shape[1]):
            raise ValueError("solve_into: A (n, n), B (n, m), out (n, m), work (n, n) and rhs (m, n) do not match")
        _column_major(A, work)
        _column_major(B, rhs)
        _gesv_into(work, rhs, pivots)
        for i in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[i, j] = rhs[j, i]

    @njit(cache=True)
    def inverse_into(A, out, work, pivots):
        """``out[:] = np.linalg.solve(A, np.eye(n))`` for A (n, n), bit for bit, as
        :func:`solve_into` with the identity (the team ball's 4 x 4 inverses): the identity
        solved in place in ``out`` ((n, n) C-contiguous, not ``A``), then turned into
        row-major order; other shapes raise ``ValueError``."""
        n = A.shape[0]
        if not (A.shape[1] == n and out.shape[0] == n and work.shape[0] == n):
            raise ValueError("inverse_into: A, out and work must all be (n, n)")
        _column_major(A, work)
        for i in range(n):
            for j in range(n):
                out[i, j] = 1.0 if i == j else 0.0
        _gesv_into(work, out, pivots)
        for i in range(n):  # the column-major solution into row-major order
            for j in range(i):
                out[i, j], out[j, i] = out[j, i], out[i, j]


@njit(cache=True)
def mahalanobis2_2(y0, y1, a, b, d):
    """y' S^-1 y of a 2-vector with S = [[a, b], [b, d]] (as :func:`estimators.bank.mahalanobis2`)."""
    det = max(a * d - b * b, 1e-300)
    return (d * (y0 * y0) - 2 * b * y0 * y1 + a * (y1 * y1)) / det


@njit(cache=True)
def spow(x, e):
    """libm ``pow(x, e)``: what numpy scalars and Python floats compute for ``x ** e``
    (which differs from ``x * x`` in the last bit now and then). ``e`` must come in as a
    run-time value: with a constant 2.0, LLVM would fold the call into ``x * x``."""
    return math.pow(x, e)


@njit(cache=True)
def largest_eigenvalue2(a, b, c):
    """``np.linalg.eigvalsh([[a, b], [b, c]])[-1]`` bit for bit, for entries between about
    1e-120 and 1e120 in magnitude (where LAPACK scales nothing): numpy's ``dsyevd`` hands a
    2 x 2 matrix to ``dsterf``, which splits it where ``b`` is negligible and else takes
    ``dlae2``'s larger root of the (QL or QR ordered) pair; the same operations here.
    Tested against numpy on every decoded 2 x 2 pose covariance of the team message and
    on random, nearly singular and equal-diagonal ones (``tests/estimators/test_messages.py``)."""
    if abs(b) <= (math.sqrt(abs(a)) * math.sqrt(abs(c))) * _EPS:  # dsterf's split
        return c if c > a else a
    e2 = b * b
    x, z = (c, a) if abs(c) < abs(a) else (a, c)  # QR iteration when |d(2)| < |d(1)|: dlae2(d(2), e, d(1))
    if abs(e2) <= (_EPS * _EPS) * abs(z * x):
        return c if c > a else a
    rte = math.sqrt(e2)
    sm, adf, ab = x + z, abs(x - z), abs(rte + rte)  # dlae2
    acmx, acmn = (x, z) if abs(x) > abs(z) else (z, x)
    if adf > ab:
        t = ab / adf
        rt = adf * math.sqrt(1.0 + t * t)
    elif adf < ab:
        t = adf / ab
        rt = ab * math.sqrt(1.0 + t * t)
    else:
        rt = ab * math.sqrt(2.0)
    if sm < 0.0:
        rt1 = 0.5 * (sm - rt)
    elif sm > 0.0:
        rt1 = 0.5 * (sm + rt)
    else:
        return 0.5 * rt  # rt2 = -rt / 2
    rt2 = (acmx / rt1) * acmn - (rte / rt1) * rte
    return rt2 if rt2 > rt1 else rt1  # dlasrt's ascending order, the last
