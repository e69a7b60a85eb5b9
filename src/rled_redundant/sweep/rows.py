"""One row of a sweep: a draw run with a controller, measured and judged."""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path

from .. import metrics
from ..engine.simulate import simulate
from ..runs.board import reporter
from ..runs.tables import one_line
from ..scenario import Scenario, judge_run
from .draws import build_draw

__all__ = ["run_draw", "run_task", "metric_columns", "table_columns"]


def metric_columns(m: int, n: int) -> list[str]:
    peaks = ("peak_current", "peak_voltage", "peak_current_after_1s", "peak_voltage_after_1s")
    return [f"l2_e_{i + 1}" for i in range(m)] + ["l2_e_N"] + [f"{p}_{j + 1}" for p in peaks for j in range(n)]


def table_columns(draw_columns: Iterable[str], m: int, n: int) -> list[str]:
    return ["draw", "controller", "seed", *draw_columns, *metric_columns(m, n), "final_time", "wall_time", "status",
            "verdict", "verdict_soundness", "verdict_control", "verdict_reasons"]


def run_draw(scenario: Scenario | dict | str | Path, seed: int, index: int, controller: str,
             engine: str = "interpreted") -> dict:
    """One row of a sweep: draw ``index`` of ``seed`` run with ``controller`` on ``engine``.

    Never raises for a run: a diverging run has the engine's status, any exception becomes
    ``status = "error: <type>: <message>"`` with the columns it did not reach NaN."""
    started = time.perf_counter()
    row: dict = {"draw": int(index), "controller": controller, "seed": int(seed)}
    try:
        setup, d = build_draw(scenario, seed, index, controller)
        row.update(d.columns())
        # (to a board the parent made, if any; the row reads no signal derived after the run)
        results = simulate(setup.system, setup.scenario.simulation, config=setup.config, engine=engine,
                           progress=reporter((int(index), controller)), derive=False)
        values = {"l2_e": metrics.l2_per_coordinate(results), "peak_current": metrics.peak(results, "I"),
                  "peak_voltage": metrics.peak(results, "U"),
                  "peak_current_after_1s": metrics.peak(results, "I", 1.0),
                  "peak_voltage_after_1s": metrics.peak(results, "U", 1.0)}
        for key, vals in values.items():
            row.update({f"{key}_{i + 1}": float(v) for i, v in enumerate(vals)})
        row["l2_e_N"] = float(metrics.l2_subtask(results))
        row["final_time"] = results.final_time
        row["status"] = one_line(results.status)
        verdict = judge_run(setup, results, engine=results.config.get("engine", engine))
        row["verdict"] = verdict.level                 # valid, valid with warnings, invalid, diverged
        row["verdict_soundness"] = verdict.part("soundness")  # sound, sound with warnings, not sound
        row["verdict_control"] = verdict.part("control")      # good, good with warnings, poor, not judged
        row["verdict_reasons"] = ";".join(dict.fromkeys(r.code for r in verdict.reasons if r.severity != "note"))
    except Exception as exc:  # noqa: BLE001 — one run must never stop the sweep
        row["status"] = one_line(f"error: {type(exc).__name__}: {exc}")
        row.setdefault("verdict", "invalid")
        row.setdefault("verdict_soundness", "not sound")
        row.setdefault("verdict_control", "not judged")
        row.setdefault("verdict_reasons", "error")
    row["wall_time"] = time.perf_counter() - started
    return row


def run_task(args: tuple) -> dict:
    return run_draw(*args)
