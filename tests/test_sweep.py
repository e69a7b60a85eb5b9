"""Monte Carlo sweeps: reproducible draws, the table whatever the workers, faults, resume, Dask, CLI."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

import numpy as np
import pytest

from rled_redundant import sweep as sweep_module
from rled_redundant.cli import main
from rled_redundant.scenario import build, load_scenario
from rled_redundant.sweep import CSV_NAME, PLOT_NAME, SweepError, build_draw, draw, read_csv, sweep

HORIZON = 0.05
RUNS = 4
SEED = 11


def table(out: Path) -> list[list[str]]:
    """The CSV's cells as written, wall time blanked (the one column allowed to differ)."""
    rows = list(csv.reader(io.StringIO((Path(out) / CSV_NAME).read_text())))
    k = rows[0].index("wall_time")
    for row in rows[1:]:
        row[k] = ""
    return rows


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return sweep("paper", RUNS, SEED, horizon=HORIZON, out=out, workers=1, progress=None), out


def test_two_workers_give_the_same_table_and_write_whole_rows_as_runs_finish(serial, tmp_path):
    seen = []

    def check(event):
        text = (tmp_path / CSV_NAME).read_text()
        lines = text.splitlines()
        assert text.endswith("\n") and len(lines) == 1 + event.done
        assert all(len(rec) == len(lines[0].split(",")) for rec in csv.reader(io.StringIO(text)))
        seen.append((event.row["draw"], event.row["controller"]))

    result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, workers=2, progress=check)
    assert sorted(seen) == sorted((d, c) for d in range(RUNS) for c in ("proposed", "baseline"))
    assert result.ran == 2 * RUNS and not result.missing
    assert table(tmp_path) == table(serial[1])
    assert (tmp_path / PLOT_NAME).stat().st_size > 0
    pq = pytest.importorskip("pyarrow.parquet")
    mine, theirs = pq.read_table(tmp_path / "sweep.parquet"), pq.read_table(serial[1] / "sweep.parquet")
    as_text = lambda t: {k: list(map(repr, v)) for k, v in t.drop(["wall_time"]).to_pydict().items()}  # noqa: E731
    assert as_text(mine) == as_text(theirs)  # repr: NaN equals NaN


def test_forkserver_workers_give_the_same_rows(serial, monkeypatch):
    # a parent with other threads (e.g. a Dask client) must not fork: its workers come from a forkserver
    monkeypatch.setattr(sweep_module.threading, "active_count", lambda: 2)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, progress=None)
    same = lambda rows: [repr([r[c] for c in result.columns if c != "wall_time"]) for r in rows]  # noqa: E731
    assert same(result.rows) == same(serial[0].rows[:4])


def test_rows_hold_the_drawn_parameters_within_the_paper_ranges(serial):
    result, _ = serial
    rows = result.rows
    assert [(r["draw"], r["controller"]) for r in rows] == [
        (d, c) for d in range(RUNS) for c in ("proposed", "baseline")]
    model = build(load_scenario("paper")).plant.model
    for row in rows:
        assert row["status"] == "completed" and row["final_time"] == pytest.approx(HORIZON)
        assert draw(load_scenario("paper").sweep, model, SEED, row["draw"]).columns() == {
            k: row[k] for k in draw(load_scenario("paper").sweep, model, SEED, 0).columns()}
        for link in ("link1", "link2", "link3"):
            assert 0.8 <= row[f"mass_{link}"] <= 1.2 and 0.8 <= row[f"inertia_{link}"] <= 1.2
        assert 0.0 <= row["payload"] <= 2.0
        for name in ("inductance", "resistance", "torque_constant", "back_emf_constant"):
            assert all(0.9 <= row[f"{name}_{j}"] <= 1.1 for j in (1, 2, 3))
        assert 0.5 <= row["torque_disturbance"] <= 1.5 and 0.5 <= row["voltage_disturbance"] <= 1.5
        metrics = ["rmse_1", "rmse_2", "rmse_subtask", *(f"peak_{s}_{j}" for s in ("current", "voltage")
                                                        for j in (1, 2, 3))]
        assert all(math.isfinite(row[k]) and row[k] >= 0 for k in metrics)
        assert math.isnan(row["peak_current_after_1s_1"])  # the runs end before 1 s
    assert len({r["payload"] for r in rows}) == RUNS  # both controllers of a draw meet the same plant
    assert result.survival() == {"proposed": (RUNS, RUNS), "baseline": (RUNS, RUNS)}


def test_a_draw_depends_on_seed_and_index_only():
    spec, model = load_scenario("paper").sweep, build(load_scenario("paper")).plant.model
    assert draw(spec, model, 3, 5) == draw(spec, model, 3, 5)
    assert draw(spec, model, 3, 5).columns() != draw(spec, model, 4, 5).columns()
    assert draw(spec, model, 3, 5).columns() != draw(spec, model, 3, 6).columns()


def test_the_truth_moves_and_the_controllers_knowledge_stays():
    scenario = load_scenario("paper")
    nominal = build(scenario)
    setup, d = build_draw(scenario, SEED, 2, "proposed")
    assert setup.known_model.urdf_text == nominal.known_model.urdf_text
    assert setup.plant.model.urdf_text != nominal.plant.model.urdf_text
    np.testing.assert_allclose(setup.plant.motors.resistance,
                               nominal.plant.motors.resistance * np.array(d.motors["resistance"]))
    np.testing.assert_allclose(setup.plant.torque_disturbance.cosine,
                               nominal.plant.torque_disturbance.cosine * d.torque_disturbance)
    q = setup.x0[:3]
    assert not np.allclose(setup.plant.model.mass_matrix(q), nominal.plant.model.mass_matrix(q))
    np.testing.assert_array_equal(setup.x0, nominal.x0)  # the same start: the inertials move no kinematics


def test_ranges_and_controllers_come_from_the_scenario_file(tmp_path):
    text = (Path(sweep_module.__file__).parent / "scenarios" / "paper.toml").read_text()
    text = text[: text.index("[sweep]")]  # paper.toml's own [sweep] (the defaults) is replaced
    path = tmp_path / "narrow.toml"
    path.write_text(text + '\n[sweep]\nmass = [1.0, 1.05]\npayload = 0.5\ncontrollers = ["baseline"]\n')
    result = sweep(path, 2, SEED, horizon=HORIZON, workers=1, progress=None)
    assert [(r["draw"], r["controller"]) for r in result.rows] == [(0, "baseline"), (1, "baseline")]
    assert all(r["payload"] == 0.5 and 1.0 <= r["mass_link1"] <= 1.05 for r in result.rows)
    # the other ranges keep their values: a draw takes the same uniform numbers whatever the ranges
    model = build(load_scenario("paper")).plant.model
    assert result.rows[1]["resistance_2"] == draw(load_scenario("paper").sweep, model, SEED, 1).motors["resistance"][1]


def test_a_diverging_run_or_an_exception_is_a_row_and_the_sweep_goes_on(monkeypatch):
    scenario = load_scenario("paper").replace(**{"simulation.max_task_error": 1e-6})
    result = sweep(scenario, 2, SEED, horizon=HORIZON, workers=1, progress=None)
    assert len(result.rows) == 4
    assert all(r["status"].startswith("diverged at t = ") and "task error" in r["status"] for r in result.rows)
    assert all(r["final_time"] < HORIZON for r in result.rows)

    real = sweep_module.simulate

    def flaky(*args, config, **kwargs):
        if config["sweep_draw"]["draw"] == 1:
            raise RuntimeError("boom,\nsecond line")
        return real(*args, config=config, **kwargs)

    monkeypatch.setattr(sweep_module, "simulate", flaky)
    rows = sweep("paper", 3, SEED, horizon=HORIZON, workers=1, progress=None).rows
    assert [r["status"] for r in rows if r["draw"] == 1] == ["error: RuntimeError: boom, second line"] * 2
    assert all(r["status"] == "completed" for r in rows if r["draw"] != 1)
    assert all(math.isnan(r["rmse_1"]) and r["payload"] > 0 for r in rows if r["draw"] == 1)


def test_a_lost_worker_is_retried_and_a_run_that_always_kills_one_is_reported(serial, tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_module.threading, "active_count", lambda: 1)  # fork: the workers see the patch
    real, marker = sweep_module.run_draw, tmp_path / "died"

    def dies_once(scenario, seed, index, controller):
        if (index, controller) == (1, "baseline") and not marker.exists():
            marker.touch()
            os._exit(1)
        return real(scenario, seed, index, controller)

    monkeypatch.setattr(sweep_module, "run_draw", dies_once)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, progress=None)
    assert marker.exists() and not result.missing
    same = lambda rows: [repr([r[c] for c in result.columns if c != "wall_time"]) for r in rows]  # noqa: E731
    assert same(result.rows) == same(serial[0].rows[:4])

    def always_dies(scenario, seed, index, controller):
        if (index, controller) == (1, "baseline"):
            os._exit(1)
        return real(scenario, seed, index, controller)

    monkeypatch.setattr(sweep_module, "run_draw", always_dies)
    result = sweep("paper", 2, SEED, horizon=HORIZON, workers=2, out=tmp_path / "out", progress=None)
    assert (1, "baseline") in result.missing and len(result.rows) + len(result.missing) == 4
    assert "BrokenProcessPool" in result.missing_reason
    assert len(read_csv(tmp_path / "out" / CSV_NAME)[1]) == len(result.rows)


def test_resume_runs_only_what_is_missing_and_gives_the_uninterrupted_table(serial, tmp_path):
    first = sweep("paper", 2, SEED, horizon=HORIZON, out=tmp_path, workers=2, progress=None)
    assert first.ran == 4
    with pytest.raises(SweepError, match="resume"):
        sweep("paper", 4, SEED, horizon=HORIZON, out=tmp_path, progress=None)
    with pytest.raises(SweepError, match="seed"):
        sweep("paper", 4, SEED + 1, horizon=HORIZON, out=tmp_path, resume=True, progress=None)
    with (tmp_path / CSV_NAME).open("a") as fh:  # an interruption in the middle of a line
        fh.write("2,proposed,11,1.0")
    ran = []
    result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, workers=2, resume=True,
                   progress=lambda e: ran.append((e.row["draw"], e.row["controller"])))
    assert sorted(ran) == [(2, "baseline"), (2, "proposed"), (3, "baseline"), (3, "proposed")]
    assert result.ran == 4 and len(result.rows) == 2 * RUNS
    assert table(tmp_path) == table(serial[1])
    columns, rows = read_csv(tmp_path / CSV_NAME)
    assert columns == result.columns and len(rows) == 2 * RUNS


def test_a_dask_cluster_gives_the_same_table(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        result = sweep("paper", RUNS, SEED, horizon=HORIZON, out=tmp_path, scheduler=cluster.scheduler_address,
                       progress=None)
    assert result.ran == 2 * RUNS and not result.missing
    assert table(tmp_path) == table(serial[1])


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sweep_module, "_CONNECT_TIMEOUT", 1.0)
    with pytest.raises(SweepError, match="Dask scheduler"):
        sweep("paper", 1, SEED, horizon=HORIZON, scheduler="tcp://127.0.0.1:1", progress=None)


def test_cli_sweep_writes_the_table_and_the_plot(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "paper", "--runs", "2", "--seed", "1", "--horizon", "0.05", "--out", str(out)]) == 0
    columns, rows = read_csv(out / CSV_NAME)
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"proposed", "baseline"}
    assert (out / PLOT_NAME).stat().st_size > 0
    assert "proposed: 2/2 runs completed" in capsys.readouterr().out
    assert main(["sweep", "paper", "--runs", "2", "--seed", "1", "--out", str(out)]) == 2  # exists, no --resume
