"""How the laws are compiled: numba, nopython, cached on disk, IEEE arithmetic.

The laws of the controllers, the plant's friction, disturbances and motor equation, and
the manipulability gradient are plain array functions decorated with :func:`law`. They are
the only implementation of each equation: Python calls them directly (numba's dispatcher),
and the simulation step calls a few fused laws that call the others, so that a step
crosses from Python into compiled code a handful of times instead of issuing a hundred
small NumPy calls (each costs about a microsecond, as much as a Pinocchio algorithm on a
3-joint arm).

Settings, and why:

* ``cache=True``: the machine code is written next to the sources (``__pycache__``, or
  numba's user-wide cache if that is not writable) and reloaded by later processes. A
  compiled law contains the laws it calls, which numba's cache does not track across
  files; the locator below therefore keys every law's cache on the contents of all the
  package's modules that define laws, so that a change of any law recompiles (once).
* ``error_model="numpy"``: division by zero gives inf/nan as in NumPy instead of raising.
* no ``fastmath``: the compiler may not reassociate or fuse operations, so every sum and
  product is rounded as written, as NumPy rounds it; matrix products go through
  :mod:`rled_redundant._products`, which rounds them as NumPy's BLAS does. Results agree
  with the NumPy formulation of the laws bit for bit (``tests/test_regression.py``).

:func:`borrowed` hands compiled code an array without numba's reference count, for the
arrays a compiled loop is given by Python and holds for the whole call (see its docstring).
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import numpy as np
from numba import njit, types
from numba.core import caching, cgutils
from numba.extending import intrinsic, register_jitable

__all__ = ["law", "Pack", "part", "borrowed", "borrowed_or_none", "sources_digest"]

_PACKAGE = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def _package_stamp(stamps: tuple) -> bytes:
    digest = hashlib.sha256()
    for path, _, _ in stamps:
        text = Path(path).read_bytes()
        if b"@law" in text:
            digest.update(path.encode() + text)
    return digest.digest()


class _PackageStamp:
    """A numba cache locator whose freshness stamp covers every module of the package that
    defines laws."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(_PACKAGE):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return _package_stamp(_stamps())


def _stamps() -> tuple:
    files = sorted(_PACKAGE.rglob("*.py"))
    return tuple((str(f), (st := os.stat(f)).st_mtime_ns, st.st_size) for f in files)


def sources_digest() -> str:
    """The digest of every module of the package that defines laws: what their compiled code
    depends on (the freshness stamp of numba's cache, and the key of :mod:`rled_redundant.ahead`)."""
    return _package_stamp(_stamps()).hex()


def _numba_class(name: str):
    """A class of numba's caching module (public names since numba 0.61, "_" before)."""
    return getattr(caching, name, None) or getattr(caching, "_" + name)


class _InTreeLocator(_PackageStamp, _numba_class("InTreeCacheLocator")):
    pass


class _UserWideLocator(_PackageStamp, _numba_class("UserWideCacheLocator")):
    pass


_numba_class("CacheImpl")._locator_classes[:0] = [_InTreeLocator, _UserWideLocator]


def law(fn):
    """Compile ``fn`` as a law (see the module docstring)."""
    return njit(cache=True, error_model="numpy")(fn)


class Pack:
    """Fixed float arrays end to end in one read-only vector, to hand to compiled code.

    Each array argument of a compiled function costs about 0.1 µs to dispatch, so a law
    with a dozen constant parameters takes them as two arguments, ``values`` and
    ``bounds``; part ``i`` is ``values[bounds[i]:bounds[i + 1]]`` (:func:`part`), in the
    order given here. The module that builds a pack names the indices next to it.
    """

    def __init__(self, *parts) -> None:
        flat = [np.ravel(np.asarray(p, dtype=float)) for p in parts]
        self.values = np.concatenate(flat) if flat else np.zeros(0)
        self.bounds = np.cumsum([0] + [f.size for f in flat]).astype(np.int64)
        self.values.setflags(write=False)
        self.bounds.setflags(write=False)


@law
def part(values: np.ndarray, bounds: np.ndarray, i: int) -> np.ndarray:
    """Part ``i`` of a :class:`Pack` (flat; reshape 2-D parts)."""
    return values[bounds[i]:bounds[i + 1]]



@intrinsic
def borrowed(typingctx, array):
    """``array`` (the same data, shape and strides) without a reference count.

    Numba counts the references to every array and to each view of it (a slice, a reshape,
    a :func:`part`) with an atomic increment and decrement: about 8 ns each, and a step of the
    compiled loop makes thousands of them on the few long-lived arrays it is given. A borrowed
    array and its views count nothing. Use it only on arrays that outlive the compiled call —
    the arguments Python passes in, which it holds until the call returns — and never return
    one to Python or keep it past the call."""
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        source = context.make_array(array)(context, builder, value=args[0])
        view = context.make_array(array)(context, builder)
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, name, getattr(source, name))
        return view._getvalue()

    return array(array), codegen


@register_jitable
def borrowed_or_none(array):
    """:func:`borrowed` of an array argument that may be None (compiled code only)."""
    if array is None:
        return array
    return borrowed(array)
