"""The scripts in examples/ run and produce what they promise."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load_example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("extra", [[], ["--vertical"]], ids=["horizontal", "vertical"])
def test_open_loop_example_saves_a_plot(tmp_path, extra, capsys):
    example = load_example("open_loop")
    out = tmp_path / "figures"
    path = example.main(["--out", str(out), "--horizon", "0.3", "--dt", "2e-3", *extra])
    assert path == out / "open_loop.png" and path.is_file()
    assert path.stat().st_size > 20_000
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 300
    assert image[..., :3].std() > 0.05  # lines and text, not a blank canvas
    assert "plot in" in capsys.readouterr().out


def test_open_loop_simulation_follows_the_voltages():
    """The open-loop example's simulation: a constant-voltage run through the simulator."""
    from rled_redundant.controllers import ConstantInput
    from rled_redundant.model import GRAVITY_ALONG_AXES, RobotModel
    from rled_redundant.motors import MotorParameters
    from rled_redundant.plant import RLEDPlant
    from rled_redundant.simulator import SimulationOptions, simulate

    plant = RLEDPlant(RobotModel.from_urdf("planar_3r", gravity=GRAVITY_ALONG_AXES),
                      MotorParameters.uniform(3, inductance=5, resistance=1, torque_constant=2, back_emf_constant=0.2))
    voltage = np.array([2.0, -1.0, 0.5])
    res = simulate(plant, ConstantInput(voltage), plant.initial_state(np.zeros(3)),
                   SimulationOptions(horizon=0.1, dt=1e-3))
    assert res.t[-1] == pytest.approx(0.1) and res["I"].shape == (res.t.size, 3)
    np.testing.assert_array_equal(res["U"], np.tile(voltage, (res.t.size, 1)))
    # early on the arm moves slowly, so the currents follow the R–L step response up to back-EMF
    assert np.allclose(res["I"][-1], voltage / 1.0 * (1 - np.exp(-0.1 / 5.0)), rtol=5e-2)
    assert np.array_equal(np.sign(res["I"][-1]), np.sign(voltage))


def test_replay_html_example_writes_a_page_and_replays_saved_results(tmp_path, capsys):
    example = load_example("replay_html")
    out = tmp_path / "replay"
    path = example.main(["--out", str(out), "--horizon", "0.5", "--dt", "5e-3"])
    assert path == out / "replay.html" and path.is_file()
    html = path.read_text(encoding="utf-8")
    assert 0.5e6 < len(html) < 2e6 and 'id="rled-time"' in html
    saved = out / "open_loop_run.npz"
    assert saved.is_file() and "replay of 0.5 s" in capsys.readouterr().out
    again = example.main(["--results", str(saved), "--out", str(tmp_path / "again"), "--speed", "2"])
    assert again.is_file()
