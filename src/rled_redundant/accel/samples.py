"""Pinocchio's terms over a run's logged samples in one call: what the signals derived after a
run read from a model (the Lyapunov function's M(q), what the networks must learn: M v̇_r + C v_r + G).

``M(q_k)`` (crba, whole) and ``M(q_k) a_k + C(q_k, v_k) w_k + G(q_k)`` (crba, the Coriolis matrix,
generalized gravity: the algorithms of :func:`~rled_redundant.model.known_terms`) for K samples,
computed by the C library of :mod:`.native` in one call when it is built — no Python per sample —
and through Pinocchio's Python bindings sample by sample when it is not (a fresh clone, the
compiled path off): the same algorithms, the same numbers to rounding. This module never builds
the library (a run never waits for a compiler it has not asked for).
"""

from __future__ import annotations

import ctypes

import numpy as np

from . import native

__all__ = ["mass_matrices", "inverse_terms"]


def mass_matrices(robot, q: np.ndarray) -> np.ndarray:
    """M(q_k) for each row of ``q`` (K × nq), shape (K, n, n) [kg·m²]."""
    q = np.ascontiguousarray(q, dtype=float)
    M = np.empty((len(q), robot.n, robot.n))
    lib = _library()
    if lib is None:
        for k, qk in enumerate(q):
            M[k] = robot.mass_matrix(qk)
        return M
    lib.rled_terms_over(native.handle(robot), len(q), _address(q), None, None, None, None, _address(M))
    return M


def inverse_terms(robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``M(q_k) a_k + C(q_k, v_k) w_k + G(q_k)`` for each sample (rows of K × n arrays) [N·m]: with
    ``w = v`` Pinocchio's inverse dynamics; with ``w = v_r`` the X of eq. 21."""
    q, v, a, w = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a, w))
    X = np.empty((len(q), robot.n))
    lib = _library()
    if lib is None:
        for k in range(len(q)):
            X[k] = (robot.mass_matrix(q[k]) @ a[k] + robot.coriolis_matrix(q[k], v[k]) @ w[k]
                    + robot.gravity_torque(q[k]))
        return X
    lib.rled_terms_over(native.handle(robot), len(q), _address(q), _address(v), _address(a), _address(w),
                        _address(X), None)
    return X


def _address(x: np.ndarray) -> int:
    return x.ctypes.data


_loaded: list = []


def _library():
    """The C library with ``rled_terms_over`` declared (loaded once per process), or None while it
    is not built (or is damaged)."""
    if _loaded:
        return _loaded[0]
    if not native.library_ok():
        return None
    try:
        lib = native.load()
    except Exception:  # noqa: BLE001 — a library that cannot be loaded: the bindings do it
        return None
    pointer = ctypes.c_void_p
    lib.rled_terms_over.restype = None
    lib.rled_terms_over.argtypes = [pointer, ctypes.c_long, pointer, pointer, pointer, pointer, pointer, pointer]
    _loaded.append(lib)
    return lib
