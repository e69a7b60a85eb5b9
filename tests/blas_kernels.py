"""Which of OpenBLAS's kernels NumPy runs, and how to choose them.

OpenBLAS picks its kernels for the processor when it loads (Haswell's on AVX2 machines,
SkylakeX's on AVX-512 ones, ...), and they round differently. ``OPENBLAS_CORETYPE``, set before
NumPy is imported, picks them instead. rled_redundant's compiled products round as the Haswell
kernels do (``rled_redundant._products``), so tests/test_products.py compares them with NumPy on
those kernels; the paper's runs never call BLAS (tests/test_regression.py runs them under
several kernels and gets the same bits).
"""

from __future__ import annotations

import ctypes
import platform
from pathlib import Path

VARIABLE = "OPENBLAS_CORETYPE"
_CORENAME = ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
             "openblas_get_corename")


def x86_flags() -> set[str]:
    """The processor's feature flags (Linux, x86-64), else an empty set."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return set()
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((line for line in info.splitlines() if line.startswith("flags")), "")
    return set(line.partition(":")[2].split())


def runs_haswell_kernels() -> bool:
    """Whether this processor can run OpenBLAS's Haswell kernels (AVX2 and FMA)."""
    return {"avx2", "fma"} <= x86_flags()


def numpy_openblas_core() -> str | None:
    """The kernels (core name) of the OpenBLAS NumPy loaded in this process, if it can be told."""
    import numpy  # noqa: F401  (loads its OpenBLAS)

    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return None
    paths = sorted({line.split()[-1] for line in maps.splitlines() if "openblas" in line.lower() and "/" in line})
    for path in paths:
        if "numpy" not in path:
            continue
        library = ctypes.CDLL(path)
        for name in _CORENAME:
            function = getattr(library, name, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return None
