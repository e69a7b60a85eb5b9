"""Reproduce the paper's section 7 from Python: three cases, proposed vs baseline.

    python examples/paper_reproduction.py --out out/reproduction [--horizon 20] [--engine interpreted]

The same as `rled-redundant reproduce`; writes Tables 2-3 (CSV), Figures 4-9, summary.json
and each run's results file, and prints the tables beside the paper's.
"""

from __future__ import annotations

import argparse

from rled_redundant.reproduction import reproduce


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/reproduction", help="output folder (default: %(default)s)")
    parser.add_argument("--horizon", type=float, default=None, help="final time [s] (default: the scenario's 20 s)")
    parser.add_argument("--variant", default="reproduction", choices=["reproduction", "literal"],
                        help="paper.toml with its documented departures, or the laws as printed (default: %(default)s)")
    parser.add_argument("--start", default="on_path", choices=["on_path", "rest_on_path", "rest_offset"],
                        help="where the arm starts (default: %(default)s)")
    parser.add_argument("--jobs", type=int, default=None, help="parallel processes (default: every core)")
    parser.add_argument("--engine", default="auto", choices=["auto", "interpreted", "compiled"],
                        help="the engine's path for every run (default: %(default)s)")
    args = parser.parse_args(argv)
    records = reproduce(args.out, horizon=args.horizon, variant=args.variant, start=args.start, jobs=args.jobs,
                        engine=args.engine)
    return 0 if all(r.results.completed for r in records if r.controller == "proposed") else 1


if __name__ == "__main__":
    raise SystemExit(main())
