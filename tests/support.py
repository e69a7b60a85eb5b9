"""Helpers of the tests that start processes of their own (a kill, a terminal's Ctrl-C, a
server's sockets: they read /proc, Linux), read a command's one error line, or a user law's
refusal."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from rled_redundant.exceptions import LawError
from rled_redundant.scenario import build, load_scenario
from rled_redundant.urdf import PAPER_3R, PlanarArmSpec, planar_arm_urdf, write_planar_arm

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def processes() -> dict[int, tuple[int, str]]:
    """pid → (parent pid, state letter) of every process, from /proc."""
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                text = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            out[int(entry)] = (int(fields[1]), fields[0])
    return out


def descendants(pid: int) -> set[int]:
    table = processes()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, (parent, _) in table.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids) -> set[int]:
    """Those of ``pids`` still running (a zombie has ended: nobody here reaps orphans)."""
    table = processes()
    return {p for p in pids if p in table and table[p][1] not in "ZX"}


def wait_until(condition, timeout: float, step: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(step)
    return condition()


def kill_all(pids) -> None:
    for pid in alive(pids):  # only processes this test started
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def python(code: str) -> subprocess.Popen:
    """``python -c code``, its output dropped (a pipe would be held open by the processes it starts)."""
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def one_error_line(err: str) -> str:
    """The message of a command that failed: one line, ``rled-redundant: error: …``, no traceback."""
    assert err.startswith("rled-redundant: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err[len("rled-redundant: error: "):].strip()


def massless_tip_urdf(tmp_path: Path) -> Path:
    """The paper arm without payload, its last link of zero mass and zero inertia."""
    text = planar_arm_urdf(replace(PAPER_3R, payload_mass=0.0))
    start = text.index('<link name="link3">')
    end = text.index("</inertial>", start)
    block = re.sub(r'<mass value="[^"]*"/>', '<mass value="0.0"/>', text[start:end])
    block = re.sub(r'(i[xyz]{2})="[^"]*"', r'\1="0.0"', block)
    path = tmp_path / "massless_tip.urdf"
    path.write_text(text[:start] + block + text[end:])
    return path


def central_difference(f, x: float, h: float = 1e-5):
    """df/dx at ``x``, fourth order."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


def turning_pose_values():
    """A pose reference that moves on a tilted circle and turns the hand."""
    from rled_redundant.reference import CircleSpec, OrientationSpec, PoseValues, circle_values, orientation_values

    circle = CircleSpec(center=(0.3, 0.1, 0.5), radius=0.1, frequency=0.25, normal=(1.0, 0.0, 1.0))
    orientation = OrientationSpec(orientation=(math.pi, 0.1, 0.3), rotation_axis=(0.2, -1.0, 0.5),
                                  rotation_rate=0.1, rotation_amplitude=0.3, rotation_frequency=0.2)
    return PoseValues(position=circle_values(circle), orientation=orientation_values(orientation, None))


def refused(path: Path, error=LawError) -> str:
    """The one-line message with which building the scenario at ``path`` is refused."""
    with pytest.raises(error) as caught:
        build(load_scenario(path))
    message = str(caught.value)
    assert "\n" not in message and "Traceback" not in message
    return message


def line_of(text: str, path: Path) -> int:
    """The number of the first line of ``path`` holding ``text``."""
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def planar_scenario(tmp_path: Path, spec: PlanarArmSpec, body: str):
    """A scenario extending ``paper`` on the planar arm ``spec`` (its URDF written beside it), with
    ``body`` (TOML tables) appended."""
    write_planar_arm(spec, tmp_path / f"{spec.name}.urdf")
    (tmp_path / f"{spec.name}.toml").write_text(f'extends = "paper"\nname = "{spec.name}"\n[robot]\n'
                                                f'urdf = "{spec.name}.urdf"\n{body}')
    return load_scenario(tmp_path / f"{spec.name}.toml")

