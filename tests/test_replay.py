"""Replay in meshcat: the self-contained HTML export (of synthetic runs and of saved ones,
whose configuration names the robot), checked in a real headless browser where chromium is
installed, and the live server."""

from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
import urllib.request
from pathlib import Path

import matplotlib.colors
import matplotlib.image
import numpy as np
import pytest

from rled_redundant.exceptions import RledError
from rled_redundant.model import RobotModel
from rled_redundant.replay import (
    ReplayError,
    add_replay_arguments,
    export_html,
    replay_command,
    replay_live,
)
from rled_redundant.results import Results
from rled_redundant.scenario import paper_scenario, run
from rled_redundant.urdf import PAPER_3R, write_planar_arm

ROBOT = {"urdf": "planar_3r", "tip_frame": "tool", "task": "planar", "gravity": [0, 0, -9.81], "locked_joints": []}
#: The paper arm's link colours in the generated URDF, as hues [deg].
LINK_HUES = {"link1 (orange)": 17.0, "link2 (blue)": 204.0, "link3 (green)": 86.0}


def synthetic_run(duration: float = 3.0, rate: float = 100.0) -> Results:
    """A sinusoidal joint motion of the planar 3R, with z from the model and z_d a little off."""
    model = RobotModel.from_urdf(**ROBOT)
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    w = 2 * np.pi * 0.25
    q = np.column_stack([0.3 + 0.9 * np.sin(w * t), 1.2 + 0.5 * np.sin(2 * w * t), -1.0 + 0.6 * np.cos(2 * w * t)])
    z = np.array([model.task_position(qk) for qk in q])
    z_d = z + 0.02 * np.column_stack([np.cos(4 * w * t), np.sin(4 * w * t)])
    return Results(t=t, signals={"q": q, "z": z, "z_d": z_d}, config={"robot": ROBOT})


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    return export_html(synthetic_run(), tmp_path_factory.mktemp("replay") / "nested" / "replay.html")


def embedded_commands(html: str) -> list[dict]:
    import umsgpack

    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_export_is_one_self_contained_file_with_the_animation(exported):
    html = exported.read_text(encoding="utf-8")
    assert 0.5e6 < exported.stat().st_size < 2.0e6
    assert not re.search(r"<script[^>]+src=", html, re.I), "the viewer script must be inline"
    assert not re.search(r"<link[^>]+href=[\"']?https?:", html, re.I)
    commands = embedded_commands(html)
    kinds = [c["type"] for c in commands]
    assert kinds.count("set_animation") == 1
    animation = next(c for c in commands if c["type"] == "set_animation")
    paths = {a["path"] for a in animation["animations"]}
    assert {"/meshcat/robot/joint1", "/meshcat/robot/joint2", "/meshcat/robot/joint3"} <= paths
    assert {"/meshcat/markers/actual", "/meshcat/markers/desired"} <= paths
    clip = next(a["clip"] for a in animation["animations"] if a["path"] == "/meshcat/robot/joint1")
    keys = clip["tracks"][0]["keys"]
    assert len(keys) == 91  # 3 s at 30 frames per second, both ends included
    assert keys[-1]["time"] / clip["fps"] == pytest.approx(3.0)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {"/meshcat/paths/desired", "/meshcat/paths/actual"} <= objects
    assert 'id="rled-time"' in html


def test_a_saved_run_replays_from_its_own_configuration(tmp_path):
    """A results file says which robot made it; the page draws the run's own paths."""
    results = run(paper_scenario("g1").replace(**{"simulation.horizon": 0.3}), engine="interpreted")
    loaded = Results.load(results.save(tmp_path / "g1.npz"))
    path = export_html(loaded, tmp_path / "g1.html", fps=20)
    commands = embedded_commands(path.read_text(encoding="utf-8"))
    animation = next(c for c in commands if c["type"] == "set_animation")
    clip = next(a["clip"] for a in animation["animations"] if a["path"] == "/meshcat/markers/desired")
    keys = clip["tracks"][0]["keys"]
    assert len(keys) == 7  # 0.3 s at 20 frames per second, both ends included
    np.testing.assert_allclose(keys[-1]["value"][:2], loaded["z_d"][-1], atol=1e-6)  # the desired path's end
    np.testing.assert_allclose(keys[0]["value"][:2], loaded["z_d"][0], atol=1e-6)


def test_a_run_of_a_urdf_file_replays_after_the_file_is_gone(tmp_path):
    """The configuration keeps a URDF file's text: the replay needs no file."""
    urdf = write_planar_arm(PAPER_3R, tmp_path / "arm" / "my_arm.urdf")
    s = paper_scenario("g1").replace(**{"robot.urdf": str(urdf), "simulation.horizon": 0.05})
    results = run(s, engine="interpreted")
    assert results.completed and "urdf_text" in results.config["robot"]
    saved = results.save(tmp_path / "run.npz")
    urdf.unlink()
    assert export_html(Results.load(saved), tmp_path / "run.html").stat().st_size > 0.5e6


def test_a_run_that_stopped_replays_up_to_its_last_finite_sample(tmp_path):
    run_ = synthetic_run(duration=1.0)
    run_.signals["q"][60:] = np.nan  # what a divergence leaves
    html = export_html(run_, tmp_path / "stopped.html", fps=10).read_text(encoding="utf-8")
    animation = next(c for c in embedded_commands(html) if c["type"] == "set_animation")
    keys = animation["animations"][0]["clip"]["tracks"][0]["keys"]
    # 0 … 0.5 s at 10 frames per second, then the last finite sample, t = 0.59 s
    assert [k["time"] for k in keys] == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 5.9])
    run_.signals["q"][:] = np.nan
    with pytest.raises(ReplayError, match="not finite at the first sample"):
        export_html(run_, tmp_path / "nothing.html")


def test_rates_must_be_positive(tmp_path):
    for kwargs in ({"speed": 0.0}, {"fps": -1.0}, {"speed": float("nan")}):
        with pytest.raises(RledError, match="must be a positive number"):
            export_html(synthetic_run(duration=0.2), tmp_path / "x.html", **kwargs)
    assert not (tmp_path / "x.html").exists()


def test_export_of_a_20_s_run_stays_small(tmp_path):
    path = export_html(synthetic_run(duration=20.0, rate=1000.0), tmp_path / "long.html")
    assert path.stat().st_size < 2.0e6


def test_speed_scales_the_animation_clock(tmp_path):
    html = export_html(synthetic_run(), tmp_path / "fast.html", speed=2.0, fps=20).read_text()
    animation = next(c for c in embedded_commands(html) if c["type"] == "set_animation")
    clip = animation["animations"][0]["clip"]
    keys = clip["tracks"][0]["keys"]
    assert len(keys) == 31  # a frame every 0.1 s of the run
    assert keys[-1]["time"] / clip["fps"] == pytest.approx(1.5)  # 3 s of run in 1.5 s


def test_results_without_a_robot_say_what_to_pass(tmp_path):
    run = synthetic_run(duration=0.2)
    run.config = {}
    with pytest.raises(ReplayError, match="pass the model") as info:
        export_html(run, tmp_path / "x.html")
    assert isinstance(info.value, RledError)
    path = export_html(run, tmp_path / "x.html", RobotModel.from_urdf(**ROBOT))
    assert path.is_file()


def test_joint_count_mismatch_is_reported(tmp_path):
    run = synthetic_run(duration=0.2)
    run.signals["q"] = run.signals["q"][:, :2]
    with pytest.raises(ReplayError, match="2 columns"):
        export_html(run, tmp_path / "x.html")


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def screenshot(browser: str, url: str, out: Path, profile: Path) -> np.ndarray:
    profile.mkdir()
    subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", "--window-size=800,600", "--virtual-time-budget=3000",
         f"--screenshot={out}", url],
        check=True, timeout=90, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    assert out.is_file(), f"chromium wrote no screenshot of {url}"
    return matplotlib.image.imread(out)[..., :3]


def link_masks(image: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels of each link: saturated, not dark, with the link's hue."""
    hsv = matplotlib.colors.rgb_to_hsv(np.clip(image, 0.0, 1.0))
    hue, sat, val = hsv[..., 0] * 360.0, hsv[..., 1], hsv[..., 2]
    strong = (sat > 0.5) & (val > 0.25)
    return {name: strong & (np.abs((hue - h + 180.0) % 360.0 - 180.0) < 15.0) for name, h in LINK_HUES.items()}


def browser_required() -> bool:
    """Whether a missing chromium fails the browser test instead of skipping it: in CI (``CI``
    set, as .ci/run does) or when asked (``RLED_REDUNDANT_REQUIRE_BROWSER=1``)."""
    return bool(os.environ.get("CI")) or os.environ.get("RLED_REDUNDANT_REQUIRE_BROWSER") == "1"


def test_exported_html_draws_the_moving_robot_in_a_browser(exported, tmp_path):
    browser = chromium()
    if browser is None:
        message = ("chromium is not installed: the exported HTML is not checked in a browser "
                   "(.ci/run installs Debian's chromium; apt-get install chromium)")
        if browser_required():
            pytest.fail(message + "; CI or RLED_REDUNDANT_REQUIRE_BROWSER=1 requires it", pytrace=False)
        pytest.skip(message)
    shots = {}
    for t in (0.5, 2.0):
        shots[t] = screenshot(browser, f"{exported.as_uri()}?t={t}", tmp_path / f"t{t}.png", tmp_path / f"profile{t}")
    for t, image in shots.items():
        assert image.shape[:2] == (600, 800)
        for name, mask in link_masks(image).items():
            assert mask.sum() > 300, f"t = {t} s: {name} is not drawn ({mask.sum()} pixels): a blank page?"
    before, after = (np.logical_or.reduce(list(link_masks(shots[t]).values())) for t in (0.5, 2.0))
    moved = np.logical_xor(before, after).sum() / np.logical_or(before, after).sum()
    assert moved > 0.3, f"the robot barely moved between t = 0.5 s and 2 s ({moved:.0%} of its pixels)"
    label = (slice(0, 45), slice(0, 200))  # the time written in the top-left corner
    assert np.abs(shots[0.5][label] - shots[2.0][label]).max() > 0.3


def test_live_replay_serves_the_scene_on_localhost(capsys):
    with replay_live(synthetic_run(duration=1.0), speed=100.0, loops=1) as live:
        assert live.url.startswith("http://127.0.0.1:")
        assert live.url in capsys.readouterr().out
        with urllib.request.urlopen(live.url, timeout=10) as response:
            assert response.status == 200
            assert b"MeshCat" in response.read()
        server = live.process
    assert server.poll() is not None, "close() must stop the server"


def test_replay_command_writes_html(tmp_path, capsys):
    import argparse

    saved = synthetic_run(duration=0.5).save(tmp_path / "run.npz")
    parser = add_replay_arguments(argparse.ArgumentParser())
    args = parser.parse_args([str(saved), "--html", str(tmp_path / "out.html"), "--speed", "0.5", "--fps", "24"])
    assert replay_command(args) == 0
    assert (tmp_path / "out.html").is_file()
    assert "out.html" in capsys.readouterr().out


def test_replay_command_serves_live_until_ctrl_c(tmp_path, monkeypatch):
    import argparse

    from rled_redundant import replay

    calls = {}

    class FakeLive:
        closed = False

        def close(self):
            FakeLive.closed = True

    def fake_replay_live(results, **kwargs):
        calls.update(kwargs, samples=results.t.size)
        return FakeLive()

    def ctrl_c(seconds):
        raise KeyboardInterrupt

    monkeypatch.setattr(replay, "replay_live", fake_replay_live)
    monkeypatch.setattr(replay.time, "sleep", ctrl_c)
    saved = synthetic_run(duration=0.5).save(tmp_path / "run.npz")
    args = add_replay_arguments(argparse.ArgumentParser()).parse_args([str(saved), "--speed", "3", "--no-browser"])
    assert replay_command(args) == 0
    assert calls == {"speed": 3.0, "fps": 30.0, "open_browser": False, "loops": None,
                     "wait_for_browser": True, "host": "127.0.0.1", "samples": 51}
    assert FakeLive.closed
