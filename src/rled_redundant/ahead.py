"""Laws compiled ahead of time: runs that start without numba's compiler.

Loading the compiled laws from numba's cache costs about 0.8 s in every new process, whatever
the horizon: numba sets up its compiler (its typing and lowering registries, about 0.3 s,
which import SciPy, 0.16 s) and links each cached library (about 0.3 s for the eight a paper
run calls). A 20 s paper run simulates in 0.6 to 1.1 s (by machine), so a single
``rled-redundant run`` spends about half of its time there.

:func:`compile_ahead` takes that away. It runs a few steps of each scenario given, collects
the laws Python called and the argument types of each call, and compiles those entry points
with numba's ahead-of-time compiler (:mod:`numba.pycc`) into one Python extension module:
the same functions, from the same source, through the same LLVM, with no fast-math, so they
compute bit for bit what the JIT's code does (``tests/test_ahead.py``); only the reference
counts of its arrays are plain increments rather than numba's atomic ones, a sixth of a step
(:func:`_plain_reference_counts`: every call into the module holds the GIL). :func:`activate`,
called when the package is imported, puts each entry point into its law's dispatcher (what
numba's ``Dispatcher.add_overload`` does with code it compiled): a call with those argument
types then runs the extension's code, and numba's compiler is never started. A call with
other types compiles, or loads from the cache, as before.

The module is kept in ``ahead/`` of :mod:`rled_redundant.native`'s cache directory (or
``RLED_REDUNDANT_AHEAD_DIR``), under a key that covers the laws' sources, numba, Python, the
CPU and the native library's interface. A change of any of them leaves it unused until
``rled-redundant compile`` runs again. ``RLED_REDUNDANT_AHEAD=0`` turns it off. The entry
points call Pinocchio through the native library, so nothing is installed without it.

``numba.pycc`` is pending deprecation in numba (since 0.57). With a numba that no longer has
it, :func:`compile_ahead` says so, and runs use the JIT's code as they do without a module.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import importlib
import importlib.util
import os
import pickle
import sys
import tempfile
import time
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .exceptions import RledError

__all__ = ["AheadWarning", "Entry", "activate", "compile_ahead", "directory", "installed", "module_path",
           "manifest_path"]

FORMAT = 2  # of the manifest and the build (2: plain reference counts); part of the key
WARM_UP_STEPS = 3  # steps of each scenario compile_ahead runs to see the laws' calls


class AheadWarning(RuntimeWarning):
    """The ahead-of-time module could not be loaded; runs use the JIT's code."""


@dataclass(frozen=True)
class Entry:
    """One entry point of the module: law ``name`` of ``module`` for argument types ``args``
    (numba types), exported as ``export``."""

    module: str
    name: str
    export: str
    args: tuple


_installed: list[Entry] = []  # what activate() installed; holds the types whose codes the dispatchers use


def directory() -> Path:
    """Where the modules are kept: ``RLED_REDUNDANT_AHEAD_DIR``, else ``ahead/`` in the cache
    directory of :mod:`rled_redundant.native`."""
    root = os.environ.get("RLED_REDUNDANT_AHEAD_DIR")
    if root:
        return Path(root)
    from . import native

    return native.cache_dir() / "ahead"


@functools.lru_cache(maxsize=None)
def _key() -> str:
    import hashlib

    import llvmlite
    import llvmlite.binding as llvm
    import numba

    from . import native
    from ._numba import sources_digest

    digest = hashlib.sha256()
    for part in (sources_digest(), numba.__version__, llvmlite.__version__, sys.version, llvm.get_host_cpu_name(),
                 llvm.get_host_cpu_features().flatten(), str(native.INTERFACE_VERSION), str(FORMAT)):
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()[:16]


def _module_name() -> str:
    return f"rled_ahead_{_key()}"


def module_path(folder: Path | None = None) -> Path:
    """The extension module for the current sources (it may not exist)."""
    import sysconfig

    return Path(folder or directory()) / f"{_module_name()}{sysconfig.get_config_var('EXT_SUFFIX')}"


def manifest_path(folder: Path | None = None) -> Path:
    """The module's list of entry points (pickled :class:`Entry` objects), next to it."""
    return Path(folder or directory()) / f"{_module_name()}.manifest"


def installed() -> tuple[Entry, ...]:
    """The entry points :func:`activate` installed in this process."""
    return tuple(_installed)


def _off() -> bool:
    from .native import switched_off

    return switched_off("RLED_REDUNDANT_AHEAD") or switched_off("RLED_REDUNDANT_NATIVE")


def activate(folder: Path | None = None) -> int:
    """Install the entry points of the module compiled for the current sources, if there is
    one, in their laws' dispatchers; the number installed (0: none, stale, or turned off).
    A module that cannot be loaded is reported (:class:`AheadWarning`), never raised."""
    if _off() or _installed:
        return len(_installed)
    module = None
    try:
        module, manifest = module_path(folder), manifest_path(folder)
        if not manifest.is_file() or not module.is_file():
            return 0
        entries = pickle.loads(manifest.read_bytes())
        from . import native

        ctypes.CDLL(str(native.library()._name), mode=ctypes.RTLD_GLOBAL)  # the module's Pinocchio calls
        spec = importlib.util.spec_from_file_location(_module_name(), module)
        extension = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(extension)
        targets = []
        for entry in entries:
            law = getattr(importlib.import_module(entry.module), entry.name, None)
            if getattr(law, "py_func", None) is None or not hasattr(law, "_insert"):
                raise RuntimeError(f"{entry.module}.{entry.name} is not a compiled law of this installation")
            targets.append((law, getattr(extension, entry.export)))
    except Exception as exc:  # noqa: BLE001 — any failure means: use the JIT's code
        warnings.warn(f"rled_redundant: the ahead-of-time module {module} could not be loaded ({exc}); runs use "
                      f"numba's JIT (same results, 0.8 s more per process). Run `rled-redundant compile` again, "
                      f"or set RLED_REDUNDANT_AHEAD=0.", AheadWarning, stacklevel=2)
        return 0
    for (law, function), entry in zip(targets, entries):
        law._insert([t._code for t in entry.args], function, False)  # as Dispatcher.add_overload does
    _installed.extend(entries)
    return len(_installed)


def _exportable(t) -> bool:
    """Whether numba's ahead-of-time wrapper can take or return a value of numba type ``t``."""
    from numba.core import types

    if isinstance(t, (types.Literal, types.Omitted)):
        return False
    if isinstance(t, types.BaseTuple):
        return all(_exportable(x) for x in t)
    return isinstance(t, (types.Array, types.Integer, types.Float, types.Boolean, types.NoneType))


def _package_laws() -> list:
    """The dispatchers of the package's compiled laws (in the modules imported so far)."""
    from numba.core.registry import CPUDispatcher

    found = []
    for name, module in list(sys.modules.items()):
        if name == "rled_redundant" or name.startswith("rled_redundant."):
            found.extend(value for value in list(vars(module).values())
                         if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name)
    return found


@contextlib.contextmanager
def _plain_reference_counts():
    """numba's reference counting with plain, not atomic, increments and decrements in the
    module built while the block runs.

    numba counts the references to every array it allocates (``NRT_incref``/``NRT_decref``,
    defined in each library it builds from ``nrtdynmod._define_atomic_inc_dec``), with atomic
    read-modify-writes so that code compiled ``nogil`` may share arrays across threads. None
    of the package's laws is ``nogil``: every call into the module holds the GIL, so no two
    of its counts ever change at once, and the atomic instruction (a locked add, 20 to 40
    cycles) buys nothing. A paper step makes about 3 500 of these calls (uprobes on the
    module's functions: 1 540 increments, 1 940 decrements for 340 arrays allocated); plain
    ones take a sixth off the step (benchmarks/bench_step.py). (An array a law returned and
    that other code, compiled ``nogil`` and running in another thread, holds at the same time
    as a law runs could lose a count; nothing in the package does that.) The arithmetic of the laws
    is untouched (the module is still bit for bit the JIT, tests/test_ahead.py), and so is
    the JIT's own runtime, which numba built before the block (its ``rtsys``).

    numba has a switch for this (``nrtdynmod._disable_atomicity``), but it returns the count
    before the change, so that ``NRT_decref`` never sees zero and never frees
    (tests/test_ahead.py checks that the module does). Without the helper (another numba),
    the module keeps the atomic counts."""
    from numba.core.registry import cpu_target
    from numba.core.runtime import nrt, nrtdynmod

    original = getattr(nrtdynmod, "_define_atomic_inc_dec", None)
    word = getattr(nrtdynmod, "_word_type", None)
    if original is None or word is None:
        yield
        return
    from llvmlite import ir

    def define_plain_inc_dec(module, op, ordering):  # the helper's contract: returns the new count
        function = ir.Function(module, ir.FunctionType(word, [word.as_pointer()]), name=f"nrt_atomic_{op}")
        builder = ir.IRBuilder(function.append_basic_block())
        [pointer] = function.args
        count = getattr(builder, op)(builder.load(pointer), ir.Constant(word, 1))
        builder.store(count, pointer)
        builder.ret(count)
        return function

    nrt.rtsys.initialize(cpu_target.target_context)  # the JIT's runtime, with numba's atomic counts
    nrtdynmod._define_atomic_inc_dec = define_plain_inc_dec
    try:
        yield
    finally:
        nrtdynmod._define_atomic_inc_dec = original


@contextlib.contextmanager
def _python_calls():
    """The (law, argument types) Python compiles the package's laws for while the block runs.

    numba's dispatcher calls its ``_compile_for_args`` when a call from Python has argument
    types it has no code for; a call from compiled code compiles through typing instead. A
    wrapper on that method (for the block only) sees exactly the calls an extension module
    must serve, and not the laws they call."""
    from numba.core.registry import CPUDispatcher

    calls = []
    compile_for_args = CPUDispatcher._compile_for_args

    def record(self, *args, **kws):
        before = set(self.overloads)
        try:
            return compile_for_args(self, *args, **kws)
        finally:
            if self.py_func.__module__.partition(".")[0] == __package__:
                calls.extend((self, sig) for sig in self.overloads if sig not in before)

    assert "_compile_for_args" not in vars(CPUDispatcher)  # inherited: deleting the wrapper restores it
    CPUDispatcher._compile_for_args = record
    try:
        yield calls
    finally:
        del CPUDispatcher._compile_for_args


def compile_ahead(scenarios: Iterable, folder: Path | None = None, *, log=None) -> Path:
    """Compile the entry points ``scenarios`` call (Scenario objects) into the module for the
    current sources (with those :func:`activate` installed, so a module only grows); its path.

    Each scenario runs :data:`WARM_UP_STEPS` steps with the JIT's code (compiling the laws if
    numba's cache does not have them yet, a few minutes once), then numba.pycc compiles the
    entry points (30 s for one scenario and controller, a minute for the paper's nine runs) and
    the module replaces the old one. ``log`` gets progress lines."""
    from . import metrics, native
    from .scenario import run

    say = log or (lambda line: None)
    if not native.available():
        raise RledError(f"Compiling ahead needs the native step library, which is not available "
                        f"({native.reason()}); runs use the JIT's code.")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numba.pycc's pending deprecation, said in the module docstring
            from numba.pycc import CC
    except ImportError as exc:
        raise RledError(f"This numba has no ahead-of-time compiler (numba.pycc: {exc}); runs use the JIT's "
                        f"code. To compile ahead, install a numba that still has numba.pycc (0.68 does).") from None
    module = module_path(folder)
    try:  # before the warm-up: a folder that cannot take the module fails at once
        module.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RledError(f"Cannot write the ahead-of-time module to {module.parent} ({exc}); set "
                        f"RLED_REDUNDANT_AHEAD_DIR to a writable folder.") from None
    started = time.perf_counter()
    # the entry points: those of the old module, the signatures the laws already have (this
    # process may have run before; some may be calls from compiled code: harmless), and the
    # calls Python makes in the warm-up
    known = [(e.module, e.name, e.args) for e in _installed]
    known += [(law.py_func.__module__, law.__name__, args) for law in _package_laws() for args in law.overloads]
    with _python_calls() as calls:
        for scenario in scenarios:
            dt = scenario.simulation.dt
            kind = scenario.controller.kind
            plant = f", {scenario.controller.baseline_plant} plant" if kind == "baseline" else ""
            say(f"running {WARM_UP_STEPS} steps of {scenario.name} ({kind}{plant})")
            metrics.summary(run(scenario.replace(**{"simulation.horizon": WARM_UP_STEPS * dt})))
    known += [(law.py_func.__module__, law.__name__, args) for law, args in calls]
    entries, exports = {}, []
    for mod, law_name, args in known:
        law = getattr(importlib.import_module(mod), law_name)
        if args not in law.overloads:
            law.compile(args)  # an entry point of the old module (which served the calls): from numba's cache
        sig = law.overloads[args].signature
        if all(_exportable(t) for t in (*sig.args, sig.return_type)):
            entries[(mod, law_name, args)] = law
    cc = CC(_module_name(), source_module=sys.modules[__name__])
    cc.target_cpu = "host"  # the key covers the CPU
    for i, ((mod, law_name, args), law) in enumerate(entries.items()):
        export = f"e{i}_{law_name}"
        cc.export(export, law.overloads[args].signature)(law.py_func)
        exports.append(Entry(mod, law_name, export, args))
    say(f"compiling {len(exports)} entry points of {len({(e.module, e.name) for e in exports})} laws "
        f"with numba.pycc")
    with tempfile.TemporaryDirectory(dir=module.parent) as tmp:
        cc.output_dir = tmp
        try:
            with warnings.catch_warnings(), _plain_reference_counts():
                warnings.simplefilter("ignore")
                cc.compile()
        except Exception as exc:  # noqa: BLE001 — numba's compile, then the C compiler and the linker
            raise RledError(f"numba.pycc could not build the module ({type(exc).__name__}: {exc}); runs use the "
                            f"JIT's code. It needs a C compiler and Python's headers, as the native library "
                            f"does.") from exc
        built = Path(tmp) / module.name
        manifest = Path(tmp) / "manifest"
        manifest.write_bytes(pickle.dumps(exports))
        os.replace(built, module)  # the module first: an old manifest names a subset of its entry points
        os.replace(manifest, manifest_path(folder))
    say(f"wrote {module} ({len(exports)} entry points) in {time.perf_counter() - started:.0f} s")
    return module
