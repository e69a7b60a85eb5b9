"""Reproduce the paper's section 7 from Python: three cases, proposed vs baseline.

    python examples/paper_reproduction.py --out out/reproduction [--horizon 20]

The same as `rled-redundant reproduce`; writes Tables 2-3 (CSV), Figures 4-9, summary.json
and each run's results file, and prints the tables beside the paper's.
"""

from __future__ import annotations

import argparse

from rled_redundant.reproduction import reproduce


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/reproduction")
    parser.add_argument("--horizon", type=float, default=None, help="final time [s] (default 20)")
    parser.add_argument("--start", default="on_path", choices=["on_path", "rest_offset"])
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    records = reproduce(args.out, horizon=args.horizon, start=args.start, jobs=args.jobs)
    return 0 if all(r.results.completed for r in records if r.controller == "proposed") else 1


if __name__ == "__main__":
    raise SystemExit(main())
