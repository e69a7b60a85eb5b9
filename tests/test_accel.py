"""The compiled path: the same laws compiled by numba give the interpreted path's numbers to a
stated tolerance; a run never waits for a compiler it has not asked for; a damaged or stale
compiled form is never used; importing the package starts nothing.

The tests that compile (about a minute or two each, once per session) are marked slow.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from rled_redundant import accel, metrics
from rled_redundant.cli import main
from rled_redundant.engine import simulate
from rled_redundant.exceptions import CompileError
from rled_redundant.scenario import build, load_scenario, paper_scenario, run

HORIZON = 0.05
SEED = 11
ENGINE = "interpreted"
#: How far the two paths may differ: the same operations, but numba's and NumPy's kernels
#: (LAPACK, BLAS, libm) round differently, and the voltage loop amplifies a difference of the
#: desired current by L/τ_f ≈ 4500.
RTOL = 1e-7


def _user_laws(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "my_laws.py"
    path.write_text(textwrap.dedent(body))
    return path


SUBTASK = """
    import numpy as np

    def pull_to(q, v, known, p):
        \"\"\"g = −k (q − q*), ġ = −k q̇: every joint pulled towards q*.\"\"\"
        return -p.gain * (q - p.target), -p.gain * v
"""


def _user_scenario(tmp_path: Path, body: str = SUBTASK):
    _user_laws(tmp_path, body)
    path = tmp_path / "mine.toml"
    path.write_text('extends = "paper"\n[subtask]\nkind = "my_laws.py:pull_to"\ngain = 2.0\ntarget = [0.3, 0.9, 0.9]\n')
    return load_scenario(path)


def test_importing_the_package_starts_no_compiler_and_no_process():
    code = "import sys, rled_redundant, rled_redundant.scenario, rled_redundant.engine; print(sorted(m for m in ('numba', 'llvmlite') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_forms_key_and_status_import_no_compiler():
    """A run asks for its form's key and status before its first step, also when it then runs
    interpreted: neither imports numba nor llvmlite (a second or more of its start-up)."""
    code = ("import sys; from rled_redundant import accel; from rled_redundant.scenario import build, load_scenario; "
            "comp = build(load_scenario('paper')).composition; accel.key(comp); accel.status(comp); "
            "print(sorted(m for m in ('numba', 'llvmlite') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_run_with_no_compiled_form_goes_interpreted_at_once():
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.05}))
    assert accel.status(setup.composition) in ("missing", "ready")
    if accel.status(setup.composition) == "missing":
        assert accel.load(setup.composition) is None
        res = simulate(setup.system, setup.scenario.simulation, engine="auto")
        assert res.config["engine"] == "interpreted" and res.completed
        with pytest.raises(CompileError, match="rled-redundant compile"):
            simulate(setup.system, setup.scenario.simulation, engine="compiled")


def test_the_compiled_path_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("RLED_REDUNDANT_COMPILE", "0")
    ok, why = accel.available()
    assert not ok and "RLED_REDUNDANT_COMPILE" in why
    setup = build(paper_scenario("g1"))
    assert accel.status(setup.composition) == "missing" and accel.load(setup.composition) is None


def test_the_key_follows_the_source_of_every_law_the_configuration_reaches(tmp_path):
    scenario = _user_scenario(tmp_path)
    key = accel.key(build(scenario).composition)
    assert key == accel.key(build(scenario).composition)  # stable
    law = tmp_path / "my_laws.py"
    law.write_text(law.read_text().replace("-p.gain * v", "-p.gain * v * 1.0"))
    from rled_redundant import userlaws

    for name in [m for m in sys.modules if m.startswith("rled_user_my_laws")]:
        del sys.modules[name]  # a new process would load the edited file
    assert accel.key(build(load_scenario(tmp_path / "mine.toml")).composition) != key
    assert userlaws  # (the module that loads user files)


def test_a_background_preparation_is_queued_once_for_the_one_worker_and_not_when_turned_off(monkeypatch):
    from rled_redundant.accel import queue

    setup = build(paper_scenario("g3", "baseline"))
    comp = setup.composition
    monkeypatch.setenv("RLED_REDUNDANT_BACKGROUND", "0")
    assert accel.prepare_in_background({"scenario": setup.scenario.to_dict()}, comp) is None
    monkeypatch.setenv("RLED_REDUNDANT_BACKGROUND", "1")
    started = []
    monkeypatch.setattr(queue, "start_worker", lambda: started.append(1))
    fd = queue._lock(queue.folder() / "worker.lock")  # a worker at work: this process holds its lock
    try:
        os.write(fd, f"{os.getpid()}\n".encode())
        where = accel.prepare_in_background({"scenario": setup.scenario.to_dict()}, comp)
        assert where == accel.folder(comp) and started == [1]
        assert accel.status(comp) == "queued"
        assert accel.prepare_in_background({"scenario": setup.scenario.to_dict()}, comp) is None  # once
        assert started == [1]
        assert queue.work(lambda request: None) == 0  # a second worker ends at once: the lock is held
        assert accel.status(comp) == "queued"
        lines = "\n".join(queue.listing([]))
        assert f"worker: at work (pid {os.getpid()})" in lines and "queued: 1" in lines and where.name in lines
    finally:
        os.close(fd)
    assert accel.status(comp) == "missing"  # its worker gone (the lock released): asked for again by the next run
    (queue.folder() / f"{where.name}.json").unlink()


def test_the_queue_compiles_one_request_at_a_time_the_newest_first(tmp_path):
    from rled_redundant.accel import queue

    for i, name in enumerate(["old", "middle", "new"]):
        queue.request(f"key-{name}", {}, tmp_path / name, name)
        path = queue.folder() / f"key-{name}.json"
        path.write_text(path.read_text().replace('"asked": ', f'"asked": {i}.0, "was": '))
    seen = []

    def compile_one(request):
        assert queue.worker_pid() == os.getpid() and queue.current()["key"] == request["key"]
        seen.append(request["name"])
        Path(request["folder"]).mkdir()
        (Path(request["folder"]) / "ready.json").write_text("{}")
        if request["name"] == "new":  # asked for while the worker is at it: taken next, before the older ones
            queue.request("key-newer", {}, tmp_path / "newer", "newer")

    assert queue.work(compile_one) == 0
    assert seen == ["new", "newer", "middle", "old"]
    assert queue.requests() == [] and queue.worker_pid() is None and queue.current() is None


def _edited(real, name: str):
    """``Path.read_bytes`` as if the file ``name`` had been edited (a comment appended)."""
    def read_bytes(self):
        data = real(self)
        return data + b"\n# edited" if self.name == name else data
    return read_bytes


# ---- the compiled path itself (compiles)


@pytest.fixture(scope="module")
def compiled_g1():
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.5}))
    accel.compile(setup.composition, setup.scenario.simulation)
    return setup


@pytest.mark.slow
def test_the_compiled_path_gives_the_interpreted_numbers(compiled_g1):
    setup = compiled_g1
    a = simulate(setup.system, setup.scenario.simulation, engine="interpreted")
    b = simulate(setup.system, setup.scenario.simulation, engine="compiled")
    assert (a.config["engine"], b.config["engine"]) == ("interpreted", "compiled")
    assert a.completed and b.completed
    np.testing.assert_allclose(metrics.l2_per_coordinate(b), metrics.l2_per_coordinate(a), rtol=RTOL)
    for name in ("q", "v", "I", "U", "e", "W_norm", "lyapunov"):
        scale = np.max(np.abs(a[name]))
        assert np.max(np.abs(b[name] - a[name])) <= RTOL * scale, f"{name} differs beyond {RTOL} of its scale"
    for name in ("I", "U", "e"):
        np.testing.assert_allclose(b.peaks[name], a.peaks[name], rtol=RTOL)
    assert accel.status(setup.composition) == "ready"


@pytest.mark.slow
def test_auto_takes_the_compiled_form_when_it_is_ready(compiled_g1):
    res = run(compiled_g1.scenario, engine="auto")
    assert res.config["engine"] == "compiled" and res.completed


@pytest.mark.slow
def test_a_damaged_compiled_form_is_removed_and_the_run_goes_interpreted(compiled_g1, capsys):
    comp = compiled_g1.composition
    where = accel.folder(comp)
    marker = json.loads((where / "ready.json").read_text())
    victim = where / next(iter(marker["files"]))
    victim.write_bytes(victim.read_bytes()[:-7] + b"garbage")
    fresh = build(compiled_g1.scenario).composition
    assert accel.load(fresh) is None
    assert "damaged" in capsys.readouterr().err
    assert accel.status(fresh) == "missing" and not where.exists()
    accel.compile(fresh, compiled_g1.scenario.simulation)  # made again (the laws' cache makes it quick)
    assert accel.status(fresh) == "ready"


@pytest.mark.slow
def test_a_users_numpy_subtask_gets_the_compiled_path(tmp_path):
    scenario = _user_scenario(tmp_path).replace(**{"simulation.horizon": 0.3})
    setup = build(scenario)
    accel.compile(setup.composition, scenario.simulation)
    a = simulate(setup.system, scenario.simulation, engine="interpreted")
    b = simulate(setup.system, scenario.simulation, engine="compiled")
    assert b.config["engine"] == "compiled" and b.completed
    np.testing.assert_allclose(b["g"], a["g"], rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(metrics.l2_per_coordinate(b), metrics.l2_per_coordinate(a), rtol=RTOL)


@pytest.mark.slow
def test_a_law_numba_cannot_compile_fails_once_and_runs_interpreted(tmp_path):
    body = """
        def pull_to(q, v, known, p):
            g = [float(x) for x in q]   # a Python list of floats: numba compiles it, but not what follows
            return {"g": g}["g"], v
    """
    scenario = _user_scenario(tmp_path, body).replace(**{"simulation.horizon": 0.01})
    setup = build(scenario)
    with pytest.raises(CompileError, match="could not compile"):
        accel.compile(setup.composition, scenario.simulation)
    assert accel.status(setup.composition).startswith("failed: ")


@pytest.mark.slow
def test_a_background_preparation_makes_the_next_run_compiled(tmp_path, monkeypatch):
    monkeypatch.setenv("RLED_REDUNDANT_BACKGROUND", "1")
    scenario = paper_scenario("g1", "baseline").replace(**{"simulation.horizon": 0.2})
    setup = build(scenario)
    where = accel.prepare_in_background({"scenario": scenario.to_dict(), "source": None}, setup.composition)
    assert where is not None and accel.status(setup.composition) in ("queued", "preparing", "ready")
    deadline = time.time() + 900
    while accel.status(setup.composition) in ("queued", "preparing") and time.time() < deadline:
        time.sleep(2)
    assert accel.status(setup.composition) == "ready", (where / "prepare.log").read_text()
    assert run(scenario, engine="auto").config["engine"] == "compiled"


def test_the_laws_cache_follows_the_laws_sources_not_the_commands(monkeypatch, tmp_path):
    """The files that key the laws' compiled code are derived from what the laws reach: an edit
    of a command's module (no law in it) keeps that code; an edit of a law's module, or of a user's law file,
    gives it a new folder."""
    pytest.importorskip("numba")
    from rled_redundant.engine.compose import law_sources, reachable_functions
    from rled_redundant.userlaws import load_file

    laws = [fn for fn in reachable_functions(build(paper_scenario("g1")).composition.bindings.values())
            if fn not in accel._providers()]  # (their compiled forms are the package's own)
    names = {Path(f).name for f in law_sources(laws)}
    assert {"adaptation.py", "model.py", "proposed.py", "task_space.py", "rbf.py", "plant.py"} <= names
    assert not names & {"cli.py", "scenario.py", "sweep.py", "compare.py", "simulate.py", "verdict.py"}
    before = accel._laws_cache(laws)
    real = Path.read_bytes
    edited = partial(_edited, real)

    for shell in ("parser.py", "batch.py", "schedule.py", "study.py", "wiring.py", "choice.py"):  # cli/, sweep/, …
        assert any(p.name == shell for p in Path(accel.__file__).parents[1].rglob("*.py")), shell
        monkeypatch.setattr(Path, "read_bytes", edited(shell))
        assert accel._laws_cache(laws) == before, shell
    monkeypatch.setattr(Path, "read_bytes", edited("adaptation.py"))
    assert accel._laws_cache(laws) != before
    monkeypatch.setattr(Path, "read_bytes", real)
    user = tmp_path / "my_laws.py"
    user.write_text("def g(q):\n    return q\n")
    assert accel._laws_cache([*laws, load_file(user).g]) != before


def test_the_key_follows_every_file_the_laws_compiled_code_depends_on(monkeypatch):
    """An edit of a module the laws import but that holds none of them (schema.py: the parts'
    declarations) is a new key, as it is a new laws' cache folder: the form it made is then missing,
    never "ready" over laws numba would compile again in the run that loads it (a run sat minutes
    in numba at its first step so). An edit of a command's module (no law reaches it) keeps the key."""
    from rled_redundant.engine.compose import reachable_functions

    comp = build(paper_scenario("g1")).composition
    own = {Path(f).name for f in comp.source_files()}
    assert "schema.py" not in own  # (no law in it: the composition's own key does not read it)
    before = accel.key(comp)
    real = Path.read_bytes
    edited = partial(_edited, real)

    for name, moves in (("schema.py", True), ("small.py", True), ("parser.py", False), ("wiring.py", False)):
        monkeypatch.setattr(Path, "read_bytes", edited(name))
        accel._keys.clear()
        assert (accel.key(comp) != before) is moves, name
        monkeypatch.setattr(Path, "read_bytes", real)
    accel._keys.clear()
    assert accel.key(comp) == before
    laws = [fn for fn in reachable_functions(comp.bindings.values()) if fn not in accel._providers()]
    assert accel._law_files(laws) == accel._law_files(laws)  # (the second from laws/sources.json)


def test_the_laws_files_kept_on_disk_are_found_again_when_one_changes(monkeypatch, tmp_path):
    """laws/sources.json holds what the laws reach under their names with each file's size and
    time; a file that changed (here: a user's law file that now imports a helper) is a new search."""
    from rled_redundant.userlaws import load_file

    monkeypatch.setenv("RLED_REDUNDANT_CACHE", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "helper_mod.py").write_text("def h(q):\n    return 2.0 * q\n")
    law = tmp_path / "my_law_mod.py"
    law.write_text("def g(q):\n    return q\n")
    first = accel._law_files([load_file(law).g])
    assert str(law.resolve()) in first and not any(p.endswith("helper_mod.py") for p in first)
    assert (tmp_path / "cache" / "laws" / "sources.json").is_file()
    law.write_text("from helper_mod import h\n\n\ndef g(q):\n    return h(q)\n")
    os.utime(law, ns=(time.time_ns(), time.time_ns() + 10**9))
    for name in [m for m in sys.modules if "my_law_mod" in m]:
        del sys.modules[name]
    assert any(p.endswith("helper_mod.py") for p in accel._law_files([load_file(law).g]))


def test_compile_remakes_a_damaged_c_library_even_when_the_forms_are_ready(monkeypatch, capsys):
    """Runs say "`rled-redundant compile` rebuilds it" of a damaged C library: the command must,
    though the configuration's form is marked ready (it used to print "ready" and stop)."""
    from rled_redundant import accel

    made = []
    monkeypatch.setattr(accel, "available", lambda: (True, ""))
    monkeypatch.setattr(accel, "status", lambda comp: "ready")
    monkeypatch.setattr(accel.native, "build", lambda log=print: made.append(log) or Path("lib.so"))
    assert main(["compile", "paper"]) == 0
    assert len(made) == 1 and "paper: ready" in capsys.readouterr().err


def test_a_ready_form_over_a_damaged_c_library_is_missing_so_a_run_goes_interpreted_and_remakes_it(tmp_path,
                                                                                                 monkeypatch):
    """A truncated C library under a form marked ready: the form's status is "missing" (the run
    goes interpreted and the background preparation, which rebuilds the library first, starts)
    instead of "ready" with a CompileError at every run."""
    from rled_redundant import accel

    monkeypatch.setenv("RLED_REDUNDANT_CACHE", str(tmp_path))
    monkeypatch.setattr(accel, "available", lambda: (True, ""))
    monkeypatch.setattr(accel, "key", lambda comp: "k")
    lib = accel.native.library_path()
    lib.parent.mkdir(parents=True)
    lib.write_bytes(b"\x7fELF whole")
    lib.with_suffix(".sha256").write_text(accel.native._digest(lib))
    (tmp_path / "compiled" / "k").mkdir(parents=True)
    (tmp_path / "compiled" / "k" / "ready.json").write_text("{}")
    assert accel.native.library_ok() and accel.status(None) == "ready"
    lib.write_bytes(b"\x7fELF trunc")  # a truncated copy: the checksum no longer matches
    assert not accel.native.library_ok() and accel.status(None) == "missing"
    lib.unlink()
    assert accel.status(None) == "missing"


def test_compile_status_says_the_worker_the_queue_and_each_form(capsys):
    pytest.importorskip("numba")
    assert main(["compile", "--status", "paper"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "worker: idle" and out[1] == "queued: 0"
    comp = build(load_scenario("paper")).composition
    assert out[2] == f"paper: {accel.status(comp)} ({accel.folder(comp)})"


def test_a_worker_still_starting_counts_as_at_work_until_it_ends():
    """Between start_worker and the worker taking its lock (its interpreter starting: seconds) a
    request is queued, not missing; a started process that has ended is no worker."""
    from rled_redundant.accel import queue

    queue.folder().mkdir(parents=True, exist_ok=True)
    starting = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3)"])
    (queue.folder() / "worker.starting").write_text(f"{starting.pid}\n")
    try:
        assert queue.worker_pid() == starting.pid
    finally:
        starting.kill()
        starting.wait()
    assert queue.worker_pid() is None
    (queue.folder() / "worker.starting").unlink()
