"""Matrix products for the compiled laws, rounded as NumPy rounds them.

NumPy hands every ``@`` to OpenBLAS. Calling BLAS from compiled code gives the same bits but
costs 0.2–0.3 µs a call for a 3×3 product (argument checks, buffers, dispatch) — more than
all the other arithmetic of a law — so the laws call these loops instead. They reproduce the
order of operations of OpenBLAS's kernels for small operands (fused multiply-adds where the
kernel uses them), so that a law gives the bits its NumPy formulation gave; that matters
because the voltage of the proposed controller multiplies rounding differences of the
desired current by L/τ ≈ 4500 (``tests/test_regression.py`` holds results to 1e-12).
Outside the sizes reproduced here they call BLAS. ``tests/test_products.py`` checks them
against NumPy, bit for bit, on the machine the tests run on.

* :func:`mm` (``A @ B``): DGEMM accumulates each entry over k with fused multiply-adds.
* :func:`mv` (``A @ x``): DGEMV; C-ordered A with at most 3 columns, or the transpose of a
  C-ordered array with at most 3 rows, are reproduced (the kernels' scalar tails).
* :func:`vm` (``x @ A``) and :func:`dot` (``a @ b``, DDOT: a plain sum below 16 entries).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from ._numba import law

__all__ = ["fma", "mm", "mv", "vm", "dot", "cross3"]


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
    y = np.empty(rows)
    if rows == 1:  # NumPy takes a dot product
        y[0] = dot(A[0], x)
        return y
    if A.flags.c_contiguous and cols <= 3:  # DGEMV_T, rows of A against x
        for i in range(rows):
            if cols == 1:
                s = A[i, 0] * x[0]
            elif cols == 2:
                s = fma(A[i, 0], x[0], A[i, 1] * x[1])
            else:
                s = fma(A[i, 2], x[2], fma(A[i, 0], x[0], A[i, 1] * x[1]))
            y[i] = 0.0 + s
        return y
    if A.flags.f_contiguous and rows <= 3 and A.strides[1] == 8 * rows:  # DGEMV_N, columns of A
        for i in range(rows):
            s = 0.0
            j = 0
            while j + 4 <= cols:
                s += A[i, j] * x[j] + A[i, j + 1] * x[j + 1]
                s += A[i, j + 2] * x[j + 2] + A[i, j + 3] * x[j + 3]
                j += 4
            while j < cols:
                s += A[i, j] * x[j]
                j += 1
            y[i] = 0.0 + s
        return y
    return A @ x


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
