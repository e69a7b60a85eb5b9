"""Checks of vector parameters shared by the parameter dataclasses (motors, gains)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .exceptions import ParameterError

__all__ = ["vector", "positive_diagonal", "nonnegative_entries"]


def vector(value: float | Sequence[float], n: int | None, label: str, item: str = "joint") -> np.ndarray:
    """``value`` as a read-only float vector of ``n`` entries (a scalar is repeated; ``n =
    None``: as many entries as given, at least one)."""
    arr = np.asarray(value, dtype=float)
    if n is None:
        arr = np.atleast_1d(arr).copy()
    elif arr.ndim == 0:
        arr = np.full(n, float(arr))
    else:
        arr = arr.copy()
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        raise ParameterError(
            f"{label} must be a scalar or have one entry per {item}"
            f"{f' ({n})' if n is not None else ''}, got shape {np.shape(value)}.")
    arr.setflags(write=False)
    return arr


def positive_diagonal(value: float | Sequence[float], label: str, n: int | None = None) -> np.ndarray:
    """The diagonal of a positive definite diagonal matrix (a gain), checked: :func:`vector`
    with every entry > 0."""
    arr = vector(value, n, label)
    if np.any(~(arr > 0)):
        raise ParameterError(f"{label} must be positive definite (every diagonal entry > 0), got {arr.tolist()}.")
    return arr


def nonnegative_entries(value: Sequence[float], n: int, label: str, note: str = "") -> np.ndarray:
    """``value`` as a float vector of exactly ``n`` entries, each >= 0 (an initial adaptive bound)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or np.any(arr < 0):
        raise ParameterError(f"{label} must be {n} non-negative entries{note}, got {arr.tolist()}.")
    return arr
