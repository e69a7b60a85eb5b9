"""``python -m rled_redundant.accel SPEC.json``: make the compiled form of a scenario in the
background (started by :func:`rled_redundant.accel.prepare_in_background`)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    spec_path = Path(argv[0])
    where = spec_path.parent
    try:
        os.nice(10)  # leave the foreground run its core
    except OSError:
        pass
    try:
        from . import compile as compile_form
        from ..scenario import Scenario, build

        spec = json.loads(spec_path.read_text())
        setup = build(Scenario(spec["scenario"], spec.get("source")))
        compile_form(setup.composition, setup.scenario.simulation, log=lambda line: print(line, flush=True))
        return 0
    except Exception as exc:  # noqa: BLE001 — reported in the folder, for the next run to say
        print(f"failed: {type(exc).__name__}: {exc}", flush=True)
        if not (where / "failed.txt").exists():
            (where / "failed.txt").write_text(f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        return 1
    finally:
        (where / "lock").unlink(missing_ok=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
