"""Results do not change under refactoring or speed work: short runs of the paper scenario
against runs stored before (tests/data/reference_runs.npz, made by make_reference_runs.py)."""

from pathlib import Path

import numpy as np
import pytest

from make_reference_runs import CASES, HORIZON, SIGNALS  # noqa: E402  (tests/ is on sys.path)
from rled_redundant.scenario import paper_scenario, run

STORED = np.load(Path(__file__).parent / "data" / "reference_runs.npz")


@pytest.mark.parametrize("key", list(CASES))
def test_short_paper_runs_match_the_stored_reference(key):
    case, controller = CASES[key]
    res = run(paper_scenario(case, controller).replace(**{"simulation.horizon": HORIZON}))
    checked = 0
    for name in SIGNALS:
        stored_key = f"{key}__{name}"
        if stored_key not in STORED.files:
            continue
        ref = STORED[stored_key]
        assert res[name].shape == ref.shape
        scale = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(res[name], ref, rtol=0, atol=1e-12 * scale, err_msg=f"{key}: {name}")
        checked += 1
    assert checked >= 5
