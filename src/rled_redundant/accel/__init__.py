"""The compiled path: the engine's module for a configuration, compiled by numba.

A seam under the laws, not in them. The module :func:`~rled_redundant.engine.compose.compose`
writes — the engine's loop and its glue — is compiled with numba as it is, with every law it
reaches (the same plain functions the interpreted path runs, found by
:func:`~rled_redundant.engine.compose.reachable_functions`) and Pinocchio's algorithms called
from compiled code through a small C library (:mod:`.native`). The laws never know.

The compiled form of a configuration lives in the cache folder (``RLED_REDUNDANT_CACHE``),
under a key that covers the module's text, the source of every law it reaches, numba,
Python, the processor and the C library: a change of any law is a new key. It is made by
:func:`compile` (``rled-redundant compile``, or the compile queue's one background worker
(:mod:`.queue`) when a run finds it missing: :func:`prepare_in_background`), checked against its
checksums before use, and never made by a run that does not ask for it: :func:`load` returns
None when it is not ready, and the run goes on interpreted. ``RLED_REDUNDANT_COMPILE=0`` turns
the compiled path off.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import json
import os
import shutil
import sys
import time
import types
from pathlib import Path

from ..cache import cache_dir, write_whole
from ..engine.options import SimulationOptions, allocate
from ..exceptions import CompileError
from . import native, queue

__all__ = ["available", "status", "status_report", "load", "compile", "prepare_in_background", "folder", "key"]

FORM_FORMAT = 3  # of the compiled form's folder (2: the C library's interface 3, the queue; 3: the laws' small linear algebra as loops)
_TAIL = '''

# ---- compiled by numba (rled_redundant.accel): the loop, its glue and every law it reaches
from rled_redundant.accel import _prepare_numba as _prepare

_prepare(globals())
'''


def available() -> tuple[bool, str]:
    """Whether the compiled path can be used here, and why not."""
    if os.environ.get("RLED_REDUNDANT_COMPILE", "1").strip().lower() in ("0", "no", "off", "false"):
        return False, "turned off by RLED_REDUNDANT_COMPILE=0"
    if importlib.util.find_spec("numba") is None:
        return False, "numba is not installed (pip install numba)"
    return True, ""


_keys: dict[int, tuple[object, str]] = {}


def key(comp) -> str:
    """The compiled form's key: the composition's sources and the tools that compile them (made
    once per composition and process, without importing numba: a run asks for it several times
    before its first step)."""
    entry = _keys.get(id(comp))
    if entry is not None and entry[0] is comp:
        return entry[1]
    import platform
    from importlib.metadata import version

    from ..engine.compose import reachable_functions

    digest = hashlib.sha256()
    for part in (comp.key(), version("numba"), version("llvmlite"), sys.version, platform.machine(),
                 _processor(), str(native.library_path()), str(FORM_FORMAT)):
        digest.update(part.encode() + b"\0")
    # every file the laws' compiled code depends on (the laws' cache folder's, :func:`_law_files`: a
    # module a law imports — schema.py, … — as much as the law's own; small.py, how they are compiled):
    # without them a form stayed "ready" over an edit of such a module, and numba compiled its laws
    # again in the run that loaded it (minutes at its first step)
    for path in _law_files([fn for fn in reachable_functions(comp.bindings.values()) if fn not in _providers()]):
        digest.update(path.encode() + Path(path).read_bytes())
    _keys[id(comp)] = (comp, digest.hexdigest()[:20])
    return _keys[id(comp)][1]


def _processor() -> str:
    """The processor, as a key (its model and flags; numba builds for the host's), read without LLVM."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return _cpu()
    lines = [line for line in text.splitlines() if line.startswith(("model name", "flags"))]
    return hashlib.sha256("\n".join(sorted(set(lines))).encode()).hexdigest()[:16]


def _cpu() -> str:
    import llvmlite.binding

    return llvmlite.binding.get_host_cpu_name()  # what numba's code is built for (e.g. znver3)


def _laws_cache(laws) -> Path:
    """Where numba keeps the compiled code of ``laws``: one folder per digest of the files they
    come from (:func:`~rled_redundant.engine.compose.law_sources`: where each law, and every
    module, class and constant it names, is defined, and the package's modules those import) and
    of the compiled forms this package gives numba (:mod:`.native`, :mod:`.views`, :mod:`.small`). numba checks
    only a law's own file, so a change of any of them is a new folder; the commands around the
    laws, which no law module imports, are not in it."""
    import numba

    digest = hashlib.sha256(numba.__version__.encode() + sys.version.encode() + _cpu().encode())
    for path in _law_files([fn for fn in laws if fn not in _providers()]):
        digest.update(str(path).encode() + Path(path).read_bytes())
    return cache_dir() / "laws" / digest.hexdigest()[:16]


_SOURCES_KEPT = 64  # entries of the laws' files kept on disk (laws/sources.json)


def _law_files(laws) -> list[str]:
    """The files the compiled code of ``laws`` depends on, sorted: their
    :func:`~rled_redundant.engine.compose.law_sources` (a parse of every module they reach, about
    0.2 s) and the compiled forms this package gives numba (:mod:`.native`, :mod:`.views`,
    :mod:`.small`). Kept in the cache (``laws/sources.json``) under the laws' names with each
    file's size and time: taken from there while none of those files has changed (what the laws
    reach can only change with one of them), else found again."""
    from ..engine.compose import law_sources

    name = hashlib.sha256("\n".join(sorted(f"{fn.__module__}.{fn.__qualname__}:{inspect.getsourcefile(fn)}"
                                             for fn in laws)).encode()).hexdigest()[:16]
    where = cache_dir() / "laws" / "sources.json"
    try:
        kept = json.loads(where.read_text())
    except (OSError, ValueError):
        kept = {}
    entry = kept.get(name) if isinstance(kept, dict) else None
    if isinstance(entry, dict) and entry and all(_stamp(path) == stamp for path, stamp in entry.items()):
        return sorted(entry)
    here = Path(__file__).parent  # (the files of views and small, not the modules: they import numba)
    files = sorted({*law_sources(laws), native.__file__, str(here / "views.py"), str(here / "small.py")})
    kept = {k: v for k, v in list(kept.items())[-(_SOURCES_KEPT - 1):] if k != name} if isinstance(kept, dict) else {}
    kept[name] = {path: _stamp(path) for path in files}
    try:
        where.parent.mkdir(parents=True, exist_ok=True)
        write_whole(where, json.dumps(kept))
    except OSError:  # a cache that cannot be written: found again next time
        pass
    return files


def _stamp(path: str) -> list[int] | None:
    """A file's size and modification time [ns], or None when it is not there."""
    try:
        found = os.stat(path)
    except OSError:
        return None
    return [found.st_size, found.st_mtime_ns]


def _providers() -> set:
    """The functions whose compiled forms this package gives numba (:mod:`.native`, :mod:`.views`)."""
    from .. import model
    from ..engine.borrow import borrow

    return {model.known_terms, model.forward_dynamics, borrow}


def folder(comp) -> Path:
    return cache_dir() / "compiled" / key(comp)


def status(comp) -> str:
    """"ready", "missing", "preparing" (the queue's worker is compiling it), "queued" (asked for,
    waiting for the worker) or "failed: <why>"."""
    if not available()[0]:
        return "missing"
    where = folder(comp)
    return _state(where)


def status_report(named) -> list[str]:
    """The lines of ``rled-redundant compile --status`` for ``named``, ``(name, composition)`` pairs:
    the compile queue's worker, what it compiles and what is queued (:func:`.queue.listing`), and
    each form's :func:`status`."""
    return queue.listing([(name, status(comp), folder(comp)) for name, comp in named])


def _state(where: Path) -> str:
    if (where / "ready.json").is_file():
        # a missing or damaged C library is a form to make again (compile() rebuilds it first)
        return "ready" if native.library_ok() else "missing"
    failed = where / "failed.txt"
    if failed.is_file():
        return f"failed: {failed.read_text().strip()}"
    now = queue.current()
    if now is not None and now["key"] == where.name:
        return "preparing"
    if (queue.folder() / f"{where.name}.json").is_file():
        return "queued" if queue.worker_pid() is not None else "missing"
    return "missing"


def _checksums(where: Path) -> dict[str, str]:
    """The digest of every file of the form — not its markers and log, nor the bytecode Python
    writes beside engine.py when it imports it (``__pycache__``, unless PYTHONDONTWRITEBYTECODE):
    counted, that file made every form "damaged" at its second load, removed and made again."""
    skip = {"ready.json", "lock", "prepare.log", "failed.txt"}
    return {str(p.relative_to(where)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(where.rglob("*"))
            if p.is_file() and p.name not in skip and "__pycache__" not in p.relative_to(where).parts}


def _module_text(comp) -> str:
    lines = ["# The engine's module for one configuration, generated by rled_redundant.engine.compose and",
             "# compiled by rled_redundant.accel; do not edit (a new key is a new folder).", comp.source,
             "\n# ---- the bindings of this configuration", "from rled_redundant.userlaws import load_file as _load_file"]
    for name, obj in comp.bindings.items():
        module = sys.modules.get(obj.__module__)
        if "." in obj.__qualname__ or "<" in obj.__qualname__:
            raise CompileError(f"{obj.__qualname__} (bound as {name}) is not defined at the top level of a module, "
                               "so a compiler cannot find it; define it at the top level of a .py file.")
        if obj.__module__ == "__main__" or obj.__module__.startswith("rled_user_"):
            path = None if module is None else module.__dict__.get("__file__")
            if path is None:
                raise CompileError(f"{obj.__qualname__} is defined in an interactive session; put it in a .py file "
                                   "to have it compiled.")
            lines.append(f"{name} = _load_file({path!r}).{obj.__qualname__}")
        else:
            lines.append(f"from {obj.__module__} import {obj.__qualname__} as {name}")
    return "\n".join(lines) + _TAIL


_registered: set = set()


def _prepare_numba(namespace: dict) -> None:
    """(Called by a compiled module.) Register every law it reaches with numba, the providers'
    compiled forms, and compile its ``run`` with numba's cache."""
    from numba import njit
    from numba.core import config
    from numba.extending import overload

    from ..engine.compose import reachable_functions
    from . import small, views

    native.register()
    views.register()
    small.register()
    providers = _providers()
    module = namespace["__name__"]
    roots = [v for v in namespace.values() if isinstance(v, types.FunctionType) and v.__module__ == module]
    roots += [namespace[name] for name in ("plant_measure", "sensor_law", "plant_law", "reference_law", "task_law",
                                           "subtask_law", "controller_law")]
    laws = reachable_functions(roots)
    generated = Path(namespace["__file__"]).resolve()
    laws_elsewhere = [fn for fn in laws if Path(inspect.getsourcefile(fn) or generated).resolve() != generated]
    config.CACHE_DIR = str(_laws_cache(laws_elsewhere))  # shared by configurations that reach the same files
    for fn in laws:
        if fn in providers or fn is namespace["run"] or fn in _registered:
            continue
        # compiled once per signature, kept in the laws' cache, from its source with its small
        # linear algebra as loops (:mod:`.small`)
        overload(fn, jit_options={"cache": True}, strict=False)(_implementation(fn))
        if fn.__module__ != module:
            _registered.add(fn)  # (a law shared by configurations is registered once per process)
    namespace["run"] = njit(cache=True)(namespace["run"])


def _implementation(law):
    """numba's overload of a law: its implementation, whatever the argument types, is the law from its
    own source with its small linear algebra as loops (:func:`.small.rewrite`), made when numba first
    types a call of it — never when the compiled code comes from the cache (a run's start-up: about
    5 ms a law, 23 laws for the paper's case)."""
    made = []

    def implementation(*args, **kwargs):
        if not made:
            from . import small

            made.append(small.rewrite(law))
        return made[0]
    return implementation


def load(comp, required: bool = False):
    """``(module, handle)`` of the compiled form when it is ready — ``handle(robot)`` the C
    library's copy of a RobotModel — else None (``required``: a :class:`CompileError` saying
    how to make it). A damaged form is removed, said once, and left to be made again."""
    ok, why = available()
    state = status(comp) if ok else why
    if state != "ready":
        if required:
            raise CompileError(f"The compiled form of this configuration is not ready ({state}); run "
                               "`rled-redundant compile SCENARIO` (or engine='auto' to run interpreted meanwhile).")
        return None
    where = folder(comp)
    marker = json.loads((where / "ready.json").read_text())
    if marker.get("files") != _checksums(where):
        shutil.rmtree(where, ignore_errors=True)
        _say(f"the compiled form in {where} was damaged (its checksums differ); it was removed and will be made "
             "again. This run is interpreted.")
        if required:
            raise CompileError(f"the compiled form in {where} was damaged and has been removed; compile it again.")
        return None
    try:
        return _import(where), native.handle
    except Exception as exc:  # noqa: BLE001 — a form that cannot be loaded: run interpreted
        if required:
            raise CompileError(f"the compiled form in {where} cannot be loaded ({type(exc).__name__}: {exc}).") from exc
        _say(f"the compiled form in {where} cannot be loaded ({type(exc).__name__}: {exc}); this run is interpreted.")
        return None


def _import(where: Path):
    from ..userlaws import import_file

    return import_file(f"rled_engine_{where.name}", where / "engine.py")


def compile(comp, options=None, log=None) -> Path:
    """Make the compiled form of ``comp`` in this process (the C library too, if needed): write
    its module, compile its loop by running one step, and mark it ready with its checksums."""
    ok, why = available()
    if not ok:
        raise CompileError(f"the compiled path is not available: {why}")
    say = log or (lambda line: None)
    started = time.perf_counter()
    native.build(log=say)
    where = folder(comp)
    if (where / "ready.json").is_file():
        return where
    where.mkdir(parents=True, exist_ok=True)
    (where / "failed.txt").unlink(missing_ok=True)
    text = _module_text(comp)
    engine = where / "engine.py"
    if not engine.is_file() or engine.read_text() != text:
        write_whole(engine, text)
    say(f"compiling the laws of {comp.system.controller.name} on {comp.system.plant.name} "
        f"({comp.system.subtask.name} subtask) with numba")
    try:
        from ..engine.compose import interpreted

        _run_once(comp, interpreted(comp), comp.system.known, comp.system.plant.values.robot)  # a law's error, early
        _run_once(comp, _import(where), native.handle(comp.system.known), native.handle(comp.system.plant.values.robot))
    except Exception as exc:
        (where / "failed.txt").write_text(f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        raise CompileError(f"numba could not compile this configuration ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''}); it runs interpreted. A law must be "
                           "plain NumPy that numba supports (see docs/laws.md).") from exc
    marker = {"format": FORM_FORMAT, "files": _checksums(where), "compile_seconds": round(time.perf_counter() - started, 1),
              "made": time.strftime("%Y-%m-%d %H:%M:%S")}
    write_whole(where / "ready.json", json.dumps(marker, indent=1))
    say(f"compiled in {marker['compile_seconds']} s: {where}")
    return where


def _run_once(comp, module, known, robot) -> None:
    """One step of ``module``'s loop on real arrays (compiled: numba compiles it, and caches it)."""
    options = SimulationOptions(horizon=1e-3, dt=1e-3)
    s, work, logs, opts = allocate(comp, options)
    module.run(0, 1, s, work, logs, comp.params(known, robot, options), opts)


def prepare_in_background(spec: dict, comp) -> Path | None:
    """Queue the compiled form of the scenario ``spec`` (``{"scenario": tables, "source": file}``)
    for the compile queue's one background worker (:mod:`.queue`), started if none is at work,
    unless the form is not missing or the path is off; the folder it is made in (its log is
    ``prepare.log`` there)."""
    if not available()[0] or status(comp) != "missing":
        return None
    if os.environ.get("RLED_REDUNDANT_BACKGROUND", "1").strip().lower() in ("0", "no", "off", "false"):
        return None
    where = folder(comp)
    where.mkdir(parents=True, exist_ok=True)
    write_whole(where / "spec.json", json.dumps(spec))
    what = f"{comp.system.controller.name} on {comp.system.plant.name}, {comp.system.subtask.name} subtask"
    name = spec.get("scenario", {}).get("name")
    queue.request(where.name, spec, where, f"{name} ({what})" if name else what)
    queue.start_worker()
    return where


_said: set[str] = set()


def _say(message: str) -> None:
    if message not in _said:
        _said.add(message)
        print(f"rled_redundant: {message}", file=sys.stderr, flush=True)
