"""The reproduction of the paper's section 7: three cases × two controllers, Tables 2 and 3
beside the paper's, Figures 4–9, a summary and every run's results file."""

from __future__ import annotations

import csv
import json
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import metrics
from .results import COMPLETED, Results
from .scenario import PAPER_CASES, Scenario, paper_scenario, run

__all__ = ["PAPER_TABLE3", "PAPER_TABLE2", "reproduce", "RunRecord", "table3_rows", "table2_rows",
           "format_table2", "format_table3", "write_outputs", "scenarios_for"]

#: Table 3: L²[e(1)], L²[e(2)] (eq. 50) for the proposed controller and Rani & Kumar 2016 [m].
PAPER_TABLE3 = {
    "g1": {"proposed": (0.0354, 0.0323), "baseline": (0.5849, 0.8532)},
    "g2": {"proposed": (0.0263, 0.0222), "baseline": (0.7483, 1.1624)},
    "g3": {"proposed": (0.0298, 0.0279), "baseline": (0.6997, 1.0503)},
}
#: Table 2: peak current [A] and voltage [V] per link for the proposed controller.
PAPER_TABLE2 = {
    "g1": {"current": (5.9, 1.8, 2.0), "voltage": (70.0, 60.0, 65.0)},
    "g2": {"current": (5.9, 1.8, 2.0), "voltage": (60.0, 40.0, 35.0)},
    "g3": {"current": (5.7, 1.6, 2.2), "voltage": (75.0, 50.0, 40.0)},
}
CONTROLLERS = ("proposed", "baseline")
#: The baseline also runs on the torque-driven arm it was designed for: what ignoring the motors costs.
TORQUE_PLANT_BASELINE = "baseline_torque"


@dataclass
class RunRecord:
    case: str
    controller: str
    results: Results
    path: Path | None = None

    def summary(self) -> dict:
        return {"case": self.case, "controller": self.controller, **metrics.summary(self.results)}


def _one(args) -> tuple[str, str, Results]:
    case, controller, scenario, engine = args
    return case, controller, run(scenario, engine=engine)


def scenarios_for(horizon: float | None = None, *, variant: str = "reproduction", start: str = "on_path",
                  cases=tuple(PAPER_CASES), controllers=CONTROLLERS) -> list[tuple[str, str, Scenario]]:
    out = []
    for case in cases:
        for controller in controllers:
            if controller == TORQUE_PLANT_BASELINE:
                s = paper_scenario(case, "baseline", variant=variant, start=start).replace(
                    **{"controller.baseline_plant": "torque", "name": f"paper-{case}-baseline-torque-plant"})
            else:
                s = paper_scenario(case, controller, variant=variant, start=start)
            if horizon is not None:
                s = s.replace(**{"simulation.horizon": float(horizon)})
            out.append((case, controller, s))
    return out


def _engine(todo, engine: str) -> str:
    """One engine for every run, so that the tables do not depend on what is compiled when:
    "auto" is compiled when every run's compiled form is ready, else interpreted."""
    if engine != "auto":
        return engine
    from . import accel
    from .scenario import build

    ready = all(accel.status(build(s).composition) == "ready" for _, _, s in todo)
    return "compiled" if ready else "interpreted"


def reproduce(out_dir: str | Path, *, horizon: float | None = None, variant: str = "reproduction",
              start: str = "on_path", jobs: int | None = None, engine: str = "auto",
              progress: Callable[[str], None] | None = print) -> list[RunRecord]:
    """Run every case and controller, write tables, figures, summary and results files."""
    out = Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    todo = scenarios_for(horizon, variant=variant, start=start)
    todo += scenarios_for(horizon, variant=variant, start=start, controllers=(TORQUE_PLANT_BASELINE,))
    engine = _engine(todo, engine)
    todo = [(*item, engine) for item in todo]
    jobs = jobs or min(len(todo), os.cpu_count() or 1)
    records: list[RunRecord] = []
    say = progress or (lambda _msg: None)
    say(f"running {len(todo)} simulations ({variant}, start {start}, {engine} engine) on {jobs} process(es); "
        f"each line below is a finished run…")
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for done, (case, controller, res) in enumerate(pool.map(_one, todo), start=1):
                records.append(_save(out, case, controller, res))
                say(_progress_line(done, len(todo), records[-1]))
    else:
        for done, item in enumerate(todo, start=1):
            case, controller, res = _one(item)
            records.append(_save(out, case, controller, res))
            say(_progress_line(done, len(todo), records[-1]))
    write_outputs(out, records)
    say("")
    say(format_table3(records))
    say("")
    say(format_table2(records))
    return records


def _progress_line(done, total, rec: RunRecord) -> str:
    s = rec.summary()
    l2 = ", ".join(f"{x:.4f}" for x in s["l2_e"])
    return f"[{done}/{total}] {rec.case} {rec.controller:8s} L²[e] = ({l2}) m  {s['status']}  ({s['wall_time']:.1f} s)"


def _save(out: Path, case: str, controller: str, res: Results) -> RunRecord:
    path = res.save(out / "runs" / f"{case}_{controller}.npz")
    return RunRecord(case, controller, res, path)


def table3_rows(records: list[RunRecord]) -> list[dict]:
    by = {(r.case, r.controller): r.summary() for r in records}
    rows = []
    for case in PAPER_CASES:
        row = {"case": case}
        for ctrl in CONTROLLERS:
            s = by.get((case, ctrl))
            for i in range(2):
                row[f"{ctrl}_e{i + 1}_ours"] = None if s is None else s["l2_e"][i]
                row[f"{ctrl}_e{i + 1}_paper"] = PAPER_TABLE3[case][ctrl][i]
        p, b = by.get((case, "proposed")), by.get((case, "baseline"))
        row["baseline_over_proposed_e1"] = None if not (p and b) else b["l2_e"][0] / p["l2_e"][0]
        row["baseline_over_proposed_e2"] = None if not (p and b) else b["l2_e"][1] / p["l2_e"][1]
        bt = by.get((case, TORQUE_PLANT_BASELINE))
        for i in range(2):
            row[f"baseline_torque_plant_e{i + 1}_ours"] = None if bt is None else bt["l2_e"][i]
        row["proposed_status"] = None if p is None else p["status"]
        row["baseline_status"] = None if b is None else b["status"]
        row["baseline_torque_plant_status"] = None if bt is None else bt["status"]
        rows.append(row)
    return rows


def table2_rows(records: list[RunRecord]) -> list[dict]:
    by = {(r.case, r.controller): r.summary() for r in records}
    rows = []
    for link in range(3):
        row = {"link": link + 1}
        for case in PAPER_CASES:
            s = by.get((case, "proposed"))
            row[f"{case}_current_ours"] = None if s is None else s["peak_current"][link]
            row[f"{case}_current_paper"] = PAPER_TABLE2[case]["current"][link]
            row[f"{case}_voltage_ours"] = None if s is None else s["peak_voltage"][link]
            row[f"{case}_voltage_paper"] = PAPER_TABLE2[case]["voltage"][link]
            late_i = None if s is None or not s["peak_current_after_1s"] else s["peak_current_after_1s"][link]
            late_u = None if s is None or not s["peak_voltage_after_1s"] else s["peak_voltage_after_1s"][link]
            row[f"{case}_current_after_1s_ours"] = late_i
            row[f"{case}_voltage_after_1s_ours"] = late_u
        rows.append(row)
    return rows


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def write_outputs(out: Path, records: list[RunRecord]) -> None:
    from .plots import actuator_figure, tracking_figure
    import matplotlib.pyplot as plt

    _write_csv(out / "table3.csv", table3_rows(records))
    _write_csv(out / "table2.csv", table2_rows(records))
    (out / "summary.json").write_text(json.dumps([r.summary() for r in records if r.controller in CONTROLLERS], indent=2))
    by = {(r.case, r.controller): r.results for r in records}
    for k, case in enumerate(PAPER_CASES):
        prop = by.get((case, "proposed"))
        if prop is None:
            continue
        fig = tracking_figure(prop, f"Figure {4 + k}: proposed controller, case {case}", baseline=by.get((case, "baseline")))
        fig.savefig(out / f"fig{4 + k}.png", dpi=110)
        plt.close(fig)
        fig = actuator_figure(prop, f"Figure {7 + k}: proposed controller, case {case}")
        fig.savefig(out / f"fig{7 + k}.png", dpi=110)
        plt.close(fig)


def format_table3(records: list[RunRecord]) -> str:
    lines = ["Table 3: L2[e] (eq. 50) [m], ours vs paper",
             f"{'case':5s} {'proposed e1':>23s} {'baseline e1':>23s} {'proposed e2':>23s} {'baseline e2':>23s}"]
    stopped = {}  # (case, controller) → status of the runs that ended before the horizon

    def mark(row, ctrl, status_key):
        status = row[status_key]
        if status is None or status == COMPLETED:
            return ""
        stopped[(row["case"], ctrl)] = status
        return "*"

    for row in table3_rows(records):
        cells = []
        for i in (1, 2):
            for ctrl in CONTROLLERS:
                ours = row[f"{ctrl}_e{i}_ours"]
                star = mark(row, ctrl, f"{ctrl}_status")
                cells.append(f"{'—' if ours is None else f'{ours:.4f}{star}':>10s} (paper {row[f'{ctrl}_e{i}_paper']:.4f})")
        lines.append(f"{row['case']:5s} {cells[0]:>23s} {cells[1]:>23s} {cells[2]:>23s} {cells[3]:>23s}")
    torque = [row for row in table3_rows(records) if row["baseline_torque_plant_e1_ours"] is not None]
    if torque:
        lines.append("baseline on the torque-driven arm it was designed for (no motors): " + "; ".join(
            f"{row['case']} ({row['baseline_torque_plant_e1_ours']:.4f}, {row['baseline_torque_plant_e2_ours']:.4f})"
            f"{mark(row, TORQUE_PLANT_BASELINE, 'baseline_torque_plant_status')}"
            for row in torque))
    for (case, ctrl), status in stopped.items():
        lines.append(f"* {case} {ctrl}: {status} (L2[e] over the part it ran)")
    return "\n".join(lines)


def format_table2(records: list[RunRecord]) -> str:
    lines = ["Table 2: peak |I| [A] and |U| [V] of the proposed controller, ours (paper); "
             "in brackets [ ] our peaks after the first second"]
    header = "link " + "".join(f"{case + ' current':>24s}{case + ' voltage':>20s}" for case in PAPER_CASES)
    lines.append(header)
    for row in table2_rows(records):
        cells = ""
        for case in PAPER_CASES:
            c, v = row[f"{case}_current_ours"], row[f"{case}_voltage_ours"]
            cl, vl = row[f"{case}_current_after_1s_ours"], row[f"{case}_voltage_after_1s_ours"]
            cells += f"{'—' if c is None else f'{c:.2f}':>7s} [{'—' if cl is None else f'{cl:.2f}'}] ({row[f'{case}_current_paper']:.1f})  "
            cells += f"{'—' if v is None else f'{v:.0f}':>6s} [{'—' if vl is None else f'{vl:.0f}'}] ({row[f'{case}_voltage_paper']:.0f})  "
        lines.append(f"{row['link']:<5d}{cells}")
    return "\n".join(lines)
