"""Evidence for docs/paper-fidelity.md: the paper scenario with each departure switched
off (or each open choice changed) one at a time, and what happens.

    python examples/paper_variants.py --out out/variants [--horizon 20] [--jobs 2]

Prints a Markdown table (L²[e] per coordinate, peak |I| and |U| per joint, how the run
ended) and writes it to OUT/variants.md, with each run's results in OUT/.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from rled_redundant import metrics
from rled_redundant.adaptation import Modifications
from rled_redundant.model import GRAVITY_IN_PLANE
from rled_redundant.scenario import paper_scenario, run


def variants(horizon: float) -> dict[str, object]:
    base = paper_scenario("g1").replace(**{"simulation.horizon": horizon})
    literal = paper_scenario("g1", variant="literal").replace(**{"simulation.horizon": horizon})
    return {
        "reproduction (paper.toml)": base,
        "literal text (no δ floors, no current feedforward)": literal,
        "literal text, start at rest 5 cm off the path": literal.replace(**{"initial.kind": "rest_offset"}),
        "literal text, L = 5 mH": literal.replace(**{"motors.inductance": 0.005}),
        "δ floors only (no current feedforward)": base.replace(**{"controller.feedforward": "none"}),
        "current feedforward only (δ, δ₁ → 0)": base.replace(**{"controller.modifications": Modifications()}),
        "feedforward from the known model's predicted motion": base.replace(**{"controller.feedforward": "model"}),
        "reproduction, gravity in the plane of motion": base.replace(**{"robot.gravity": GRAVITY_IN_PLANE}),
        "reproduction, start at rest 5 cm off the path": base.replace(**{"initial.kind": "rest_offset"}),
        "reproduction, case 3 as the gradient of eq. 49": base.replace(**{"subtask.kind": "case3_gradient"}),
        "reproduction, case 3 as printed": base.replace(**{"subtask.kind": "case3_text"}),
        "baseline on the RLED plant": paper_scenario("g1", "baseline").replace(**{"simulation.horizon": horizon}),
        "baseline on the RLED plant, L = 5 mH": paper_scenario("g1", "baseline").replace(
            **{"simulation.horizon": horizon, "motors.inductance": 0.005}),
        "reproduction, wide networks (σ = 3, raw inputs)": base.replace(
            **{"controller.network.width": 3.0, "controller.current_network.width": 3.0}),
        "baseline on the torque-driven plant": paper_scenario("g1", "baseline").replace(
            **{"simulation.horizon": horizon, "controller.baseline_plant": "torque"}),
    }


def _run(item):
    label, scenario = item
    res = run(scenario)
    s = metrics.summary(res)
    late = res.t >= 1.0
    peaks_late = {k: (abs(res[k][late]).max(axis=0).tolist() if k in res and late.any() else [])
                  for k in ("I", "U")}
    nn = float(abs(res["nn"]).max()) if "nn" in res else None
    return label, {**s, "peak_current_after_1s": peaks_late["I"], "peak_voltage_after_1s": peaks_late["U"],
                   "nn_max": nn, "wall_time": res.wall_time}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/variants")
    parser.add_argument("--horizon", type=float, default=20.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", nargs="*", help="labels (substrings) to run")
    args = parser.parse_args(argv)
    items = list(variants(args.horizon).items())
    if args.only:
        items = [(k, v) for k, v in items if any(o in k for o in args.only)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(_run, items))
    fmt = lambda xs, p: "(" + ", ".join(f"{x:.{p}f}" for x in xs) + ")"  # noqa: E731
    lines = ["| variant | L²[e] [m] | peak I [A] | peak U [V] | peak U after 1 s [V] | ‖Ŵᵀξ‖max | ended |",
             "|---|---|---|---|---|---|---|"]
    for label, s in rows:
        lines.append(f"| {label} | {fmt(s['rmse'], 4)} | {fmt(s['peak_current'], 2)} | {fmt(s['peak_voltage'], 0)} "
                     f"| {fmt(s['peak_voltage_after_1s'], 0)} | {s['nn_max']:.1e} | {s['status']} |")
    table = "\n".join(lines)
    print(table)
    (out / "variants.md").write_text(table + "\n")
    (out / "variants.json").write_text(json.dumps(dict(rows), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
