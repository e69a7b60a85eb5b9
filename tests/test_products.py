"""The compiled matrix products round as NumPy's ``@`` (OpenBLAS's Haswell kernels) rounds, bit
for bit, for the shapes and memory orders the laws use — and give NumPy's result where they call
BLAS. tests/conftest.py has NumPy run those kernels on any processor that can (tests/blas_kernels.py)."""

import numpy as np
import pytest

from blas_kernels import VARIABLE, numpy_openblas_core
from rled_redundant._products import dot, mm, mv, vm

_CORE = numpy_openblas_core()
pytestmark = pytest.mark.skipif(
    _CORE != "Haswell",
    reason=f"NumPy runs OpenBLAS's {_CORE or 'unknown'} kernels, not the Haswell kernels the products reproduce "
           f"(a processor without AVX2 and FMA, or {VARIABLE} set to another core before the tests)")


def _operand(rng, rows, cols, order):
    """A (rows × cols) matrix in C order, or as the transpose of a C-ordered array ("F")."""
    return rng.normal(size=(rows, cols)) if order == "C" else rng.normal(size=(cols, rows)).T


@pytest.mark.parametrize("rows", [1, 2, 3, 4, 5, 6, 7, 9, 13])
@pytest.mark.parametrize("cols", [1, 2, 3, 4, 5, 7, 9, 20, 33, 64, 70])
@pytest.mark.parametrize("order", ["C", "F"])
def test_matrix_vector_products_round_as_numpy(rows, cols, order, rng):
    for _ in range(50):
        A, x = _operand(rng, rows, cols, order), rng.normal(size=cols)
        np.testing.assert_array_equal(mv(A, x), A @ x)
        y = rng.normal(size=rows)
        np.testing.assert_array_equal(vm(y, A), y @ A)


@pytest.mark.parametrize("m,k,n", [(2, 3, 2), (3, 2, 2), (3, 2, 3), (2, 3, 3), (3, 3, 3), (2, 7, 2), (7, 3, 7),
                                   (7, 7, 7), (6, 7, 6), (7, 6, 6), (4, 2, 4), (5, 1, 3)])
@pytest.mark.parametrize("orders", ["CC", "FC", "CF", "FF"])
def test_matrix_products_round_as_numpy(m, k, n, orders, rng):
    for _ in range(50):
        A, B = _operand(rng, m, k, orders[0]), _operand(rng, k, n, orders[1])
        np.testing.assert_array_equal(mm(A, B), A @ B)
    J = rng.normal(size=(m, k))
    np.testing.assert_array_equal(mm(J, J.T), J @ J.T)  # NumPy takes SYRK for this one


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 15, 16, 35])
def test_dot_products_round_as_numpy(n, rng):
    for _ in range(50):
        a, b = rng.normal(size=n), rng.normal(size=n)
        assert dot(a, b) == a @ b


def test_empty_operands_give_zeros():
    assert mv(np.zeros((3, 0)), np.zeros(0)).tolist() == [0.0, 0.0, 0.0]
    assert mm(np.zeros((2, 0)), np.zeros((0, 2))).tolist() == [[0.0, 0.0], [0.0, 0.0]]
