"""Matrix products for the compiled laws, rounded as NumPy rounds them.

NumPy hands every ``@`` to OpenBLAS. Calling BLAS from compiled code gives the same bits but
costs 0.2–0.3 µs a call for a 3×3 product (argument checks, buffers, dispatch) — more than
all the other arithmetic of a law — so the laws call these loops instead. They reproduce the
order of operations of OpenBLAS's Haswell kernels (those it runs on AVX2 processors) for small
operands (fused multiply-adds where the kernel uses them), so that a law gives the bits its NumPy
formulation gave, on every processor: OpenBLAS picks other kernels on others (SkylakeX's on
AVX-512 machines), which round differently, but these loops do not change; that matters
because the voltage of the proposed controller multiplies rounding differences of the
desired current by L/τ ≈ 4500 (``tests/test_regression.py`` holds results to 1e-12).
Outside the sizes reproduced here they call BLAS. ``tests/test_products.py`` checks them
against NumPy on the Haswell kernels, bit for bit.

* :func:`mm` (``A @ B``): DGEMM accumulates each entry over k with fused multiply-adds.
* :func:`mv` (``A @ x``): DGEMV, for C-ordered A and for the transpose of a C-ordered
  array, up to 64 rows and columns (the Haswell kernels: vector lanes, then scalar tails).
* :func:`vm` (``x @ A``) and :func:`dot` (``a @ b``, DDOT: a plain sum below 16 entries).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from ._numba import law

__all__ = ["fma", "mm", "mv", "vm", "dot", "cross3", "cross_into"]


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` rounded once (LLVM's fma: the processor's instruction, or libm's fma)."""
    if not all(isinstance(x, types.Float) for x in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@law
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a @ b`` of two vectors."""
    n = a.size
    if n >= 16:
        return np.ascontiguousarray(a) @ np.ascontiguousarray(b)
    total = 0.0
    for i in range(n):
        total += b[i] * a[i]
    return total


@law
def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A @ x`` of a matrix and a vector."""
    rows, cols = A.shape
    if rows == 0 or cols == 0:
        return np.zeros(rows)
    if rows == 1:  # NumPy takes a dot product
        y = np.empty(1)
        y[0] = dot(A[0], x)
        return y
    if rows <= 64 and cols <= 64:  # (the kernels work in chunks of 2048)
        if A.flags.c_contiguous:
            return _gemv_t(A, x)
        if A.flags.f_contiguous and A.strides[1] == 8 * rows:
            return _gemv_n(A, x)
    return A @ x


@law
def _gemv_t(A, x):
    """DGEMV_T (C-ordered A, each output a dot product of a row with x): the first
    multiple-of-4 entries by vector kernels (outputs four at a time with FMA lanes, then two,
    then one with plain lanes), the last ``cols mod 4`` by a fused scalar tail."""
    rows, cols = A.shape
    tail = cols & 3
    body = cols - tail
    y = np.zeros(rows)
    if body > 0:
        j = 0
        while j + 4 <= rows:
            for i in range(j, j + 4):  # four lanes accumulating with FMA, then (l0 + l2) + (l1 + l3)
                l0 = l1 = l2 = l3 = 0.0
                for b in range(0, body, 4):
                    l0 = fma(A[i, b], x[b], l0)
                    l1 = fma(A[i, b + 1], x[b + 1], l1)
                    l2 = fma(A[i, b + 2], x[b + 2], l2)
                    l3 = fma(A[i, b + 3], x[b + 3], l3)
                y[i] = 0.0 + ((l0 + l2) + (l1 + l3))
            j += 4
        if rows - j >= 2:
            for i in range(j, j + 2):  # two plain lanes over pairs
                l0 = l1 = 0.0
                for b in range(0, body, 2):
                    l0 += A[i, b] * x[b]
                    l1 += A[i, b + 1] * x[b + 1]
                y[i] = 0.0 + (l0 + l1)
            j += 2
        if rows - j == 1:  # two pairs of plain lanes
            l0 = l1 = m0 = m1 = 0.0
            for b in range(0, body, 4):
                l0 += A[j, b] * x[b]
                l1 += A[j, b + 1] * x[b + 1]
                m0 += A[j, b + 2] * x[b + 2]
                m1 += A[j, b + 3] * x[b + 3]
            y[j] = 0.0 + ((l0 + m0) + (l1 + m1))
    for i in range(rows):
        if tail == 1:
            y[i] = fma(A[i, body], x[body], y[i])
        elif tail == 2:
            y[i] = y[i] + fma(A[i, body], x[body], A[i, body + 1] * x[body + 1])
        elif tail == 3:
            y[i] = y[i] + fma(A[i, body + 2], x[body + 2], fma(A[i, body], x[body], A[i, body + 1] * x[body + 1]))
    return y


@law
def _gemv_n(A, x):
    """DGEMV_N (A the transpose of a C-ordered array, ``A @ x`` a sum of its columns): the
    first multiple-of-4 rows by vector kernels (columns four, then two, then one at a time),
    the last ``rows mod 4`` by a scalar tail (pairwise when that is all of A)."""
    rows, cols = A.shape
    tail = rows & 3
    body = rows - tail
    y = np.zeros(rows)
    if body > 0:
        j = 0
        while j + 4 <= cols:
            for i in range(body):
                s0 = fma(A[i, j + 2], x[j + 2], A[i, j] * x[j])
                s1 = fma(A[i, j + 3], x[j + 3], A[i, j + 1] * x[j + 1])
                y[i] = y[i] + (s0 + s1)
            j += 4
        if cols - j >= 2:
            for i in range(body):
                y[i] = y[i] + (A[i, j] * x[j] + A[i, j + 1] * x[j + 1])
            j += 2
        if cols - j == 1:
            for i in range(body):
                y[i] = y[i] + A[i, j] * x[j]
    for i in range(body, rows):
        s = 0.0
        j = 0
        if body == 0:  # the tail is all of A: columns two at a time in blocks of four
            while j + 4 <= cols:
                s += A[i, j] * x[j] + A[i, j + 1] * x[j + 1]
                s += A[i, j + 2] * x[j + 2] + A[i, j + 3] * x[j + 3]
                j += 4
        while j < cols:
            s += A[i, j] * x[j]
            j += 1
        y[i] = 0.0 + s
    return y


@law
def vm(x: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``x @ A`` of a vector and a matrix."""
    return mv(A.T, x)


@law
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` of two matrices."""
    m, k = A.shape
    n = B.shape[1]
    if k > 64:  # the kernels block the sum over k
        return A @ B
    if k == 0:
        return np.zeros((m, n))
    C = np.empty((m, n))
    for i in range(m):
        for j in range(n):
            s = A[i, 0] * B[0, j]
            for l in range(1, k):
                s = fma(A[i, l], B[l, j], s)
            C[i, j] = 0.0 + s
    return C


@law
def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of two 3-vectors, rounded as ``numpy.cross`` rounds it."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@law
def cross_into(out: np.ndarray, a: np.ndarray, b: np.ndarray, add: bool = False) -> None:
    """``out = a × b`` (``out += a × b`` with ``add``) of 3-vectors, rounded as :func:`cross3`."""
    c0, c1, c2 = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    if add:
        out[0] += c0
        out[1] += c1
        out[2] += c2
    else:
        out[0], out[1], out[2] = c0, c1, c2
