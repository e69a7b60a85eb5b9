"""Monte Carlo sweeps: reproducible draws, the same table whatever the workers, faults,
resume, Dask, the command line. Every run is tiny (0.05 s of the paper arm, 2–4 draws) and
interpreted."""

from __future__ import annotations

import csv
import importlib.util
import io
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support import alive, descendants, kill_all, linux_only, one_error_line, python, wait_until

from rled_redundant import metrics
from rled_redundant.cli import main
from rled_redundant.controllers.proposed import lyapunov
from rled_redundant.engine import simulate
from rled_redundant.runs import cluster as cluster_module
from rled_redundant.runs import pool as pool_module
from rled_redundant.scenario import build, load_scenario, run
from rled_redundant.sweep import (
    CSV_NAME,
    METADATA_NAME,
    PLOT_NAME,
    SweepError,
    SweepInterrupted,
    build_draw,
    draw,
    read_csv,
    sweep,
)
from rled_redundant.sweep import batch as batch_module
from rled_redundant.sweep import rows as rows_module

HORIZON = 0.05
RUNS = 4
SEED = 11
ENGINE = "interpreted"


def table(out: Path) -> list[list[str]]:
    """The CSV's cells as written, wall time blanked (the one column allowed to differ)."""
    rows = list(csv.reader(io.StringIO((Path(out) / CSV_NAME).read_text())))
    k = rows[0].index("wall_time [s]")
    for row in rows[1:]:
        row[k] = ""
    return rows


def same(rows, columns):
    return [repr([r[c] for c in columns if c != "wall_time"]) for r in rows]


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def model(paper):
    return build(paper).true_model


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return sweep("paper", RUNS, SEED, horizon=HORIZON, out=out, workers=1, progress=None, engine=ENGINE), out


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_two_workers_give_the_same_table_and_write_whole_rows_as_runs_finish(serial, tmp_path):
    seen = []

    def check(event):
        text = (tmp_path / CSV_NAME).read_text()
        lines = text.splitlines()
        assert text.endswith("\n") and len(lines) == 1 + event.done
        assert all(len(rec) == len(lines[0].split(",")) for rec in csv.reader(io.StringIO(text)))
        seen.append((event.row["draw"], event.row["controller"]))

    result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, workers=2, progress=check, engine=ENGINE)
    assert sorted(seen) == sorted((d, c) for d in range(RUNS) for c in ("proposed", "baseline"))
    assert result.ran == 2 * RUNS and not result.missing and result.engine == ENGINE
    assert table(tmp_path) == table(serial[1])
    assert (tmp_path / PLOT_NAME).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(result.paths) >= {"csv", "plot", "metadata"}
    if importlib.util.find_spec("pyarrow") is None:  # in the test extra: its absence is a broken set-up, not a skip
        pytest.fail("pyarrow is not installed, so sweep.parquet is not checked: pip install -e '.[test]' "
                    "(the test extra has it)", pytrace=False)
    import pyarrow.parquet as pq

    assert result.paths["parquet"] == tmp_path / "sweep.parquet"

    mine, theirs = pq.read_table(tmp_path / "sweep.parquet"), pq.read_table(serial[1] / "sweep.parquet")
    as_text = lambda t: {k: list(map(repr, v)) for k, v in t.drop(["wall_time [s]"]).to_pydict().items()}  # noqa: E731
    assert as_text(mine) == as_text(theirs)  # repr: NaN equals NaN
    assert "l2_e_1 [m]" in mine.column_names and "peak_current_1 [A]" in mine.column_names


def test_the_table_names_each_columns_unit_and_reads_back_by_name(serial, tmp_path):
    result, out = serial
    header = (out / CSV_NAME).read_text().splitlines()[0].split(",")
    assert {"draw", "controller", "payload [kg]", "l2_e_1 [m]", "l2_e_2 [m]", "l2_e_N [rad/s]", "peak_current_3 [A]",
            "peak_voltage_after_1s_1 [V]", "final_time [s]", "wall_time [s]", "mass_link1"} <= set(header)
    columns, rows = read_csv(out / CSV_NAME)
    assert columns == result.columns and "l2_e_1" in columns and rows[0]["l2_e_1"] == result.rows[0]["l2_e_1"]


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_table_written_before_the_units_resumes(serial, tmp_path):
    """A sweep.csv whose header has the bare names (before the units) is read and finished,
    its header then rewritten with the units."""
    result, out = serial
    text = (out / CSV_NAME).read_text().splitlines()
    old = [",".join(result.columns), *text[1:3]]  # the first draw's two rows, under the old header
    (tmp_path / CSV_NAME).write_text("\n".join(old) + "\n")
    (tmp_path / METADATA_NAME).write_text((out / METADATA_NAME).read_text())
    resumed = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE,
                    resume=True)
    assert resumed.ran == 2 * RUNS - 2 and table(tmp_path) == table(out)


def test_forkserver_workers_give_the_same_rows(serial, monkeypatch):
    # a parent with other threads (e.g. a Dask client) must not fork: its workers come from a forkserver
    monkeypatch.setattr(pool_module.threading, "active_count", lambda: 2)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, progress=None, engine=ENGINE)
    assert same(result.rows, result.columns) == same(serial[0].rows[:4], result.columns)


def test_rows_hold_the_drawn_parameters_within_the_paper_ranges(serial, paper, model):
    result, out = serial
    rows = result.rows
    assert [(r["draw"], r["controller"]) for r in rows] == [(d, c) for d in range(RUNS)
                                                            for c in ("proposed", "baseline")]
    assert result.columns[:3] == ["draw", "controller", "seed"]
    assert result.columns[-5:] == ["status", "verdict", "verdict_soundness", "verdict_control", "verdict_reasons"]
    for row in rows:
        assert row["status"] == "completed" and row["final_time"] == pytest.approx(HORIZON)
        assert row["verdict"] in ("valid", "valid with warnings", "invalid")  # judged like a single run
        assert row["verdict_soundness"] in ("sound", "sound with warnings", "not sound")
        assert row["verdict_control"] in ("good", "good with warnings", "poor", "not judged")
        assert (row["verdict"] == "valid") == (row["verdict_reasons"] == "")
        assert draw(paper.sweep, model, SEED, row["draw"]).columns() == {
            k: row[k] for k in draw(paper.sweep, model, SEED, 0).columns()}
        for link in ("link1", "link2", "link3"):
            assert 0.8 <= row[f"mass_{link}"] <= 1.2 and 0.8 <= row[f"inertia_{link}"] <= 1.2
        assert 0.0 <= row["payload"] <= 2.0
        for name in ("inductance", "resistance", "torque_constant", "back_emf_constant"):
            assert all(0.9 <= row[f"{name}_{j}"] <= 1.1 for j in (1, 2, 3))
        assert 0.5 <= row["torque_disturbance"] <= 1.5 and 0.5 <= row["voltage_disturbance"] <= 1.5
        figures = ["l2_e_1", "l2_e_2", "l2_e_N", *(f"peak_{s}_{j}" for s in ("current", "voltage") for j in (1, 2, 3))]
        assert all(math.isfinite(row[k]) and row[k] >= 0 for k in figures)
        assert math.isnan(row["peak_current_after_1s_1"])  # the runs end before 1 s
    assert len({r["payload"] for r in rows}) == RUNS  # both controllers of a draw meet the same plant
    assert result.survival() == {"proposed": (RUNS, RUNS), "baseline": (RUNS, RUNS)}
    columns, again = read_csv(out / CSV_NAME)
    assert columns == result.columns and same(again, columns) == same(rows, columns)  # the numbers as written


def test_a_row_is_the_run_of_its_draw(serial, paper):
    """A row's figures are those of build_draw's setup simulated (what one looks at closely)."""
    row = serial[0].rows[3]
    setup, _ = build_draw(paper.replace(**{"simulation.horizon": HORIZON}), SEED, row["draw"], row["controller"])
    results = simulate(setup.system, setup.scenario.simulation, config=setup.config, engine=ENGINE)
    assert [row["l2_e_1"], row["l2_e_2"]] == metrics.l2_per_coordinate(results)
    assert [row[f"peak_voltage_{j}"] for j in (1, 2, 3)] == metrics.peak(results, "U")
    assert results.config["sweep_draw"]["draw"] == row["draw"] and results.config["sweep_draw"]["seed"] == SEED


def test_a_draw_depends_on_seed_and_index_only(paper, model):
    spec = paper.sweep
    assert draw(spec, model, 3, 5) == draw(spec, model, 3, 5)
    assert draw(spec, model, 3, 5).columns() != draw(spec, model, 4, 5).columns()
    assert draw(spec, model, 3, 5).columns() != draw(spec, model, 3, 6).columns()
    with pytest.raises(SweepError, match="A draw index is >= 0"):
        draw(spec, model, 3, -1)


def test_the_truth_moves_and_the_controllers_knowledge_stays(paper):
    nominal = build(paper)
    setup, d = build_draw(paper, SEED, 2, "proposed")
    plant, base = setup.system.plant.values, nominal.system.plant.values
    assert setup.known_model.urdf_text == nominal.known_model.urdf_text
    assert setup.true_model is plant.robot and plant.robot.urdf_text != base.robot.urdf_text
    np.testing.assert_allclose(plant.motors.resistance, base.motors.resistance * np.array(d.motors["resistance"]))
    np.testing.assert_allclose(plant.torque_disturbance.cosine, base.torque_disturbance.cosine * d.torque_disturbance)
    np.testing.assert_allclose(plant.voltage_disturbance.sine, base.voltage_disturbance.sine * d.voltage_disturbance)
    for name in ("inductance", "resistance", "torque_constant", "back_emf_constant"):   # the controller's motors
        np.testing.assert_array_equal(getattr(setup.system.controller.values.motors, name),
                                      getattr(nominal.system.controller.values.motors, name))
    q = nominal.system.plant.initial.q
    assert not np.allclose(plant.robot.mass_matrix(q), base.robot.mass_matrix(q))
    for name in ("q", "v", "I"):  # the same start: the inertials move no kinematics
        np.testing.assert_array_equal(getattr(setup.system.plant.initial, name),
                                      getattr(nominal.system.plant.initial, name))


def test_a_draws_lyapunov_function_is_that_of_its_plant(paper):
    s = paper.replace(**{"simulation.horizon": HORIZON})
    setup, _ = build_draw(s, SEED, 2, "proposed")
    results = simulate(setup.system, s.simulation, config=setup.config, engine=ENGINE)
    M = np.stack([setup.true_model.mass_matrix(q) for q in results["q"]])
    E = lyapunov(results.signals, M, setup.system.plant.values.motors.inductance, s.controller.gains)
    np.testing.assert_allclose(results["lyapunov"], E, rtol=1e-10)


def test_ranges_and_controllers_come_from_the_scenario_file(tmp_path, paper, model):
    path = tmp_path / "narrow.toml"
    path.write_text('extends = "paper"\n[sweep]\nmass = [1.0, 1.05]\npayload = 0.5\ncontrollers = ["baseline"]\n')
    result = sweep(path, 2, SEED, horizon=HORIZON, workers=1, progress=None, engine=ENGINE)
    assert [(r["draw"], r["controller"]) for r in result.rows] == [(0, "baseline"), (1, "baseline")]
    assert all(r["payload"] == 0.5 and 1.0 <= r["mass_link1"] <= 1.05 for r in result.rows)
    # the other ranges keep their values: a draw takes the same uniform numbers whatever the ranges
    assert result.rows[1]["resistance_2"] == draw(paper.sweep, model, SEED, 1).motors["resistance"][1]


def test_a_scenario_with_a_law_of_its_own_next_to_it_sweeps(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "my_laws.py").write_text("def towards(q, v, known, p):\n    return -p.gain * q, -p.gain * v\n")
    path = folder / "mine.toml"
    path.write_text('extends = "paper"\n[subtask]\nkind = "my_laws.py:towards"\ngain = 0.5\n'
                    '[sweep]\ncontrollers = ["proposed"]\n')
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    assert run(load_scenario(path).replace(**{"simulation.horizon": 0.002}), engine=ENGINE).completed  # it runs
    result = sweep(path, 1, SEED, horizon=HORIZON, workers=1, progress=None, engine=ENGINE)
    assert [r["status"] for r in result.rows] == ["completed"]


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_diverging_run_or_an_exception_is_a_row_and_the_sweep_goes_on(monkeypatch):
    scenario = load_scenario("paper").replace(**{"simulation.max_task_error": 1e-6})
    result = sweep(scenario, 2, SEED, horizon=HORIZON, workers=1, progress=None, engine=ENGINE)
    assert len(result.rows) == 4
    assert all(r["status"].startswith("diverged at t = ") and "simulation.max_task_error" in r["status"]
               for r in result.rows)
    assert all(r["final_time"] < HORIZON for r in result.rows)
    assert result.survival() == {"proposed": (0, 2), "baseline": (0, 2)}

    real = rows_module.simulate

    def flaky(*args, config, **kwargs):
        if config["sweep_draw"]["draw"] == 1:
            raise RuntimeError("boom,\nsecond line")
        return real(*args, config=config, **kwargs)

    monkeypatch.setattr(rows_module, "simulate", flaky)
    rows = sweep("paper", 3, SEED, horizon=HORIZON, workers=1, progress=None, engine=ENGINE).rows
    assert [r["status"] for r in rows if r["draw"] == 1] == ["error: RuntimeError: boom, second line"] * 2
    assert all(r["status"] == "completed" for r in rows if r["draw"] != 1)
    assert all(math.isnan(r["l2_e_1"]) and r["payload"] > 0 for r in rows if r["draw"] == 1)


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_lost_worker_is_retried_and_a_run_that_always_kills_one_is_reported(serial, tmp_path, monkeypatch):
    monkeypatch.setattr(pool_module.threading, "active_count", lambda: 1)  # fork: the workers see the patch
    real, marker = rows_module.run_draw, tmp_path / "died"

    def dies_once(scenario, seed, index, controller, engine):
        if (index, controller) == (1, "baseline") and not marker.exists():
            marker.touch()
            os._exit(1)
        return real(scenario, seed, index, controller, engine)

    monkeypatch.setattr(rows_module, "run_draw", dies_once)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, progress=None, engine=ENGINE)
    assert marker.exists() and not result.missing
    assert same(result.rows, result.columns) == same(serial[0].rows[:4], result.columns)

    def always_dies(scenario, seed, index, controller, engine):
        if (index, controller) == (1, "baseline"):
            os._exit(1)
        return real(scenario, seed, index, controller, engine)

    monkeypatch.setattr(rows_module, "run_draw", always_dies)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, out=tmp_path / "out", progress=None, engine=ENGINE)
    assert (1, "baseline") in result.missing and len(result.rows) + len(result.missing) == 4
    assert "BrokenProcessPool" in result.missing_reason
    assert len(read_csv(tmp_path / "out" / CSV_NAME)[1]) == len(result.rows)


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_resume_runs_only_what_is_missing_and_gives_the_uninterrupted_table(serial, tmp_path):
    first = sweep("paper", 2, SEED, horizon=HORIZON, out=tmp_path, workers=2, progress=None, engine=ENGINE)
    assert first.ran == 4
    with pytest.raises(SweepError, match="exists: pass resume=True"):
        sweep("paper", 4, SEED, horizon=HORIZON, out=tmp_path, progress=None, engine=ENGINE)
    with pytest.raises(SweepError, match="made with other inputs — the seed"):
        sweep("paper", 4, SEED + 1, horizon=HORIZON, out=tmp_path, resume=True, progress=None, engine=ENGINE)
    with pytest.raises(SweepError, match="made with other inputs — the horizon"):
        sweep("paper", 4, SEED, horizon=2 * HORIZON, out=tmp_path, resume=True, progress=None, engine=ENGINE)
    with (tmp_path / CSV_NAME).open("a") as fh:  # an interruption in the middle of a line
        fh.write("2,proposed,11,1.0")
    ran = []
    result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, workers=2, resume=True, engine=ENGINE,
                   progress=lambda e: ran.append((e.row["draw"], e.row["controller"])))
    assert sorted(ran) == [(2, "baseline"), (2, "proposed"), (3, "baseline"), (3, "proposed")]
    assert result.ran == 4 and len(result.rows) == 2 * RUNS
    assert table(tmp_path) == table(serial[1])
    columns, rows = read_csv(tmp_path / CSV_NAME)
    assert columns == result.columns and len(rows) == 2 * RUNS
    assert '"engine": "interpreted"' in (tmp_path / METADATA_NAME).read_text()
    with pytest.raises(SweepError, match="resume needs the folder"):
        sweep("paper", 1, SEED, horizon=HORIZON, resume=True, progress=None, engine=ENGINE)


def test_read_csv_drops_a_cut_line_and_rows_of_the_wrong_width(tmp_path):
    path = tmp_path / CSV_NAME
    path.write_text("draw,controller,seed,l2_e_1,status\n0,proposed,1,0.5,completed\n1,baseline,1,nan,error: x\n"
                    "2,proposed,1\n3,baseline,1,0.25,comp")
    columns, rows = read_csv(path)
    assert columns == ["draw", "controller", "seed", "l2_e_1", "status"]
    assert [r["draw"] for r in rows] == [0, 1]
    assert rows[0] == {"draw": 0, "controller": "proposed", "seed": 1, "l2_e_1": 0.5, "status": "completed"}
    assert math.isnan(rows[1]["l2_e_1"])


def test_bad_arguments_are_refused_before_any_run(tmp_path):
    with pytest.raises(SweepError, match="runs is the number of draws"):
        sweep("paper", -1, SEED, progress=None, engine=ENGINE)
    with pytest.raises(SweepError, match="engine = 'fast'"):
        sweep("paper", 1, SEED, horizon=HORIZON, progress=None, engine="fast")


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_dask_cluster_gives_the_same_table(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, scheduler=cluster.scheduler_address,
                       progress=None, engine=ENGINE)
    assert result.ran == 2 * RUNS and not result.missing
    assert table(tmp_path) == table(serial[1])


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cluster_module, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(SweepError, match="Cannot reach the Dask scheduler at 'tcp://127.0.0.1:1'"):
        sweep("paper", 1, SEED, horizon=HORIZON, scheduler="tcp://127.0.0.1:1", progress=None, engine=ENGINE)


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_cli_sweep_writes_the_table_and_the_plot(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "paper", "--runs", "2", "--seed", "1", "--horizon", str(HORIZON), "--out", str(out),
            "--engine", ENGINE, "--workers", "2", "--quiet"]
    assert main(args) == 0
    columns, rows = read_csv(out / CSV_NAME)
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"proposed", "baseline"}
    assert (out / PLOT_NAME).stat().st_size > 0
    printed = capsys.readouterr().out
    assert "proposed: 2/2 runs completed" in printed and "interpreted engine" in printed
    assert main(args) == 2  # the table exists, no --resume
    assert "exists: pass resume=True (--resume)" in capsys.readouterr().err
    assert main([*args, "--resume"]) == 0
    assert "ran 0 runs" in capsys.readouterr().out
    assert main(["sweep", "paper", "--runs", "-1", "--seed", "1"]) == 2
    assert "--runs -1: give the number of draws" in capsys.readouterr().err


@linux_only
@pytest.mark.parametrize("start", ["fork", "forkserver"])
def test_a_killed_sweep_takes_its_pool_workers_with_it(tmp_path, start):
    # forkserver: what a parent with other threads uses; its workers are the forkserver's children
    force = "pool_module.threading.active_count = lambda: 2\n" if start == "forkserver" else ""
    proc = python(f"from rled_redundant import sweep as sweep_module\nfrom rled_redundant.runs import pool as pool_module\n{force}"
                  f"sweep_module.sweep('paper', 2, {SEED}, horizon=60.0, out={str(tmp_path)!r}, workers=2, "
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
        # a worker still starting (its imports) watches its parent only once it runs: allow it that; a
        # worker that did not end with its parent would run its 60 s run to the end, and then wait for more
        left = wait_until(lambda: not alive(workers), 20.0) or alive(workers)
        assert left is True, f"workers {sorted(alive(workers))} outlived their killed sweep"
    finally:
        proc.kill()
        kill_all(workers)
        proc.wait(timeout=10)


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
@linux_only
def test_ctrl_c_in_a_terminal_stops_a_sweep_with_one_line_and_keeps_its_rows(tmp_path):
    out = tmp_path / "sweep"
    # 10 runs of 3 s (about 6 s each interpreted, two at a time): Ctrl-C after the first row
    # lands well before the last, however the machine's load spreads them
    proc = subprocess.Popen([sys.executable, "-m", "rled_redundant.cli", "sweep", "paper", "--runs", "5", "--seed",
                             str(SEED), "--horizon", "3", "--workers", "2", "--engine", ENGINE, "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            # as from a terminal: Ctrl-C not ignored (a shell's background job, as CI may run
                            # pytest, passes SIGINT on ignored, and Python then keeps ignoring it)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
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
    assert proc.returncode == 130, (proc.returncode, err, len(read_csv(out / CSV_NAME)[1]))
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "sweep interrupted (Ctrl-C) after" in err and "--resume" in err
    kept = len(read_csv(out / CSV_NAME)[1])
    assert 1 <= kept < 10 and f"after {kept} of 10 runs" in err, err
    assert wait_until(lambda: not alive(workers), 5.0), f"workers {sorted(alive(workers))} outlived the sweep"


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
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
    real = rows_module.simulate

    def ctrl_c_in_draw_1(system, options, *, config, **kwargs):
        if config["sweep_draw"]["draw"] != 1:
            return real(system, options, config=config, **kwargs)

        def ctrl_c(fraction):
            raise KeyboardInterrupt
        return real(system, replace(options, horizon=0.3), config=config, **{**kwargs, "progress": ctrl_c})

    monkeypatch.setattr(rows_module, "simulate", ctrl_c_in_draw_1)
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

    monkeypatch.setattr(rows_module, "run_draw", ctrl_c)
    with pytest.raises(SweepInterrupted, match="before any of its 2 runs finished; nothing was written"):
        sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE)
    assert not (tmp_path / CSV_NAME).exists() and not (tmp_path / METADATA_NAME).exists()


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

    monkeypatch.setattr(batch_module, "dask_client", no_connection)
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


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_failed_connection_leaves_no_table_and_the_next_plain_run_goes(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cluster_module, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(SweepError, match="Cannot reach the Dask scheduler at 'tcp://127.0.0.1:1'"):
        sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, scheduler="tcp://127.0.0.1:1", progress=None,
              engine=ENGINE)
    assert not (tmp_path / CSV_NAME).exists() and not (tmp_path / METADATA_NAME).exists()
    result = sweep("paper", 1, SEED, horizon=HORIZON, out=tmp_path, workers=1, progress=None, engine=ENGINE)
    assert len(read_csv(tmp_path / CSV_NAME)[1]) == 2 == len(result.rows)


def test_a_scheduler_with_no_workers_is_a_clear_error_after_a_timeout(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(cluster_module, "WORKER_TIMEOUT", 1.0)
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


@pytest.mark.parametrize(("flags", "message"), [
    (["--seed", "-1"], "--seed -1: give a seed of 0 or more."),
    (["--seed", "1", "--workers", "0"], "--workers 0: give 1 or more processes (or leave it out: every core)."),
    (["--seed", "1", "--workers", "-2"], "--workers -2: give 1 or more processes (or leave it out: every core)."),
])
def test_cli_sweep_refuses_a_negative_seed_and_fewer_than_one_worker(tmp_path, capsys, flags, message):
    assert main(["sweep", "paper", "--runs", "1", *flags, "--out", str(tmp_path / "s"), "--quiet"]) == 2
    assert one_error_line(capsys.readouterr().err) == message
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"seed": -1}, r"seed is a whole number >= 0 .*got -1"),
    ({"seed": 1.5}, r"seed is a whole number >= 0 .*got 1\.5"),
    ({"seed": 1, "workers": 0}, r"workers is the number of local processes, >= 1 .*got 0"),
    ({"seed": 1, "workers": -2}, r"workers is the number of local processes, >= 1 .*got -2"),
])
def test_sweep_refuses_a_negative_seed_and_fewer_than_one_worker_before_any_run(tmp_path, kwargs, match):
    with pytest.raises(SweepError, match=match):  # not all cores for 0, one for -2, NumPy's error for -1
        sweep("paper", 1, horizon=HORIZON, out=tmp_path / "s", progress=None, engine=ENGINE, **kwargs)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("target", ["file", "read-only folder"])
def test_sweep_out_that_cannot_take_the_table_is_a_clear_error_before_any_run(tmp_path, capsys, monkeypatch, target):
    out = tmp_path / "out"
    if target == "file":
        out.write_text("")
    else:
        out.mkdir()
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != out and real(p, mode, **kw))
    monkeypatch.setattr(rows_module, "run_draw", lambda *a: pytest.fail("no run for an --out that cannot be written"))
    assert main(["sweep", "paper", "--runs", "1", "--seed", "1", "--out", str(out), "--quiet"]) == 2
    text = one_error_line(capsys.readouterr().err)
    assert text == (f"--out {out}: is a file, not a folder; give a folder for the results." if target == "file" else
                    f"--out {out}: the folder is not writable; give a folder you can write.")


# ---- a resume never mixes rows made from other inputs


@pytest.fixture
def own_arm(tmp_path):
    """A scenario of the user's: the paper's arm as a URDF file beside it and a subtask law of theirs."""
    from rled_redundant.urdf import PAPER_3R, planar_arm_urdf

    (tmp_path / "arm.urdf").write_text(planar_arm_urdf(PAPER_3R))
    (tmp_path / "laws.py").write_text("import numpy as np\n\ndef still(q, v, known, p):\n"
                                      "    return np.zeros(q.size), np.zeros(q.size)\n")
    (tmp_path / "mine.toml").write_text('extends = "paper"\nname = "mine"\n[robot]\nurdf = "arm.urdf"\n'
                                        '[subtask]\nkind = "laws.py:still"\n[sweep]\ncontrollers = ["proposed"]\n')
    return tmp_path


def _sweep_mine(folder, seed=SEED):
    return sweep(folder / "mine.toml", 1, seed, horizon=HORIZON, out=folder / "out", workers=1, progress=None,
                 engine=ENGINE, resume=True)


@pytest.mark.parametrize("change, named", [
    (lambda d: (d / "arm.urdf").write_text((d / "arm.urdf").read_text().replace('value="2.6"', 'value="2.7"')),
     "the URDF's text"),
    (lambda d: (d / "laws.py").write_text((d / "laws.py").read_text() + "\n# edited\n"), r"law file .*laws\.py \(changed\)"),
    (lambda d: (d / "out" / METADATA_NAME).unlink(), r"its sweep\.json is missing"),
    (lambda d: (d / "out" / METADATA_NAME).write_text((d / "out" / METADATA_NAME).read_text().replace(
        '"version": "', '"version": "0.0.')), r"the toolkit's version \(0\.0\."),
], ids=["urdf", "law", "metadata-deleted", "version"])
@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_resume_refuses_rows_made_from_other_inputs_naming_what_differs(own_arm, change, named):
    first = _sweep_mine(own_arm)
    assert first.ran == 1
    again = sweep(own_arm / "mine.toml", 2, SEED, horizon=HORIZON, out=own_arm / "out", workers=1, progress=None,
                  engine=ENGINE, resume=True)
    assert again.ran == 1  # the same inputs: the missing draw only
    change(own_arm)
    with pytest.raises(SweepError, match=named):
        sweep(own_arm / "mine.toml", 3, SEED, horizon=HORIZON, out=own_arm / "out", workers=1, progress=None,
              engine=ENGINE, resume=True)
    assert len(read_csv(own_arm / "out" / CSV_NAME)[1]) == 2  # nothing appended


def test_a_resume_after_sweep_json_was_deleted_and_another_seed_is_refused(own_arm):
    _sweep_mine(own_arm)
    (own_arm / "out" / METADATA_NAME).unlink()
    with pytest.raises(SweepError, match="cannot be checked; start the sweep in another folder"):
        _sweep_mine(own_arm, seed=SEED + 5)


def test_two_sweeps_into_one_folder_never_mix(own_arm, held_by_another):
    """While one sweep holds its folder, a second one is refused at once, naming the first."""
    from rled_redundant.exceptions import OutputInUseError

    other = held_by_another(own_arm / "out", folder=True)
    with pytest.raises(OutputInUseError, match=rf"out is being written by pid {other.pid} .*another folder for this sweep"):
        _sweep_mine(own_arm)
    other.kill()
    other.wait()
    assert _sweep_mine(own_arm).ran == 1
