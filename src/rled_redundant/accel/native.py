"""Pinocchio from compiled code: the C functions of ``pinocchio_terms.cpp``, built, loaded, and
given to numba as the compiled forms of :func:`~rled_redundant.model.known_terms` and
:func:`~rled_redundant.model.forward_dynamics`.

The library is built with the machine's C++ compiler against the headers of the installed
``pin`` wheel, with the compile definitions that Pinocchio's own CMake targets export (read
from its ``pinocchioTargets.cmake``), and linked to the ``libpinocchio_default`` its Python
bindings use. It is kept in the cache folder under a name that covers its source, the command
and the Pinocchio and Python installations, with its checksum beside it.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from ..exceptions import CompileError

INTERFACE_VERSION = 2
SOURCE = Path(__file__).with_name("pinocchio_terms.cpp")


def cache_dir() -> Path:
    """``RLED_REDUNDANT_CACHE``, else ``$XDG_CACHE_HOME/rled_redundant``, else ``~/.cache/rled_redundant``."""
    root = os.environ.get("RLED_REDUNDANT_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "rled_redundant"


def _prefix() -> Path:
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        if (parent / "include" / "pinocchio" / "config.hpp").is_file():
            return parent
    raise CompileError("this pinocchio installation has no C++ headers (install the 'pin' wheel from PyPI)")


def _exported_definitions(prefix: Path) -> list[str]:
    """The INTERFACE_COMPILE_DEFINITIONS of pinocchio's header and default-library targets."""
    targets = prefix / "lib" / "cmake" / "pinocchio" / "pinocchioTargets.cmake"
    if not targets.is_file():
        raise CompileError(f"Pinocchio's CMake targets are not at {targets}")
    text = targets.read_text()
    found = []
    for target in ("pinocchio_headers", "pinocchio_default"):
        block = re.search(rf"set_target_properties\(pinocchio::{target} PROPERTIES(.*?)\n\)", text, re.S)
        match = block and re.search(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', block.group(1))
        if match:
            found += [d for d in match.group(1).split(";") if d and "$<" not in d]
    if not found:
        raise CompileError(f"no compile definitions for pinocchio's targets in {targets}")
    return list(dict.fromkeys(found))


def _command(output: Path) -> list[str]:
    prefix = _prefix()
    include = prefix / "include"
    compiler = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        raise CompileError("no C++ compiler (g++ or c++ on PATH, or CXX)")
    python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    return [compiler, "-O2", "-std=c++17", "-shared", "-fPIC", "-w",
            *(f"-D{d}" for d in _exported_definitions(prefix)), f"-I{include}", f"-I{include / 'eigen3'}",
            f"-I{sysconfig.get_paths()['include']}", str(SOURCE), "-o", str(output), f"-L{prefix / 'lib'}",
            "-lpinocchio_default", f"-l{python}", f"-Wl,-rpath,{prefix / 'lib'}"]


def library_path() -> Path:
    """Where the library for this installation is (or will be) kept."""
    import pinocchio

    key = hashlib.sha256()
    for part in (SOURCE.read_bytes(), repr(_command(Path("out"))).encode(), pinocchio.__version__.encode(),
                 sys.version.encode()):
        key.update(part)
    return cache_dir() / "native" / f"pinocchio_terms-{key.hexdigest()[:16]}.so"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def library_ok() -> bool:
    """Whether the library is built and whole (its checksum as when it was built)."""
    path = library_path()
    stamp = path.with_suffix(".sha256")
    return path.is_file() and stamp.is_file() and stamp.read_text().strip() == _digest(path)


def build(log=print) -> Path:
    """Build the library if it is not there (or its checksum is wrong); its path."""
    target = library_path()
    stamp = target.with_suffix(".sha256")
    if library_ok():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    log(f"building the C library through which compiled code calls Pinocchio (once, about 20 s on an idle machine): {target}")
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        output = Path(tmp) / target.name
        done = subprocess.run(_command(output), capture_output=True, text=True)
        if done.returncode != 0:
            tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-8:])
            raise CompileError(f"the C++ compiler failed on {SOURCE.name}:\n{tail}")
        (Path(tmp) / "stamp").write_text(_digest(output))
        os.replace(output, target)
        os.replace(Path(tmp) / "stamp", stamp)
    return target


@functools.lru_cache(maxsize=None)
def load() -> ctypes.CDLL:
    """The built library, loaded for ctypes and for numba's compiled code (checked first)."""
    path = library_path()
    if not library_ok():
        raise CompileError(f"the native library {path} is missing or damaged; `rled-redundant compile` rebuilds it")
    lib = ctypes.CDLL(str(path))
    lib.rled_interface_version.restype = ctypes.c_long
    if lib.rled_interface_version() != INTERFACE_VERSION:
        raise CompileError(f"{path} has interface {lib.rled_interface_version()}, expected {INTERFACE_VERSION}")
    lib.rled_robot_new.restype = ctypes.c_void_p
    lib.rled_robot_new.argtypes = [ctypes.py_object, ctypes.c_long, ctypes.c_long]
    lib.rled_robot_delete.argtypes = [ctypes.c_void_p]
    import llvmlite.binding

    llvmlite.binding.load_library_permanently(str(path))  # numba's code finds the symbols
    return lib


_handles: dict[int, tuple[object, int]] = {}


def handle(robot) -> int:
    """The library's copy of a :class:`~rled_redundant.model.RobotModel` (made once per model)."""
    entry = _handles.get(id(robot))
    if entry is not None and entry[0] is robot:
        return entry[1]
    lib = load()
    address = lib.rled_robot_new(robot.model, int(robot.tip_id), int(robot._has_gravity))
    if not address:
        raise CompileError("this pinocchio's Model is not the C++ type the native library was built against")
    import weakref

    weakref.finalize(robot, lib.rled_robot_delete, ctypes.c_void_p(address))
    _handles[id(robot)] = (robot, int(address))
    return int(address)


def register() -> None:
    """Give numba the compiled forms of the model's providers (once per process)."""
    if getattr(register, "done", False):
        return
    from numba import types
    from numba.extending import overload

    from .. import model

    load()
    address = types.intp
    terms = types.ExternalFunction("rled_known_terms", types.void(*([address] * 11)))
    aba = types.ExternalFunction("rled_forward_dynamics", types.void(*([address] * 5)))
    KnownTerms = model.KnownTerms

    @overload(model.known_terms)
    def _known_terms(robot, q, v):
        def impl(robot, q, v):
            n = q.size
            q, v = np.ascontiguousarray(q), np.ascontiguousarray(v)
            M, C, G, J6, J6_dot = np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty((6, n)), np.empty((6, n))
            p, R, Jw = np.empty(3), np.empty((3, 3)), np.empty((6, n))
            terms(robot, q.ctypes.data, v.ctypes.data, M.ctypes.data, C.ctypes.data, G.ctypes.data, J6.ctypes.data,
                  J6_dot.ctypes.data, p.ctypes.data, R.ctypes.data, Jw.ctypes.data)
            return KnownTerms(M=M, C=C, G=G, J6=J6, J6_dot=J6_dot, p=p, R=R, Jw=Jw)
        return impl

    @overload(model.forward_dynamics)
    def _forward_dynamics(robot, q, v, tau):
        def impl(robot, q, v, tau):
            q, v, tau = np.ascontiguousarray(q), np.ascontiguousarray(v), np.ascontiguousarray(tau)
            qdd = np.empty(q.size)
            aba(robot, q.ctypes.data, v.ctypes.data, tau.ctypes.data, qdd.ctypes.data)
            return qdd
        return impl

    register.done = True
