"""The `rled-redundant` command line: run, scenarios, and errors that end with status 2 and
a message instead of a traceback. (`reproduce` is in test_reproduction.py.)"""

from __future__ import annotations

import json

import pytest

from rled_redundant import metrics
from rled_redundant.cli import main
from rled_redundant.results import Results


def test_run_one_paper_case_writes_its_results(tmp_path, capsys):
    code = main(["run", "--case", "g1", "--controller", "proposed", "--horizon", "0.2", "--out", str(tmp_path),
                 "--quiet"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    path = tmp_path / "paper-g1-proposed.npz"
    assert report["results"] == str(path) and path.is_file()
    assert report["scenario"] == "paper-g1-proposed" and report["status"] == "completed"
    res = Results.load(path)
    assert res.completed and res.final_time == pytest.approx(0.2)
    assert res.config["scenario"]["subtask"]["kind"] == "none"
    assert report["rmse"] == metrics.rmse_per_coordinate(res)


def test_run_a_scenario_file_with_overrides(tmp_path, capsys):
    scenario = tmp_path / "mine.toml"
    scenario.write_text("name = 'mine'\n[subtask]\nkind = 'case3_gradient'\n[simulation]\nhorizon = 5.0\n")
    code = main(["run", str(scenario), "--controller", "baseline", "--start", "rest_offset", "--horizon", "0.05",
                 "--dt", "0.002", "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 0
    res = Results.load(tmp_path / "out" / "mine.npz")
    assert res.final_time == pytest.approx(0.05) and res.t.size == 26
    assert res.config["controller"]["kind"] == "baseline"
    assert res.config["scenario"]["initial"]["kind"] == "rest_offset"
    assert res.config["scenario"]["subtask"]["kind"] == "case3_gradient"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[controller]\nK2 = 100.0\n", "controller.K2"),
        ("[simulation]\nhorizon = \"20 s\"\n", "simulation.horizon"),
        ("[simulation\n", "is not valid TOML"),
        ("[robot]\ntask = 'orientation'\n", "[robot.task] = 'orientation'"),  # found when built
    ],
)
def test_run_a_bad_file_fails_with_a_message(tmp_path, capsys, text, match):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["run", str(bad), "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: ")
    assert match in err
    assert not list(tmp_path.glob("*.npz"))


def test_run_a_missing_file_fails_with_a_message(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--quiet"]) == 2
    assert "Scenario file not found" in capsys.readouterr().err


def test_replay_of_a_missing_results_file_fails_with_a_message(tmp_path, capsys):
    pytest.importorskip("meshcat")
    assert main(["replay", str(tmp_path / "nope.npz"), "--html", str(tmp_path / "out.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: Results file not found") and "nope.npz" in err
    assert not (tmp_path / "out.html").exists()


def test_scenarios_lists_the_shipped_ones(capsys):
    assert main(["scenarios"]) == 0
    assert "paper" in capsys.readouterr().out.split()


def test_argument_errors_exit_with_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--case", "g4"])
    assert info.value.code == 2
    assert "invalid choice: 'g4'" in capsys.readouterr().err
