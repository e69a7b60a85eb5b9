"""A user's own laws, named in a scenario as ``"file.py:name"`` or ``"package.module:name"``.

A file is loaded as a module of its own (once per process), so that its functions have a
source file — which the compiled path needs to compile them — and can be found again by a
background process (:mod:`rled_redundant.accel`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

from .exceptions import ScenarioError

__all__ = ["load_object", "load_file", "is_user_kind", "values"]


def is_user_kind(kind) -> bool:
    return isinstance(kind, str) and ":" in kind


def import_file(name: str, path: str | Path):
    """The Python file ``path`` as module ``name``, imported once per process (a file that
    fails to import leaves no half-made module behind)."""
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return module


def load_file(path: str | Path):
    """The module of the Python file ``path`` (loaded once per process)."""
    path = Path(path).resolve()
    return import_file(f"rled_user_{path.stem}_{hashlib.sha256(str(path).encode()).hexdigest()[:8]}", path)


def load_object(spec: str, where: Path | None, key: str):
    """The object ``"file.py:name"`` (a file relative to ``where``) or ``"package.module:name"`` names."""
    target, _, name = spec.rpartition(":")
    try:
        if target.endswith(".py"):
            path = Path(target)
            if not path.is_absolute() and where is not None:
                path = where / path
            if not path.is_file():
                raise ScenarioError(f"{key} = '{spec}': the file {path} does not exist.")
            module = load_file(path)
        else:
            module = importlib.import_module(target)
    except ScenarioError:
        raise
    except Exception as exc:  # noqa: BLE001 — a user's module: say what failed
        raise ScenarioError(f"{key} = '{spec}': cannot import {target} ({type(exc).__name__}: {exc}).") from None
    if not hasattr(module, name):
        raise ScenarioError(f"{key} = '{spec}': {target} has no '{name}'.")
    return getattr(module, name)


def values(table: dict):
    """The parameters a user's law reads: a ``NamedTuple`` of the table's numbers (floats) and
    lists (arrays), of a class made once per set of names and kept in this module (so that
    numba's cache finds it by name)."""
    import typing

    import numpy as np

    names = tuple(table)
    type_name = "UserValues_" + hashlib.sha256(",".join(names).encode()).hexdigest()[:12]
    cls = globals().get(type_name)
    if cls is None:
        cls = typing.NamedTuple(type_name, [(n, typing.Any) for n in names])
        cls.__module__ = __name__
        globals()[type_name] = cls
    return cls(**{k: (float(v) if isinstance(v, (int, float)) else np.asarray(v, dtype=float)) for k, v in table.items()})
