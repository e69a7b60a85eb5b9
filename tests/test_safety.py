"""Nothing lost, nothing exposed, no tracebacks (issue #16): what a sweep leaves when it is
interrupted or killed, where the live replay listens and how long it lives, clear errors for
bad Dask addresses and replay targets, and statuses that name the singular matrix.

The tests that need a process of their own (a kill, a terminal's Ctrl-C, a server's
sockets) start one with a tiny run and read /proc (Linux)."""

from __future__ import annotations

import ipaddress
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rled_redundant import sweep as sweep_module
from rled_redundant.cli import main
from rled_redundant.engine import simulate
from rled_redundant.exceptions import SingularMassMatrixError
from rled_redundant.model import RobotModel
from rled_redundant.results import Results
from rled_redundant.scenario import build, load_scenario, paper_scenario
from rled_redundant.sweep import CSV_NAME, METADATA_NAME, SweepError, SweepInterrupted, read_csv, sweep
from rled_redundant.urdf import PAPER_3R, planar_arm_urdf

HORIZON = 0.05
SEED = 11
ENGINE = "interpreted"
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def processes() -> dict[int, tuple[int, str]]:
    """pid → (parent pid, state letter) of every process, from /proc."""
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                text = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            out[int(entry)] = (int(fields[1]), fields[0])
    return out


def descendants(pid: int) -> set[int]:
    table = processes()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, (parent, _) in table.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids) -> set[int]:
    """Those of ``pids`` still running (a zombie has ended: nobody here reaps orphans)."""
    table = processes()
    return {p for p in pids if p in table and table[p][1] not in "ZX"}


def wait_until(condition, timeout: float, step: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(step)
    return condition()


def kill_all(pids) -> None:
    for pid in alive(pids):  # only processes this test started
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def python(code: str) -> subprocess.Popen:
    """``python -c code``, its output dropped (a pipe would be held open by the processes it starts)."""
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


# ---- a local sweep's workers end with it


@linux_only
@pytest.mark.parametrize("start", ["fork", "forkserver"])
def test_a_killed_sweep_takes_its_pool_workers_with_it(tmp_path, start):
    # forkserver: what a parent with other threads uses; its workers are the forkserver's children
    force = "sweep_module.threading.active_count = lambda: 2\n" if start == "forkserver" else ""
    proc = python(f"from rled_redundant import sweep as sweep_module\n{force}"
                  f"sweep_module.sweep('paper', 2, {SEED}, horizon=5.0, out={str(tmp_path)!r}, workers=2, "
                  f"progress=None, engine={ENGINE!r})\n")
    workers: set[int] = set()
    try:
        count = 2 if start == "fork" else 3  # the forkserver and its two workers
        workers = wait_until(lambda: (d := descendants(proc.pid)) and len(alive(d)) >= count and d, 60.0)
        assert workers and proc.poll() is None, "the sweep's workers did not start"
        time.sleep(0.5)  # past the workers' start-up
        workers = descendants(proc.pid)
        proc.kill()
        proc.wait(timeout=10)
        left = wait_until(lambda: not alive(workers), 5.0) or alive(workers)
        assert left is True, f"workers {sorted(alive(workers))} outlived their killed sweep"
    finally:
        proc.kill()
        kill_all(workers)
        proc.wait(timeout=10)


@linux_only
def test_ctrl_c_in_a_terminal_stops_a_sweep_with_one_line_and_keeps_its_rows(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "rled_redundant.cli", "sweep", "paper", "--runs", "3", "--seed",
                             str(SEED), "--horizon", "1.5", "--workers", "2", "--engine", ENGINE, "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    workers: set[int] = set()
    try:
        def first_row():
            nonlocal workers
            workers |= descendants(proc.pid)
            return (out / CSV_NAME).is_file() and len(read_csv(out / CSV_NAME)[1]) >= 1
        assert wait_until(first_row, 90.0), "no row was written"
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal does: the whole foreground group
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        kill_all(workers)
        if proc.returncode is None:
            proc.communicate(timeout=10)
    err = err.decode()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "sweep interrupted (Ctrl-C) after" in err and "--resume" in err
    kept = len(read_csv(out / CSV_NAME)[1])
    assert 1 <= kept < 6 and f"after {kept} of 6 runs" in err  # (runs long enough that Ctrl-C comes first)
    assert wait_until(lambda: not alive(workers), 5.0), f"workers {sorted(alive(workers))} outlived the sweep"


def test_ctrl_c_keeps_the_finished_rows_and_resume_finishes_the_table(tmp_path):
    whole = sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path / "whole", workers=1, progress=None, engine=ENGINE)

    def ctrl_c(event):
        raise KeyboardInterrupt

    out = tmp_path / "cut"
    with pytest.raises(SweepInterrupted) as info:
        sweep("paper", 1, SEED, horizon=HORIZON, out=out, workers=1, progress=ctrl_c, engine=ENGINE)
    assert str(info.value) == (f"sweep interrupted (Ctrl-C) after 1 of 2 runs; the finished rows are in "
                               f"{out / CSV_NAME}: run the same command with --resume to finish it.")
    assert len(info.value.result.rows) == 1
    assert len(read_csv(out / CSV_NAME)[1]) == 1
    result = sweep("paper", 1, SEED, horizon=HORIZON, out=out, workers=1, resume=True, progress=None, engine=ENGINE)
    assert result.ran == 1
    same = lambda rows: [repr({k: v for k, v in r.items() if k != "wall_time"}) for r in rows]  # noqa: E731 (NaN)
    assert same(result.rows) == same(whole.rows)


def test_ctrl_c_inside_a_run_is_an_interruption_not_a_row(tmp_path, monkeypatch):
    """In this process the engine turns Ctrl-C into the run's status; the sweep must not keep
    that run as a row (a resume would never redo it)."""
    real = sweep_module.simulate

    def ctrl_c_in_draw_1(system, options, *, config, **kwargs):
        if config["sweep_draw"]["draw"] != 1:
            return real(system, options, config=config, **kwargs)

        def ctrl_c(fraction):
            raise KeyboardInterrupt
        return real(system, replace(options, horizon=0.3), config=config, **{**kwargs, "progress": ctrl_c})

    monkeypatch.setattr(sweep_module, "simulate", ctrl_c_in_draw_1)
    with pytest.raises(SweepInterrupted, match="after 2 of 4 runs"):
        sweep("paper", 2, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE)
    _, rows = read_csv(tmp_path / CSV_NAME)
    assert [r["draw"] for r in rows] == [0, 0] and all(r["status"] == "completed" for r in rows)


def test_ctrl_c_stops_the_pool_at_once(tmp_path):
    def ctrl_c(event):
        raise KeyboardInterrupt

    started = time.perf_counter()
    with pytest.raises(SweepInterrupted, match="after 1 of 6 runs"):
        sweep("paper", 3, SEED, horizon=0.3, out=tmp_path, workers=2, progress=ctrl_c, engine=ENGINE)
    assert multiprocessing.active_children() == []
    assert len(read_csv(tmp_path / CSV_NAME)[1]) == 1
    assert time.perf_counter() - started < 30.0


def test_ctrl_c_before_any_row_leaves_no_table(tmp_path, monkeypatch):
    def ctrl_c(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module, "run_draw", ctrl_c)
    with pytest.raises(SweepInterrupted, match="before any of its 2 runs finished; nothing was written"):
        sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE)
    assert not (tmp_path / CSV_NAME).exists() and not (tmp_path / METADATA_NAME).exists()


# ---- Dask: clear errors at once, and no table left behind


@pytest.mark.parametrize(("address", "problem"), [
    ("127.0.0.1", "it does not start with tcp:// (or tls://)"),
    ("127.0.0.1:8786", "it does not start with tcp:// (or tls://)"),
    ("http://127.0.0.1:8786", "it does not start with tcp:// (or tls://)"),
    ("tcp://127.0.0.1", "it has no port"),
    ("tcp://:8786", "it has no host"),
    ("tcp://127.0.0.1:port", "its port is not a number from 1 to 65535"),
    ("tcp://127.0.0.1:0", "its port is not a number from 1 to 65535"),
])
def test_a_dask_address_without_protocol_or_port_is_refused_at_once(tmp_path, monkeypatch, address, problem):
    def no_connection(*args, **kwargs):
        raise AssertionError("a bad address must be refused before any connection")

    monkeypatch.setattr(sweep_module, "_dask_client", no_connection)
    with pytest.raises(SweepError) as info:
        sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, scheduler=address, progress=None, engine=ENGINE)
    assert str(info.value) == (f"scheduler = {address!r} (--scheduler) is not a Dask scheduler address: {problem}. "
                               "Give the address the scheduler prints, with its protocol and port (e.g. "
                               "tcp://10.0.0.5:8786), or leave --scheduler out to run on this machine's cores.")
    assert not list(tmp_path.iterdir())


def test_cli_refuses_a_bad_dask_address_in_one_line(tmp_path, capsys):
    args = ["sweep", "paper", "--runs", "1", "--seed", "1", "--out", str(tmp_path), "--scheduler", "127.0.0.1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("rled-redundant: error: ")]
    assert errors == [err.splitlines()[-1]] and "Traceback" not in err
    assert errors[0].startswith("rled-redundant: error: scheduler = '127.0.0.1' (--scheduler) is not a Dask scheduler")
    assert not list(tmp_path.iterdir())


def test_a_failed_connection_leaves_no_table_and_the_next_plain_run_goes(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sweep_module, "_CONNECT_TIMEOUT", 1.0)
    with pytest.raises(SweepError, match="Cannot reach the Dask scheduler at 'tcp://127.0.0.1:1'"):
        sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, scheduler="tcp://127.0.0.1:1", progress=None,
              engine=ENGINE)
    assert not (tmp_path / CSV_NAME).exists() and not (tmp_path / METADATA_NAME).exists()
    result = sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE)
    assert len(read_csv(tmp_path / CSV_NAME)[1]) == 2 == len(result.rows)


def test_a_scheduler_with_no_workers_is_a_clear_error_after_a_timeout(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(sweep_module, "_WORKER_TIMEOUT", 1.0)
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        started = time.perf_counter()
        with pytest.raises(SweepError) as info:
            sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, scheduler=address, progress=None, engine=ENGINE)
        assert time.perf_counter() - started < 15.0
    assert str(info.value) == (f"The Dask scheduler at '{address}' has no workers (none joined within 1 s): start "
                               f"some on it (`dask worker {address}`), or leave --scheduler out to run on this "
                               "machine's cores.")
    assert not (tmp_path / CSV_NAME).exists()


# ---- the live replay: on 127.0.0.1 only, and it ends with the command


def listening_sockets() -> list[tuple[str, int, str]]:
    """(local address, port, socket inode) of every listening TCP socket, from /proc/net/tcp and tcp6."""
    found = []
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A":  # LISTEN
                continue
            address, port = fields[1].split(":")
            raw = bytes.fromhex(address)
            if len(raw) == 4:
                host = str(ipaddress.IPv4Address(raw[::-1]))
            else:  # four little-endian 32-bit words
                host = str(ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))))
            found.append((host, int(port, 16), fields[9]))
    return found


def listening(port: int) -> set[str]:
    """The local addresses listening on TCP ``port``."""
    return {host for host, p, _ in listening_sockets() if p == port}


def listened_by(pids) -> set[tuple[str, int]]:
    """(address, port) of the sockets ``pids`` listen on."""
    inodes = set()
    for pid in pids:
        try:
            links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
        except OSError:
            continue
        inodes |= {link[len("socket:["):-1] for link in links if link.startswith("socket:[")}
    return {(host, port) for host, port, inode in listening_sockets() if inode in inodes}


def tiny_run(duration: float = 0.5) -> Results:
    """A joint motion of the planar 3R whose configuration names the robot (what a replay needs)."""
    robot = {"urdf": "planar_3r", "tip_frame": "tool", "task": "planar", "gravity": [0, 0, -9.81], "locked_joints": []}
    model = RobotModel.from_urdf(**robot)
    t = np.arange(0.0, duration + 0.005, 0.01)
    q = np.column_stack([0.3 + 0.9 * np.sin(t), 1.2 + 0.5 * np.sin(2 * t), -1.0 + 0.6 * np.cos(2 * t)])
    z = np.array([model.task_position(qk) for qk in q])
    return Results(t=t, signals={"q": q, "z": z, "z_d": z + 0.01}, config={"robot": robot})


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory) -> Path:
    return tiny_run().save(tmp_path_factory.mktemp("replay") / "run.npz")


@linux_only
def test_the_live_replay_listens_on_localhost_only_and_ends_when_its_command_is_killed(saved_run):
    proc = subprocess.Popen([sys.executable, "-m", "rled_redundant.cli", "replay", str(saved_run), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    server: set[int] = set()
    try:
        line = proc.stdout.readline().decode()
        assert "meshcat replay of" in line, line + proc.stderr.read().decode() if proc.poll() is not None else line
        url = line.split(" at ")[-1].strip()
        assert url.startswith("http://127.0.0.1:")
        port = int(url.split(":")[2].split("/")[0])
        server = descendants(proc.pid)
        assert server, "the replay has no server process"
        assert listening(port) == {"127.0.0.1"}
        sockets = listened_by(server)  # the web page's and ZeroMQ's: all on loopback
        assert (("127.0.0.1", port) in sockets and len(sockets) >= 2
                and {host for host, _ in sockets} == {"127.0.0.1"}), sockets
        proc.kill()
        proc.wait(timeout=10)
        assert wait_until(lambda: not alive(server), 5.0), f"the server {sorted(alive(server))} outlived the replay"
        assert wait_until(lambda: not listening(port), 5.0)
    finally:
        proc.kill()
        kill_all(server)
        proc.communicate(timeout=10)


@linux_only
def test_host_serves_the_replay_on_another_address_when_asked(capsys):
    from rled_redundant.replay import replay_live

    with replay_live(tiny_run(0.2), speed=100.0, loops=1, host="127.0.0.2") as live:
        assert live.url.startswith("http://127.0.0.2:")
        port = int(live.url.split(":")[2].split("/")[0])
        assert listening(port) == {"127.0.0.2"}
        assert live.url in capsys.readouterr().out  # (no warning: 127.0.0.2 is loopback too)
        process = live.process
    assert process.poll() is not None


def test_replay_to_html_in_a_folder_is_a_clear_error_before_any_work(tmp_path, saved_run, capsys, monkeypatch):
    from rled_redundant import replay

    monkeypatch.setattr(replay, "_start_server", lambda *a, **k: pytest.fail("no server for a bad target"))
    folder = tmp_path / "pages"
    folder.mkdir()
    assert main(["replay", str(saved_run), "--html", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err == (f"rled-redundant: error: --html {folder} is a folder; give the HTML file to write, e.g. "
                   f"{folder / 'replay.html'}.\n")
    (tmp_path / "file").write_text("")
    assert main(["replay", str(saved_run), "--html", str(tmp_path / "file" / "x.html")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize(("content", "match"), [
    (b"", "not an .npz archive: empty"),
    (b"\x93NUMPY random bytes", "not an .npz archive"),
    (None, "is a NumPy archive but not a results file of rled_redundant"),
    ("folder", "is a folder; give the .npz file of a run inside it"),
])
def test_replay_of_a_file_that_is_not_ours_is_one_line_and_exit_2(tmp_path, capsys, content, match):
    path = tmp_path / "run.npz"
    if content is None:
        np.savez(path, q=np.zeros((3, 3)))
    elif content == "folder":
        path.mkdir()
    else:
        path.write_bytes(content)
    assert main(["replay", str(path), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: ") and err.count("\n") == 1 and match in err
    assert "pickle" not in err and "Traceback" not in err


# ---- statuses and start errors that name the singular matrix


def massless_tip_urdf(tmp_path: Path) -> Path:
    """The paper arm without payload, its last link of zero mass and zero inertia."""
    text = planar_arm_urdf(replace(PAPER_3R, payload_mass=0.0))
    start = text.index('<link name="link3">')
    end = text.index("</inertial>", start)
    block = re.sub(r'<mass value="[^"]*"/>', '<mass value="0.0"/>', text[start:end])
    block = re.sub(r'(i[xyz]{2})="[^"]*"', r'\1="0.0"', block)
    path = tmp_path / "massless_tip.urdf"
    path.write_text(text[:start] + block + text[end:])
    return path


def test_a_mass_matrix_singular_at_the_start_is_named_not_taken_for_a_singular_jacobian(tmp_path):
    urdf = massless_tip_urdf(tmp_path)
    with pytest.raises(SingularMassMatrixError) as info:
        build(paper_scenario("g1").replace(**{"robot.urdf": str(urdf)}))
    message = str(info.value)
    assert message.startswith(f"The mass matrix M(q) of {urdf} is singular at q = ")
    assert ("joint3 moves no inertia (M[joint3, joint3] = 0: the links it carries have no mass and no inertia about "
            "its axis), so the forward dynamics (eq. 6) do not exist. Give the links moved by joint3 a mass") in message
    assert "Jacobian" not in message


def test_cli_run_of_a_massless_link_is_one_line(tmp_path, capsys):
    urdf = massless_tip_urdf(tmp_path)
    scenario = tmp_path / "light.toml"
    scenario.write_text(f'extends = "paper"\n[robot]\nurdf = "{urdf.name}"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--engine", ENGINE, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: The mass matrix M(q) of") and "joint3 moves no inertia" in err
    assert err.count("\n") == 1


def swapped_models(setup, robot: RobotModel):
    """``setup``'s system with ``robot`` as the plant's arm and as the controller's known model."""
    plant = setup.system.plant
    return replace(setup.system, known=robot, plant=replace(plant, values=plant.values._replace(robot=robot)))


def test_a_run_stopped_by_a_massless_link_says_the_mass_matrix_is_singular(tmp_path):
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    robot = RobotModel.from_urdf(massless_tip_urdf(tmp_path), "tool", "planar")
    with np.errstate(all="ignore"):
        results = simulate(swapped_models(setup, robot), setup.scenario.simulation, engine=ENGINE)
    status = results.status
    assert status.startswith("stopped at t = 0.000 s: the task Jacobian is singular: J Jᵀ has no inverse, so J⁺ "
                             "(eq. 4) does not exist. At the state where it stopped (q = [")  # the law's own words
    assert re.search(r"rad\), the task Jacobian is regular \(det\(J Jᵀ\) = 0\.\d+, smallest singular value 0\.\d+\), "
                     "but", status)
    assert ("but the mass matrices M (the plant's) and M̂ (the controller's known model) are singular: joint3 moves "
            "no inertia (M[joint3, joint3] = 0") in status
    assert status.endswith("Give every moving link a mass and an inertia in the URDF.")


def test_a_run_stopped_at_a_singular_jacobian_says_so_with_its_numbers():
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    plant = setup.system.plant
    stretched = plant.initial._replace(q=np.zeros(3), v=np.zeros(3))  # every link along x: rank 1
    system = replace(setup.system, plant=replace(plant, initial=stretched))
    status = simulate(system, setup.scenario.simulation, engine=ENGINE).status
    assert re.fullmatch(r"stopped at t = 0\.000 s: the task Jacobian is singular: J Jᵀ has no inverse, so J⁺ "
                        r"\(eq\. 4\) does not exist\. At the state where it stopped \(q = \[0\. 0\. 0\.\] rad\), "
                        r"the task Jacobian is singular \(det\(J Jᵀ\) = -?0, smallest singular value [0-9.e-]+\); "
                        r"the mass matrices M \(the plant's\) and M̂ \(the controller's known model\) are regular\.",
                        status), status


# ---- items of #16 done before, without a test of their own


def test_ctrl_c_during_run_saves_the_samples_with_status_interrupted(tmp_path, capsys, monkeypatch):
    engine_simulate = sys.modules["rled_redundant.engine.simulate"]
    real = engine_simulate.simulate

    def ctrl_c(fraction):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine_simulate, "simulate", lambda *a, **k: real(*a, **{**k, "progress": ctrl_c}))
    assert main(["run", "--horizon", "0.3", "--out", str(tmp_path), "--engine", ENGINE, "--quiet"]) == 1
    results = Results.load(tmp_path / "paper-g1-proposed.npz")
    assert results.status == "interrupted at t = 0.250 s (Ctrl-C)" and results.t.size == 250
    assert "the run interrupted at t = 0.250 s (Ctrl-C); the 250 samples before that are in" in capsys.readouterr().err


def test_robot_urdf_is_found_beside_the_scenario_from_anywhere(tmp_path, monkeypatch):
    study = tmp_path / "study"
    study.mkdir()
    (study / "arm.urdf").write_text(planar_arm_urdf(PAPER_3R))
    (study / "mine.toml").write_text('extends = "paper"\n[robot]\nurdf = "arm.urdf"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "arm.urdf").write_text("not a URDF")  # a file of the same name where we are must not be taken
    monkeypatch.chdir(elsewhere)
    assert build(load_scenario(study / "mine.toml")).true_model.source == str(study / "arm.urdf")


def test_a_folder_named_paper_does_not_shadow_the_shipped_scenario(tmp_path, monkeypatch):
    shipped = load_scenario("paper")
    (tmp_path / "paper").mkdir()
    monkeypatch.chdir(tmp_path)
    assert load_scenario("paper") == shipped


def test_variant_on_another_scenario_is_refused(tmp_path, capsys):
    assert main(["run", "planar_4r", "--variant", "literal", "--out", str(tmp_path), "--engine", ENGINE]) == 2
    assert "--variant applies to the paper scenario only" in capsys.readouterr().err


def test_a_comment_only_scenario_is_refused(tmp_path, capsys):
    scenario = tmp_path / "empty.toml"
    scenario.write_text("# nothing here yet\n")
    assert main(["run", str(scenario), "--out", str(tmp_path), "--engine", ENGINE, "--quiet"]) == 2
    assert "has no tables" in capsys.readouterr().err and not list(tmp_path.glob("*.npz"))
