"""Pinocchio called from compiled code: the small C library of ``pinocchio_step.cpp``.

The compiled simulation loop (:mod:`rled_redundant.compiled_run`) calls Pinocchio's
algorithms through four plain C functions instead of through the Python bindings, which
cost more than the algorithms themselves on a small arm. The library is built on first use
with the machine's C++ compiler against the headers of the installed ``pin`` and
``cmeel-eigen`` wheels and linked to the same ``libpinocchio_default`` the bindings use, so
it computes bit for bit what ``pin.crba`` and the others return; it is kept in a cache
directory (``RLED_REDUNDANT_CACHE``, else ``$XDG_CACHE_HOME/rled_redundant``, else
``~/.cache/rled_redundant``) under a name that covers the source, the compiler flags, the
Python and the Pinocchio installation, so a change of any rebuilds it (≈ 15 s, once).

Nothing depends on it: when it cannot be built (no compiler, no headers) the simulator
falls back to the step that calls Pinocchio from Python, with the same results, and says
why once (:class:`NativeUnavailableWarning`). ``RLED_REDUNDANT_NATIVE=0`` turns it off.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from pathlib import Path

__all__ = ["NativeUnavailableWarning", "available", "library", "addresses", "reason", "cache_dir", "switched_off"]

INTERFACE_VERSION = 1
_SOURCE = Path(__file__).with_name("pinocchio_step.cpp")
# what pinocchio's CMake targets ask of code that uses them (pinocchioTargets.cmake)
_DEFINES = ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "BOOST_MPL_LIMIT_LIST_SIZE=30",
            "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
            "BOOST_FUSION_INVOKE_MAX_ARITY=12")
_FLAGS = ("-O2", "-std=c++17", "-shared", "-fPIC", "-w")


class NativeUnavailableWarning(RuntimeWarning):
    """The compiled step library could not be built or loaded; runs use the Python step."""


def _prefix() -> Path:
    """The installation prefix of the ``pin`` wheel (its include/, lib/)."""
    import pinocchio

    path = Path(pinocchio.__file__).resolve()
    for parent in path.parents:
        if (parent / "include" / "pinocchio" / "config.hpp").is_file():
            return parent
    raise RuntimeError(f"no include/pinocchio/config.hpp above {path}: this pinocchio installation has no "
                       f"C++ headers (install the 'pin' wheel from PyPI)")


def cache_dir() -> Path:
    """Where the built library is kept (see the module docstring)."""
    root = os.environ.get("RLED_REDUNDANT_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "rled_redundant"


def _command(prefix: Path, output: Path) -> list[str]:
    include = prefix / "include"
    eigen = include / "eigen3"
    if not (eigen / "Eigen" / "Core").is_file():
        raise RuntimeError(f"the Eigen headers are not in {eigen} (pip install cmeel-eigen)")
    compiler = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        raise RuntimeError("no C++ compiler (g++ or c++ on PATH, or CXX)")
    python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    return [compiler, *_FLAGS, *(f"-D{d}" for d in _DEFINES), f"-I{include}", f"-I{eigen}",
            f"-I{sysconfig.get_paths()['include']}", str(_SOURCE), "-o", str(output),
            f"-L{prefix / 'lib'}", "-lpinocchio_default", f"-l{python}", f"-Wl,-rpath,{prefix / 'lib'}"]


def _build() -> Path:
    prefix = _prefix()
    import pinocchio

    key = hashlib.sha256()
    for part in (_SOURCE.read_bytes(), repr(_command(prefix, Path("out"))).encode(), pinocchio.__version__.encode(),
                 sys.version.encode()):
        key.update(part)
    target = cache_dir() / f"pinocchio_step-{key.hexdigest()[:16]}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    print(f"rled_redundant: building the compiled step library (once, about 15 s) in {target.parent}",
          file=sys.stderr)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        output = Path(tmp) / target.name
        done = subprocess.run(_command(prefix, output), capture_output=True, text=True)
        if done.returncode != 0:
            tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-8:])
            raise RuntimeError(f"the C++ compiler failed:\n{tail}")
        os.replace(output, target)  # atomic: a concurrent build of the same key writes the same file
    return target


def switched_off(variable: str) -> bool:
    """Whether the environment variable ``variable`` turns something off (0, no, off, false)."""
    return os.environ.get(variable, "1").strip().lower() in ("0", "no", "off", "false")


@functools.lru_cache(maxsize=None)
def _load() -> tuple[ctypes.CDLL | None, str]:
    if switched_off("RLED_REDUNDANT_NATIVE"):
        return None, "turned off by RLED_REDUNDANT_NATIVE"
    try:
        path = _build()
        lib = ctypes.CDLL(str(path))
        lib.rled_interface_version.restype = ctypes.c_long
        if lib.rled_interface_version() != INTERFACE_VERSION:
            raise RuntimeError(f"{path} has interface {lib.rled_interface_version()}, expected {INTERFACE_VERSION}")
        for name in ("rled_model_address", "rled_data_address"):
            function = getattr(lib, name)
            function.restype, function.argtypes = ctypes.c_void_p, [ctypes.py_object]
        import llvmlite.binding

        llvmlite.binding.load_library_permanently(str(path))  # numba's compiled code finds the symbols
    except Exception as exc:  # noqa: BLE001 — any failure means: use the Python step
        message = (f"rled_redundant: the compiled step library is not available ({exc}); simulations "
                   f"use the step that calls Pinocchio from Python (same results, slower). "
                   f"Set RLED_REDUNDANT_NATIVE=0 to silence this.")
        warnings.warn(message, NativeUnavailableWarning, stacklevel=3)
        return None, str(exc)
    return lib, ""


def available() -> bool:
    """Whether the compiled step library is built and loaded (building it if needed)."""
    return _load()[0] is not None


def reason() -> str:
    """Why the library is not available ("" when it is)."""
    return _load()[1]


def library() -> ctypes.CDLL:
    """The loaded library (see :func:`available`)."""
    lib, why = _load()
    if lib is None:
        raise RuntimeError(f"the compiled step library is not available: {why}")
    return lib


def addresses(robot) -> tuple[int, int] | None:
    """The addresses of the C++ Model and Data of a :class:`~rled_redundant.model.RobotModel`
    (valid while ``robot`` lives), or None, said once, when this pinocchio's objects are not
    the C++ types the library was built against (then runs use the Python step)."""
    lib = library()
    model, data = lib.rled_model_address(robot.model), lib.rled_data_address(robot.data)
    if not model or not data:
        _mismatch()
        return None
    return int(model), int(data)


@functools.lru_cache(maxsize=None)
def _mismatch() -> None:
    warnings.warn("rled_redundant: this pinocchio's Model and Data are not the C++ types the compiled step "
                  "library was built against; simulations use the step that calls Pinocchio from Python "
                  "(same results, slower). Set RLED_REDUNDANT_NATIVE=0 to silence this.",
                  NativeUnavailableWarning, stacklevel=4)
