"""Regenerate tests/data/reference_runs.npz: short runs of the paper scenario that
tests/test_regression.py compares against to 1e-12 (speed work must not change results).

    python tests/make_reference_runs.py

Only rerun this when a change of results is intended, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rled_redundant.scenario import paper_scenario, run

CASES = {
    "g1_proposed": ("g1", "proposed"),
    "g2_proposed": ("g2", "proposed"),
    "g3_baseline": ("g3", "baseline"),
}
HORIZON = 0.3
SIGNALS = ("q", "v", "I", "U", "e", "e_N", "I_d")


def reference_runs() -> dict[str, np.ndarray]:
    out = {}
    for key, (case, controller) in CASES.items():
        res = run(paper_scenario(case, controller).replace(**{"simulation.horizon": HORIZON}))
        for name in SIGNALS:
            if name in res:
                out[f"{key}__{name}"] = res[name]
    return out


if __name__ == "__main__":
    path = Path(__file__).parent / "data" / "reference_runs.npz"
    np.savez_compressed(path, **reference_runs())
    print(f"wrote {path}")
