"""The compiled path's small linear algebra (accel/small.py): the rewrite of a law's source, and
the loops numba compiles in place of BLAS and LAPACK, against NumPy's own results and errors."""

import inspect

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from rled_redundant.accel import small  # noqa: E402
from rled_redundant.redundancy import pseudo_inverse  # noqa: E402


def law(A, B, x):
    """A law as a user writes one: operators and NumPy's names (one of them called with a keyword)."""
    y = A @ x + np.dot(B, x)
    K = np.linalg.inv(A) @ B
    return y, K, np.linalg.det(A), np.linalg.solve(A, x), np.linalg.norm(y), np.linalg.norm(K, ord=None)


def test_the_rewrite_replaces_the_small_linear_algebra_and_keeps_the_file_and_lines():
    new = small.rewrite(law)
    assert new is not law and new.__code__.co_filename == law.__code__.co_filename
    assert new.__code__.co_firstlineno == law.__code__.co_firstlineno and new.__qualname__ == law.__qualname__
    names = set(new.__code__.co_names)
    assert {"_rled_small_matmul", "_rled_small_inv", "_rled_small_det", "_rled_small_solve", "_rled_small_norm"} <= names
    rng = np.random.default_rng(1)
    A, B, x = rng.normal(size=(3, 3)) + 3 * np.eye(3), rng.normal(size=(3, 3)), rng.normal(size=3)
    for got, want in zip(new(A, B, x), law(A, B, x)):  # as Python the replacements are NumPy's own
        np.testing.assert_array_equal(got, want)
    assert "np.linalg.norm(K, ord=None)" in inspect.getsource(law)  # a keyword call is left to numba


def test_a_function_without_linear_algebra_is_left_as_it_is():
    def plain(a, b):
        return a + b

    assert small.rewrite(plain) is plain


@pytest.fixture(scope="module")
def compiled():
    from numba import njit

    small.register()
    two = {"matmul": lambda a, b: small.matmul(a, b), "solve": lambda a, b: small.solve(a, b)}
    one = {"inv": lambda a: small.inv(a), "det": lambda a: small.det(a), "norm": lambda x: small.norm(x)}
    return {name: njit(fn) for name, fn in {**two, **one}.items()}  # (called from compiled code: the loops)


def _operands():
    rng = np.random.default_rng(7)
    for m, k, n in ((2, 3, 3), (3, 3, 3), (7, 7, 7), (1, 4, 2), (20, 20, 20)):  # the last: BLAS
        a, b = rng.normal(size=(m, k)), rng.normal(size=(k, n))
        yield a, b
        yield np.asfortranarray(a), b[:, ::-1]  # Fortran order and a strided view
        yield a.T.copy().T, b
    yield rng.normal(size=(3, 0)), rng.normal(size=(0, 2))  # an empty inner size: zeros


@pytest.mark.slow
def test_products_are_numpys_to_rounding_for_every_shape_and_layout(compiled):
    matmul = compiled["matmul"]
    for a, b in _operands():
        np.testing.assert_allclose(matmul(a, b), a @ b, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(matmul(a, b[:, 0] if b.shape[1] else b[:, :0].sum(axis=1)),
                                   a @ (b[:, 0] if b.shape[1] else b[:, :0].sum(axis=1)), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(matmul(a[0], b), a[0] @ b, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(matmul(a[0], a[1 % a.shape[0]]), a[0] @ a[1 % a.shape[0]], rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="incompatible array sizes"):
        matmul(np.ones((2, 3)), np.ones((2, 3)))


@pytest.mark.slow
def test_inverse_determinant_and_solve_are_numpys_to_rounding(compiled):
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 7, 20):
        A = rng.normal(size=(n, n))
        A[[0, -1]] = A[[-1, 0]]  # a row exchange for the pivoting to find
        b, B = rng.normal(size=n), rng.normal(size=(n, 2))
        np.testing.assert_allclose(compiled["inv"](A), np.linalg.inv(A), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(compiled["inv"](A.T), np.linalg.inv(A.T), rtol=1e-10, atol=1e-12)
        assert compiled["det"](A) == pytest.approx(np.linalg.det(A), rel=1e-12)
        np.testing.assert_allclose(compiled["solve"](A, b), np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(compiled["solve"](A, B), np.linalg.solve(A, B), rtol=1e-10, atol=1e-12)
    assert compiled["det"](np.array([[1.0, 2.0], [2.0, 4.0]])) == 0.0


@pytest.mark.slow
def test_the_errors_are_numbas_own(compiled):
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(np.linalg.LinAlgError, match="singular to machine precision"):
        compiled["inv"](singular)
    with pytest.raises(np.linalg.LinAlgError, match="singular to machine precision"):
        compiled["solve"](singular, np.ones(2))
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        compiled["inv"](np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        compiled["det"](np.array([[np.inf, 0.0], [0.0, 1.0]]))
    with pytest.raises(np.linalg.LinAlgError, match="must be square"):
        compiled["inv"](np.ones((2, 3)))


@pytest.mark.slow
def test_norms_are_numpys_and_scaled_where_the_squares_leave_the_range(compiled):
    rng = np.random.default_rng(5)
    for x in (rng.normal(size=3), rng.normal(size=(5, 3)), np.zeros(4), rng.normal(size=(3, 4))[:, ::2]):
        assert compiled["norm"](x) == pytest.approx(np.linalg.norm(x), rel=1e-14, abs=0.0)
    # where the squares over- or underflow, the norm itself (as BLAS's nrm2 gives it; NumPy's vector norm overflows)
    assert compiled["norm"](np.array([3e200, 4e200])) == pytest.approx(5e200, rel=1e-14)
    assert compiled["norm"](np.array([3e-200, -4e-200])) == pytest.approx(5e-200, rel=1e-14)
    assert compiled["norm"](np.array([np.inf, 1.0])) == np.inf
    assert np.isnan(compiled["norm"](np.array([np.nan, 1.0])))


@pytest.mark.slow
def test_a_rewritten_law_compiles_and_gives_numpys_numbers(compiled):
    from numba import njit
    from numba.extending import overload

    rewritten = small.rewrite(pseudo_inverse)
    assert rewritten is not pseudo_inverse

    def shipped(J):
        return pseudo_inverse(J)

    overload(pseudo_inverse, strict=False)(lambda J: rewritten)
    J = np.random.default_rng(2).normal(size=(2, 3))
    for got, want in zip(njit(shipped)(J), pseudo_inverse(J)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def test_a_laws_overload_is_its_rewrite_made_once_when_numba_first_types_it(monkeypatch):
    """Registering a law with numba (each run that loads a compiled form) rewrites nothing: the
    rewrite is made at the first typing of a call (a compile), once, and is the law's rewrite."""
    from rled_redundant import accel

    calls, real = [], small.rewrite
    monkeypatch.setattr(small, "rewrite", lambda fn: calls.append(fn) or real(fn))
    implementation = accel._implementation(pseudo_inverse)
    assert calls == []
    first = implementation("the argument types")
    assert first is implementation("other argument types") and calls == [pseudo_inverse]
    assert first is not pseudo_inverse and first.__code__.co_filename == pseudo_inverse.__code__.co_filename
