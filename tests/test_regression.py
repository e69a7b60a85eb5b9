"""Results do not change under refactoring or speed work: short runs of the paper scenario
against runs stored before (tests/data/reference_runs.npz, made by make_reference_runs.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blas_kernels import VARIABLE, x86_flags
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


# The paper's short runs in a fresh process whose NumPy runs the OpenBLAS kernels given in
# OPENBLAS_CORETYPE: every signal and the start, saved, and the kernels NumPy really ran.
_UNDER_KERNELS = r"""
import json, sys
import numpy as np
from blas_kernels import numpy_openblas_core
from make_reference_runs import CASES
from rled_redundant.scenario import build, paper_scenario, run
saved = {}
for key, (case, controller) in CASES.items():
    scenario = paper_scenario(case, controller).replace(**{"simulation.horizon": 0.1})
    saved[f"{key}__x0"] = build(scenario).x0
    results = run(scenario)
    saved.update({f"{key}__{name}": np.asarray(value) for name, value in results.signals.items()})
np.savez(sys.argv[1], **saved)
print(json.dumps({"core": numpy_openblas_core()}))
"""


def test_runs_do_not_depend_on_the_blas_kernels(tmp_path):
    """OpenBLAS's kernels round by processor (SkylakeX's on AVX-512 machines otherwise than
    Haswell's): the start (inverse kinematics) and the run are compiled arithmetic, so the
    paper's runs are the same to the bit under every kernel this processor can run."""
    flags = x86_flags()
    kernels = [core for core, needs in (("Nehalem", {"sse4_2"}), ("Haswell", {"avx2", "fma"}),
                                        ("SkylakeX", {"avx512f", "avx512dq", "avx512bw", "avx512vl"}))
               if flags and needs <= flags]
    if len(kernels) < 2:
        pytest.skip("needs an x86-64 processor that runs two of OpenBLAS's kernel sets")
    here = Path(__file__).parent
    runs = {}
    for core in kernels:
        out = tmp_path / f"{core}.npz"
        env = {**os.environ, VARIABLE: core, "PYTHONPATH": os.pathsep.join(filter(None, [
            str(here), os.environ.get("PYTHONPATH", "")]))}
        done = subprocess.run([sys.executable, "-c", _UNDER_KERNELS, str(out)], capture_output=True, text=True,
                              env=env, timeout=900)
        assert done.returncode == 0, done.stderr[-3000:]
        assert json.loads(done.stdout.strip().splitlines()[-1])["core"] == core  # the kernels asked for ran
        runs[core] = np.load(out)
    first, *others = kernels
    assert len(runs[first].files) > 3 * 10
    for core in others:
        assert sorted(runs[core].files) == sorted(runs[first].files)
        for name in runs[first].files:
            assert np.array_equal(runs[core][name], runs[first][name], equal_nan=True), (core, name)
