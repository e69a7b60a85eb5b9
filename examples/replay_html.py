"""A run as one self-contained HTML page that plays the robot's motion in any web browser.

With ``--results FILE`` it replays a ``.npz`` saved by ``Results.save`` (for instance by
``rled-redundant run``). Without it, it first runs a scenario (default: the paper's case g1
with the proposed controller, ``--scenario`` for another shipped one or a file) for
``--horizon`` seconds and saves that run to ``OUT/<name>.npz`` too; the page draws the
desired path z_d and the tip's path z. The page is ``OUT/replay.html``; open it as
``replay.html?t=1.5`` to hold the robot at t = 1.5 s.

    python examples/replay_html.py --out out/ --horizon 3
    python examples/replay_html.py --scenario panda_circle --out out/ --horizon 2
    python examples/replay_html.py --results out/run.npz --out out/ --speed 0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from rled_redundant.replay import export_html
from rled_redundant.results import Results
from rled_redundant.scenario import load_scenario, paper_scenario, run


def simulated(scenario: str, horizon: float, engine: str) -> Results:
    """``scenario`` (``paper``: case g1, proposed) run for ``horizon`` [s]."""
    base = paper_scenario("g1") if scenario == "paper" else load_scenario(scenario)
    return run(base.replace(**{"simulation.horizon": horizon}), engine=engine)


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, help="a .npz saved by Results.save (default: run --scenario)")
    parser.add_argument("--scenario", default="paper", help="without --results: the scenario to run (default: paper)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for replay.html (default: out)")
    parser.add_argument("--horizon", type=float, default=3.0, help="without --results: simulated time [s] (default: 3)")
    parser.add_argument("--engine", default="auto", choices=["auto", "interpreted", "compiled"],
                        help="without --results: the engine's path (default: auto)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, × real time (default: 1)")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second of the page (default: 30)")
    args = parser.parse_args(argv)

    if args.results is not None:
        results = Results.load(args.results)
    else:
        results = simulated(args.scenario, args.horizon, args.engine)
        name = results.config["scenario"].get("name", "run")
        saved = results.save(args.out / f"{name}.npz")
        print(f"{name}: {results.status} at t = {results.final_time:.3g} s; run saved to {saved}")
    path = export_html(results, args.out / "replay.html", fps=args.fps, speed=args.speed)
    print(f"replay of {results.final_time:.3g} s in {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return path


if __name__ == "__main__":
    main()
