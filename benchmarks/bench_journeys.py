"""The journeys of issue #14, timed as a user walks them, this tree beside another (today's main).

    python benchmarks/bench_journeys.py --repo . --venv .venv [--old-repo ../baseline --old-venv ../venv-base]

Each journey runs the `rled-redundant` command of a tree in a subprocess, wall time measured
(best of ``--repeat`` where it repeats). Both trees get their own cache folder
(``RLED_REDUNDANT_CACHE``) under ``--work``; the old tree keeps its numba cache in its own
``__pycache__`` folders, as it always has.

- ``edit``: one token changed in one law (``* 1.0`` in eq. 35's ``weight_rate``), then
  ``run paper --horizon 2``, then (law edited again) the full 20 s ``run paper``. The file is
  restored afterwards, whatever happens.
- ``arm``: a new arm (xarm7 of example-robot-data, a 3-D circle, ``extends = "panda_circle"``):
  the first result of a 2 s run.
- ``steady``: ``run paper`` (20 s) with everything warm.
- ``sweep``: ``sweep paper --runs 6 --horizon 5 --workers 2`` warm: runs per minute.
- ``clone``: a fresh clone and the README's main command, install included (``--clone``; slow).

Prints a Markdown table and writes ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

LAW = "src/rled_redundant/adaptation.py"
LAW_OLD_PATTERN = r"return \(gamma \* basis\)\[:, None\] \* error"          # main at 470d0a9
LAW_NEW_PATTERN = r"return gamma \* \(np\.outer\(xi, s\) - sigma \* W\)"      # after #14


def timed(cmd: list[str], env: dict, cwd: Path, timeout: float = 3600) -> tuple[float, str]:
    started = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - started
    if done.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return wall, done.stdout + done.stderr


@contextmanager
def edited_law(repo: Path, count: int):
    """The law of eq. 35 with ``* 1.0`` appended ``count`` times (a new source each time)."""
    path = repo / LAW
    original = path.read_text()
    try:
        text = original
        for pattern in (LAW_NEW_PATTERN, LAW_OLD_PATTERN):
            if re.search(pattern, text):
                text = re.sub(pattern, lambda m: m.group(0) + " * 1.0" * count, text, count=1)
                break
        else:
            raise RuntimeError(f"eq. 35's return line not found in {path}")
        path.write_text(text)
        yield
    finally:
        path.write_text(original)


class Tree:
    def __init__(self, name: str, repo: Path, venv: Path, work: Path, new: bool):
        self.name, self.repo, self.venv, self.new = name, repo.resolve(), venv.resolve(), new
        self.cache = work / f"cache-{name}"
        self.out = work / f"out-{name}"
        self.env = {**os.environ, "RLED_REDUNDANT_CACHE": str(self.cache), "PATH": f"{self.venv / 'bin'}:{os.environ['PATH']}"}
        self.env.pop("RLED_REDUNDANT_BACKGROUND", None)

    def cli(self, *args: str) -> list[str]:
        return [str(self.venv / "bin" / "rled-redundant"), *args]

    def run(self, *args: str, timeout=3600) -> tuple[float, str]:
        extra = ["--force"] if self.new and args[0] == "run" else []
        return timed(self.cli(*args, "--out", str(self.out), *extra), self.env, self.repo, timeout)

    def wait_for_background(self, limit: float = 900.0) -> None:
        """Wait until no background preparation of this tree's cache is at work."""
        deadline = time.time() + limit
        while time.time() < deadline and any(self.cache.glob("compiled/*/lock")):
            time.sleep(2)


def journey_edit(tree: Tree) -> dict:
    out = {}
    with edited_law(tree.repo, 1):
        out["edit_then_2s_run"], _ = tree.run("run", "paper", "--horizon", "2", "--quiet")
    tree.wait_for_background()
    with edited_law(tree.repo, 2):
        out["edit_then_20s_run"], _ = tree.run("run", "paper", "--quiet")
    tree.wait_for_background()
    return out


XARM = """extends = "panda_circle"
name = "xarm7_circle"
[robot]
urdf = "xarm7"
tip_frame = "link7"
locked_joints = []
[controller]
K1 = [60.0, 60.0, 40.0, 40.0, 12.0, 12.0, 3.0]
[initial]
q_guess = [0.0, -0.3, 0.0, 0.6, 0.0, 0.9, 0.0]
"""


def journey_arm(tree: Tree, work: Path) -> dict:
    path = work / "xarm7_circle.toml"
    path.write_text(XARM)
    wall, text = tree.run("run", str(path), "--horizon", "2", "--quiet")
    tree.wait_for_background()
    return {"new_arm_2s_run": wall, "new_arm_status": text.strip().splitlines()[0][:160] if text.strip() else ""}


def journey_steady(tree: Tree, repeat: int) -> dict:
    if tree.new:
        timed(tree.cli("compile", "paper"), tree.env, tree.repo)
    else:
        timed(tree.cli("compile"), tree.env, tree.repo)
    tree.run("run", "paper", "--quiet")  # warm
    walls = [tree.run("run", "paper", "--quiet")[0] for _ in range(repeat)]
    return {"steady_20s_run": min(walls), "steady_20s_runs": walls}


def journey_sweep(tree: Tree, runs: int) -> dict:
    out = tree.out / "sweep"
    args = ["sweep", "paper", "--runs", str(runs), "--seed", "1", "--horizon", "5", "--workers", "2", "--quiet"]
    if tree.new:
        args += ["--engine", "compiled"]
    shutil.rmtree(out, ignore_errors=True)
    # warm: one draw first, which compiles both controllers' forms (new tree) outside the timing
    timed(tree.cli(*args[:2], "--runs", "1", *args[4:], "--out", str(out)), tree.env, tree.repo)
    shutil.rmtree(out, ignore_errors=True)
    wall, _ = timed(tree.cli(*args, "--out", str(out)), tree.env, tree.repo)
    return {"sweep_wall": wall, "sweep_runs_per_minute": 60.0 * 2 * runs / wall}


def journey_clone(tree: Tree, commit: str, work: Path) -> dict:
    where = Path(tempfile.mkdtemp(dir=work, prefix=f"clone-{tree.name}-"))
    subprocess.run(["git", "clone", "-q", str(tree.repo), str(where / "repo")], check=True)
    subprocess.run(["git", "-C", str(where / "repo"), "checkout", "-q", commit], check=True)
    readme = (where / "repo" / "README.md").read_text()
    command = next(line for line in readme.splitlines() if line.startswith("python -m venv") and "reproduce" in line)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env["RLED_REDUNDANT_CACHE"] = str(where / "cache")
    env.pop("RLED_REDUNDANT_BACKGROUND", None)
    started = time.perf_counter()
    done = subprocess.run(["bash", "-c", command], cwd=where / "repo", env=env, capture_output=True, text=True)
    wall = time.perf_counter() - started
    return {"fresh_clone_reproduce": wall, "clone_rc": done.returncode, "clone_tail": done.stdout[-400:]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repo", type=Path, default=Path("."), help="this tree (default: .)")
    parser.add_argument("--venv", type=Path, default=Path(".venv"), help="its virtual environment (default: .venv)")
    parser.add_argument("--old-repo", type=Path, help="the tree to compare with (today's main)")
    parser.add_argument("--old-venv", type=Path, help="its virtual environment")
    parser.add_argument("--work", type=Path, default=None, help="a folder for caches and outputs (default: a new one)")
    parser.add_argument("--journeys", default="edit,arm,steady,sweep", help="which (add clone for the fresh clone)")
    parser.add_argument("--repeat", type=int, default=5, help="repeats of the steady run (best is reported)")
    parser.add_argument("--sweep-runs", type=int, default=6, help="draws of the sweep journey")
    parser.add_argument("--clone-commit", default="HEAD", help="the commit of this tree to clone (default HEAD)")
    parser.add_argument("--old-clone-commit", default="470d0a9", help="the commit of the old tree to clone")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    work = (args.work or Path(tempfile.mkdtemp(prefix="rled-journeys-"))).resolve()
    work.mkdir(parents=True, exist_ok=True)
    trees = [Tree("new", args.repo, args.venv, work, True)]
    if args.old_repo:
        trees.append(Tree("old", args.old_repo, args.old_venv, work, False))
    journeys = args.journeys.split(",")
    figures: dict[str, dict] = {t.name: {} for t in trees}
    for tree in trees:
        for journey in journeys:
            print(f"[{tree.name}] {journey} …", file=sys.stderr, flush=True)
            if journey == "edit":
                figures[tree.name].update(journey_edit(tree))
            elif journey == "arm":
                figures[tree.name].update(journey_arm(tree, work))
            elif journey == "steady":
                figures[tree.name].update(journey_steady(tree, args.repeat))
            elif journey == "sweep":
                figures[tree.name].update(journey_sweep(tree, args.sweep_runs))
            elif journey == "clone":
                commit = args.clone_commit if tree.new else args.old_clone_commit
                figures[tree.name].update(journey_clone(tree, commit, work))
            print(f"    {json.dumps(figures[tree.name])}", file=sys.stderr, flush=True)
    keys = [k for k in figures["new"] if isinstance(figures["new"][k], float)]
    print("| journey | " + " | ".join(t.name for t in trees) + " |")
    print("|---|" + "---|" * len(trees))
    for key in keys:
        print(f"| {key} | " + " | ".join(f"{figures[t.name].get(key, float('nan')):.1f}" for t in trees) + " |")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
