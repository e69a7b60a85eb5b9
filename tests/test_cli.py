"""The `rled-redundant` command line: run (its summary, its progress, its results file,
overrides, a run that diverges and why), scenarios, the help of every option, and errors that
end with status 2 and one line instead of a traceback. (`reproduce` is in test_reproduction.py,
`sweep` in test_sweep.py and test_progress.py.)"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from support import linux_only, massless_tip_urdf, one_error_line

from rled_redundant import metrics
from rled_redundant.cli import build_parser, main
from rled_redundant.exceptions import RledError
from rled_redundant.reproduction import LITERAL_CAUSE
from rled_redundant.results import Results
from rled_redundant.scenario import scenario_descriptions

HORIZON = 0.05
SEED = 11
ENGINE = "interpreted"
INTERPRETED = ["--engine", "interpreted"]


def test_run_one_paper_case_prints_a_summary_and_writes_its_results(tmp_path, capsys):
    code = main(["run", "--case", "g1", "--controller", "proposed", "--horizon", "0.05", "--out", str(tmp_path),
                 "--quiet", *INTERPRETED])
    assert code == 0
    out = capsys.readouterr().out
    path = tmp_path / "paper-g1-proposed.npz"
    res = Results.load(path)
    assert res.completed and res.final_time == pytest.approx(0.05)
    assert res.config["scenario"]["subtask"]["kind"] == "none" and res.config["engine"] == "interpreted"
    lines = out.splitlines()
    assert lines[0].startswith("paper-g1-proposed: completed at t = 0.050 s (interpreted engine, ")
    assert re.search(r"engine, \d+\.\d s wall time\)$", lines[0])  # what the seconds are
    l2 = ", ".join(f"{1e3 * v:.2f}" for v in metrics.l2_per_coordinate(res))
    assert f"L²[e] per task coordinate (eq. 50): {l2} mm" in out
    assert f"peak |I| per motor: {', '.join(f'{v:.2f}' for v in res.peaks['I'])} A" in out
    assert f"peak |U| per motor: {', '.join(f'{v:.1f}' for v in res.peaks['U'])} V" in out
    assert lines[-1] == f"  results: {path}"


def test_run_json_is_the_summary_of_the_saved_results(tmp_path, capsys):
    assert main(["run", "--case", "g3", "--horizon", "0.03", "--out", str(tmp_path), "--json", "--quiet",
                 *INTERPRETED]) == 0
    report = json.loads(capsys.readouterr().out)
    path = tmp_path / "paper-g3-proposed.npz"
    assert report.pop("results") == str(path) and report.pop("scenario") == "paper-g3-proposed"
    saved = Results.load(path)
    assert report.pop("verdict") == json.loads(json.dumps(saved.verdict))  # the verdict the file keeps
    assert report == json.loads(json.dumps(metrics.summary(saved)))
    assert report["status"] == "completed" and report["engine"] == "interpreted"


def test_run_refuses_to_overwrite_a_results_file_without_force(tmp_path, capsys):
    args = ["run", "--horizon", "0.01", "--out", str(tmp_path), "--quiet", *INTERPRETED]
    assert main(args) == 0
    path = tmp_path / "paper-g1-proposed.npz"
    first = path.read_bytes()
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: ") and "exists (an earlier run); pass --force" in err
    assert path.read_bytes() == first
    assert main([*args[:-2], "--horizon", "0.02", "--engine", "interpreted", "--force"]) == 0
    assert Results.load(path).final_time == pytest.approx(0.02)


def test_run_a_scenario_file_with_overrides(tmp_path):
    scenario = tmp_path / "mine.toml"
    scenario.write_text("name = 'mine'\n[subtask]\nkind = 'case3_gradient'\n[simulation]\nhorizon = 5.0\n")
    code = main(["run", str(scenario), "--controller", "baseline", "--start", "rest_offset", "--horizon", "0.05",
                 "--dt", "0.002", "--out", str(tmp_path / "out"), "--quiet", *INTERPRETED])
    assert code == 0
    res = Results.load(tmp_path / "out" / "mine.npz")
    assert res.final_time == pytest.approx(0.05) and res.t.size == 26
    assert res.config["controller"]["kind"] == "baseline"
    assert res.config["scenario"]["initial"]["kind"] == "rest_offset"
    assert res.config["scenario"]["subtask"]["kind"] == "case3_gradient"
    assert res.config["simulation"]["dt"] == 0.002


def test_the_results_file_is_named_after_the_scenario_inside_out(tmp_path):
    scenario = tmp_path / "odd.toml"
    scenario.write_text('extends = "paper"\nname = "../../escape me"\n')
    out = tmp_path / "deep" / "out"
    assert main(["run", str(scenario), "--horizon", "0.01", "--out", str(out), "--quiet", *INTERPRETED]) == 0
    assert [p.name for p in out.iterdir()] == ["escape_me.npz"]
    assert not list(tmp_path.glob("*.npz")) and not list((tmp_path / "deep").glob("*.npz"))


def test_run_a_shipped_arm_by_name(tmp_path, capsys):
    assert main(["run", "panda_circle", "--horizon", "0.02", "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 0
    res = Results.load(tmp_path / "panda_circle.npz")
    assert res.completed and res["q"].shape[1] == 7 and res["e"].shape[1] == 3
    assert "panda_circle: completed" in capsys.readouterr().out


def test_a_run_that_diverges_keeps_its_samples_and_exits_1(tmp_path, capsys):
    scenario = tmp_path / "tight.toml"
    scenario.write_text('extends = "paper"\nname = "tight"\n[simulation]\nmax_task_error = 1e-5\nhorizon = 0.2\n')
    assert main(["run", str(scenario), "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 1
    captured = capsys.readouterr()
    res = Results.load(tmp_path / "tight.npz")
    assert res.status.startswith("diverged at t = ") and "simulation.max_task_error" in res.status
    assert 0.0 < res.final_time < 0.2
    assert f"the run {res.status}; the {res.t.size} samples before that are in" in captured.err
    assert captured.out.startswith(f"tight: {res.status} (interpreted engine, ")  # the time said once


@pytest.mark.parametrize(("text", "match"), [
    ("[controller]\nK2 = 100.0\n", "controller.K2"),
    ("[simulation]\nhorizon = \"20 s\"\n", "simulation.horizon = '20 s'"),
    ("[simulation\n", "is not valid TOML"),
    ("[robot]\ntask = 'orientation'\n", "robot.task = 'orientation' is not one of"),
    ("[controller]\nK1 = [1.0, 2.0]\n", "controller.K1 has shape (2,) but needs (3,)"),  # found when built
])
def test_run_a_bad_file_fails_with_a_message(tmp_path, capsys, text, match):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["run", str(bad), "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: ") and err.count("\n") == 1
    assert match in err
    assert not list(tmp_path.glob("*.npz"))


def test_run_a_missing_file_fails_with_a_message(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 2
    assert "Scenario file not found" in capsys.readouterr().err


def test_paper_flags_on_another_scenario_are_refused(tmp_path, capsys):
    assert main(["run", "planar_4r", "--case", "g2", "--out", str(tmp_path), *INTERPRETED]) == 2
    assert "--case applies to the paper scenario only" in capsys.readouterr().err


def test_out_must_be_a_folder(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["run", "--out", str(tmp_path / "file"), "--horizon", "0.01", *INTERPRETED]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_the_compiled_engine_asked_for_but_not_ready_says_how_to_make_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RLED_REDUNDANT_CACHE", str(tmp_path / "empty cache"))  # nothing compiled there
    assert main(["run", "--horizon", "0.01", "--out", str(tmp_path), "--quiet", "--engine", "compiled"]) == 2
    err = capsys.readouterr().err
    assert "compiled form of this configuration is not ready" in err and "rled-redundant compile" in err
    assert not list(tmp_path.glob("*.npz"))


def test_replay_of_a_missing_or_a_damaged_results_file_fails_with_a_message(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nope.npz"), "--html", str(tmp_path / "out.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: Results file not found") and "nope.npz" in err
    (tmp_path / "noise.npz").write_bytes(b"\x00\x01 not a zip at all")
    assert main(["replay", str(tmp_path / "noise.npz"), "--html", str(tmp_path / "out.html")]) == 2
    assert "is not a results file of rled_redundant" in capsys.readouterr().err
    assert not (tmp_path / "out.html").exists()


def test_scenarios_lists_the_shipped_ones(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(scenario_descriptions())
    assert any(line.startswith("paper ") and scenario_descriptions()["paper"] in line for line in lines)


def test_scenarios_says_each_ones_redundancy(capsys):
    # each line: its arm's joints (less those locked), the task's coordinates, how many are redundant
    assert main(["scenarios"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    for name, shape in (("paper", "n = 3, m = 2: 1 redundant"), ("planar_4r", "n = 4, m = 2: 2 redundant"),
                        ("panda_circle", "n = 7, m = 3: 4 redundant"), ("panda_pose", "n = 7, m = 6: 1 redundant"),
                        ("ur5_circle", "n = 6, m = 3: 3 redundant")):
        assert shape in lines[name], lines[name]
    assert all(" redundant  " in line for line in lines.values())  # every one, in a column of its own
    assert len({line.index(" redundant  ") for line in lines.values()}) == 1


def test_a_pose_runs_summary_gives_the_orientation_error_in_mrad(tmp_path, capsys):
    assert main(["run", "panda_pose", "--horizon", "0.02", "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 0
    out = capsys.readouterr().out
    res = Results.load(tmp_path / "panda_pose.npz")
    l2 = [1e3 * v for v in metrics.l2_per_coordinate(res)]
    position, orientation = (", ".join(f"{v:.2f}" for v in part) for part in (l2[:3], l2[3:]))
    assert f"  L²[e] per task coordinate (eq. 50): {position} mm; {orientation} mrad\n" in out


def test_compile_says_that_a_long_step_goes_on(monkeypatch, capsys):
    # a step of a compile (the C library, numba) can take minutes on a busy machine: never silent that long
    import time

    import types

    from rled_redundant import accel
    from rled_redundant import scenario as scenario_module
    from rled_redundant.cli import compile as compile_command

    monkeypatch.setattr(compile_command, "COMPILE_BEAT", 0.2)
    monkeypatch.setattr(accel, "available", lambda: (True, ""))
    monkeypatch.setattr(accel, "status", lambda comp: "missing")
    monkeypatch.setattr(accel.native, "build", lambda log=None: None)  # (the C library there already)
    # (building the closed loop takes longer than a beat on a loaded machine: not what this test is about)
    monkeypatch.setattr(scenario_module, "build", lambda scenario: types.SimpleNamespace(composition=None))

    def slow_compile(comp, options=None, log=None):
        log("building the C library (once, about 20 s)")
        time.sleep(0.7)

    monkeypatch.setattr(accel, "compile", slow_compile)
    assert main(["compile", "paper"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("[1/1] paper: compiling (")
    assert lines[1] == "    building the C library (once, about 20 s)"
    going = lines[2:]
    assert 2 <= len(going) <= 4, lines
    assert all(re.fullmatch(r"    … still going: \d+ s on this step, \d+ s in all", line) for line in going), going


def test_argument_errors_exit_with_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--case", "g4"])
    assert info.value.code == 2
    assert "invalid choice: 'g4'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "paper", "--seed", "1"])  # --runs is required
    assert "--runs" in capsys.readouterr().err


def subcommands():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return parser, sub.choices


def expanded_help(action: argparse.Action) -> str:
    return (action.help or "") % {"default": action.default, "prog": "rled-redundant"}


def test_every_option_of_every_command_says_what_it_does_and_its_default():
    parser, commands = subcommands()
    for command, sub in {"(main)": parser, **commands}.items():
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            name = f"{command} {'/'.join(action.option_strings) or action.dest}"
            text = expanded_help(action)
            assert text.strip(), f"{name} has no help text"
            flag = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
            if action.default is not None and not flag and not action.required:
                value = action.default
                shown = {str(value), f"{value:g}"} if isinstance(value, (int, float)) else {str(value)}
                assert "default" in text and any(s in text for s in shown), f"{name}: no default {value!r}: {text!r}"
            if action.choices:  # each choice is explained, not only listed
                assert all(str(choice) in text for choice in action.choices), f"{name}: {text!r}"


def test_every_command_has_a_description_in_plain_text():
    parser, commands = subcommands()
    for command, sub in {"(main)": parser, **commands}.items():
        texts = [sub.description or ""] + [a.help or "" for a in sub._actions if a.help]
        assert (sub.description or "").strip(), f"{command} has no description"
        for text in texts:
            assert not re.search(r"``|:(func|class|meth|mod|data|attr):|\.\. \w+::", text), f"{command}: {text!r}"
    assert "reproduce" in commands and "20–90 s" in commands["reproduce"].description


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
def test_run_shows_a_progress_bar_that_reaches_100_percent(tmp_path, capsys):
    assert main(["run", "--horizon", "0.6", "--out", str(tmp_path), *INTERPRETED]) == 0
    err = capsys.readouterr().err
    shown = [int(m) for m in re.findall(r"paper-g1-proposed:\s+(\d+)%", err)]
    assert shown and shown == sorted(shown) and shown[-1] == 100 and shown.count(100) == 1, err
    assert shown[0] == 0 and any(0 < pct < 100 for pct in shown)  # at once, then on the way, not only the end


def test_a_literal_run_that_diverges_says_why(tmp_path, capsys, monkeypatch):
    # the laws as printed end at 2.7 s (a slow run: tests below); a current limit of 0.05 A ends them at once,
    # through the same status
    import dataclasses
    import importlib

    simulate_module = importlib.import_module("rled_redundant.engine.simulate")  # (the package re-exports the function)
    real = simulate_module.simulate
    monkeypatch.setattr(simulate_module, "simulate", lambda system, options, **kw: real(
        system, dataclasses.replace(options, max_current=0.05), **kw))
    assert main(["run", "--variant", "literal", "--horizon", "0.2", "--out", str(tmp_path), "--quiet",
                 *INTERPRETED]) == 1
    out = capsys.readouterr().out
    assert "paper-g1-proposed-literal: diverged at t = " in out
    why = next(line for line in out.splitlines() if line.startswith("  why: "))
    assert why == f"  why: {LITERAL_CAUSE[0].upper()}{LITERAL_CAUSE[1:]}."
    for finding in ("K_d1 = 0.5", "L = 5 H", "K₁ = 100", "1 250–2 300 rad/s", "networks carry nothing",
                    "docs/paper-fidelity.md"):
        assert finding in why
    assert out.splitlines()[-1].startswith("  results: ")
    assert main(["run", "--variant", "literal", "--horizon", "0.2", "--out", str(tmp_path), "--quiet", "--force",
                 "--json", *INTERPRETED]) == 1
    assert json.loads(capsys.readouterr().out)["cause"] == LITERAL_CAUSE


def test_a_run_that_completes_or_diverges_for_another_reason_gives_no_cause(tmp_path, capsys):
    assert main(["run", "--variant", "literal", "--horizon", "0.02", "--out", str(tmp_path), "--quiet",
                 *INTERPRETED]) == 0
    assert "why:" not in capsys.readouterr().out
    scenario = tmp_path / "tight.toml"  # not the paper's scenario: no finding applies
    scenario.write_text('extends = "paper"\nname = "tight"\n[simulation]\nmax_task_error = 1e-5\nhorizon = 0.2\n')
    assert main(["run", str(scenario), "--out", str(tmp_path), "--quiet", *INTERPRETED]) == 1
    assert "why:" not in capsys.readouterr().out


@pytest.mark.slow
def test_the_literal_text_diverges_and_the_run_says_why(tmp_path, capsys):
    assert main(["run", "--variant", "literal", "--horizon", "3", "--out", str(tmp_path), "--quiet",
                 *INTERPRETED]) == 1
    out = capsys.readouterr().out
    assert "diverged at t = 2.7" in out and f"  why: {LITERAL_CAUSE[0].upper()}" in out


def test_cli_run_of_a_massless_link_is_one_line(tmp_path, capsys):
    urdf = massless_tip_urdf(tmp_path)
    scenario = tmp_path / "light.toml"
    scenario.write_text(f'extends = "paper"\n[robot]\nurdf = "{urdf.name}"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--engine", ENGINE, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rled-redundant: error: The mass matrix M(q) of") and "joint3 moves no inertia" in err
    assert err.count("\n") == 1


def test_ctrl_c_during_run_saves_the_samples_with_status_interrupted(tmp_path, capsys, monkeypatch):
    engine_simulate = sys.modules["rled_redundant.engine.simulate"]
    real = engine_simulate.simulate

    def ctrl_c(fraction):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine_simulate, "simulate", lambda *a, **k: real(*a, **{**k, "progress": ctrl_c}))
    assert main(["run", "--horizon", "0.3", "--out", str(tmp_path), "--engine", ENGINE, "--quiet"]) == 130  # as any Ctrl-C
    results = Results.load(tmp_path / "paper-g1-proposed.npz")
    assert results.status == "interrupted at t = 0.250 s (Ctrl-C)" and results.t.size == 250
    assert "the run interrupted at t = 0.250 s (Ctrl-C); the 250 samples before that are in" in capsys.readouterr().err


def test_variant_on_another_scenario_is_refused(tmp_path, capsys):
    assert main(["run", "planar_4r", "--variant", "literal", "--out", str(tmp_path), "--engine", ENGINE]) == 2
    assert "--variant applies to the paper scenario only" in capsys.readouterr().err


@pytest.mark.parametrize(("table", "message"), [
    ('[controller]\ngamma_W = "1.0"', "controller.gamma_W = '1.0': a string is not a number"),
    ('[controller.network]\nnodes = "5"', "controller.network.nodes = '5': give a whole number."),
    ("[controller.network]\nnodes = 5.5", "controller.network.nodes = 5.5: give a whole number."),
    ("[simulation]\nlog_every = 2.5", "simulation.log_every = 2.5: give a whole number."),
    ("[simulation]\nhorizon = inf", "simulation.horizon = inf [s]: every entry must be positive and finite."),
    ("[simulation]\nhorizon = 1e15", "simulation: horizon / dt = 1e+18 steps; give a shorter horizon"),
    ('[controller]\nK1 = "100"', "controller.K1 = '100': a string is not a number"),
    ("[simulation]\nmax_current = nan", "simulation.max_current = nan [A]: every entry must be positive and finite."),
    ("[motors]\ninductance = [5.0, 5.0]", "motors.inductance has shape (2,) but needs (3,) (n) for this arm"),
    ("[motors]\ninductance = inf", "motors.inductance = inf [H]: every entry must be positive and finite."),
    ("[plant]\nviscous_friction = nan",
     "plant.viscous_friction = nan [N·m·s/rad]: every entry must be >= 0 and finite."),
    ("[reference]\ncenter = [nan, 0.57]", "reference.center = [nan, 0.57] [m]: every entry must be finite."),
])
def test_each_bad_value_in_a_scenario_file_is_one_line_naming_its_key(tmp_path, capsys, table, message):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(f'extends = "paper"\n{table}\n')
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--horizon", "0.01", "--out", str(out), "--engine", ENGINE, "--quiet"]) == 2
    text = one_error_line(capsys.readouterr().err)
    assert text.startswith(message), text
    assert "Jacobian" not in text and "out of reach" not in text
    assert not out.exists()  # the scenario is checked before --out is made: a bad one leaves nothing


def test_reproduce_refuses_fewer_than_one_job(tmp_path, capsys):
    for jobs in ("0", "-3"):
        assert main(["reproduce", "--jobs", jobs, "--horizon", "0.01", "--out", str(tmp_path / "r")]) == 2
        assert one_error_line(capsys.readouterr().err) == (f"--jobs {jobs}: give 1 or more processes (or leave it "
                                                            "out: one per core).")
    assert not (tmp_path / "r").exists()


def test_reproduce_never_replaces_an_earlier_reproduction_without_force(tmp_path, capsys, monkeypatch):
    out = tmp_path / "r"
    (out / "runs").mkdir(parents=True)
    (out / "summary.json").write_text('{"earlier": true}')
    assert main(["reproduce", "--horizon", "0.01", "--out", str(out)]) == 2
    assert one_error_line(capsys.readouterr().err) == (
        f"--out {out} holds an earlier reproduction (summary.json, runs); pass --force to replace it, or --out "
        "another folder.")
    assert (out / "summary.json").read_text() == '{"earlier": true}'  # untouched
    calls = []
    monkeypatch.setattr("rled_redundant.reproduction.reproduce", lambda *a, **k: calls.append(a) or [])
    assert main(["reproduce", "--horizon", "0.01", "--out", str(out), "--force"]) == 0
    assert calls and str(calls[0][0]) == str(out)


def test_run_out_that_is_read_only_is_said_before_the_run(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != out and real(p, mode, **kw))
    engine_simulate = sys.modules["rled_redundant.engine.simulate"]
    monkeypatch.setattr(engine_simulate, "simulate", lambda *a, **k: pytest.fail("no run for a read-only --out"))
    assert main(["run", "--horizon", "0.01", "--out", str(out), "--engine", ENGINE, "--quiet"]) == 2
    assert one_error_line(capsys.readouterr().err) == (f"--out {out}: the folder is not writable; give a folder "
                                                        "you can write.")


@pytest.mark.parametrize(("name", "file"), [("../escaped", "escaped.npz"), ("", "run.npz"), ("...", "run.npz"),
                                            ("/tmp/elsewhere/abs", "tmp_elsewhere_abs.npz")])
def test_a_scenario_name_that_is_a_path_or_empty_still_names_a_file_inside_out(tmp_path, name, file):
    scenario = tmp_path / "named.toml"
    scenario.write_text(f'extends = "paper"\nname = "{name}"\n')
    out = tmp_path / "deep" / "out"
    assert main(["run", str(scenario), "--horizon", "0.01", "--out", str(out), "--engine", ENGINE, "--quiet"]) == 0
    assert [p.name for p in out.iterdir()] == [file]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep", "named.toml"]


def test_two_variants_of_the_paper_do_not_replace_each_others_results(tmp_path, capsys):
    for name, gain in (("a", 50.0), ("b", 80.0)):
        (tmp_path / f"{name}.toml").write_text(f'extends = "paper"\n[controller]\nK1 = {gain}\n')
    args = ["--horizon", "0.01", "--out", str(tmp_path / "out"), "--engine", ENGINE, "--quiet"]
    assert main(["run", str(tmp_path / "a.toml"), *args]) == 0
    first = (tmp_path / "out" / "paper.npz").read_bytes()
    capsys.readouterr()
    assert main(["run", str(tmp_path / "b.toml"), *args]) == 2
    assert "paper.npz exists (an earlier run); pass --force" in one_error_line(capsys.readouterr().err)
    assert (tmp_path / "out" / "paper.npz").read_bytes() == first


def test_the_command_loads_no_numpy_or_pinocchio_before_it_can_catch_a_ctrl_c():
    """The console script imports rled_redundant.cli before main() (and its Ctrl-C handler)
    runs: that import must be light, or a Ctrl-C in its first half second is a traceback."""
    code = ("import sys, rled_redundant.cli, rled_redundant; "
            "print(sorted(m for m in ('numpy', 'pinocchio', 'numba') if m in sys.modules)); "
            "rled_redundant.RobotModel; print('pinocchio' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["[]", "True"], done.stdout + done.stderr  # (the names still there, on first use)


@linux_only
def test_a_closed_pipe_ends_a_command_quietly():
    """``rled-redundant scenarios | head -1``: the reader going away is no internal error."""
    proc = subprocess.Popen([sys.executable, "-m", "rled_redundant.cli", "scenarios"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert err.decode() == "" and proc.returncode == 141


def test_ctrl_c_while_the_commands_load_is_one_line(monkeypatch, capsys):
    from rled_redundant import cli

    def ctrl_c(*argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", ctrl_c)
    try:
        code = main(["run"])
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C while the commands load reached the user as a KeyboardInterrupt traceback")
    assert code == 130
    assert capsys.readouterr().err == "\nrled-redundant: interrupted (Ctrl-C).\n"


def test_ctrl_c_while_a_run_is_judged_keeps_the_run(tmp_path, capsys, monkeypatch):
    from rled_redundant import scenario as scenario_module

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(scenario_module, "judge_run", ctrl_c)
    assert main(["run", "--horizon", "0.05", "--out", str(tmp_path), "--engine", ENGINE, "--quiet", "--check-step"]) \
        == 130
    path = tmp_path / "paper-g1-proposed.npz"
    results = Results.load(path)
    assert results.completed and results.t.size == 51 and results.verdict is None
    assert capsys.readouterr().err == (f"\nrled-redundant: interrupted (Ctrl-C) while judging the run; the run "
                                       f"(completed, 51 samples) is in {path}, without a verdict.\n")


def test_an_unwritable_compile_cache_is_said_once_and_the_run_goes_interpreted(tmp_path, capsys, monkeypatch):
    """numba keeps nothing in a cache it cannot write: a ready form would be compiled anew, for
    minutes, without a word (what a read-only package folder did before the cache moved)."""
    from rled_redundant import accel

    pytest.importorskip("numba")
    cache = tmp_path / "cache"
    cache.mkdir()
    monkeypatch.setenv("RLED_REDUNDANT_CACHE", str(cache))
    monkeypatch.setenv("RLED_REDUNDANT_COMPILE", "1")  # (restored after the test: the command turns it off)
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != cache and real(p, mode, **kw))
    real_prepare, started = accel.prepare_in_background, []
    monkeypatch.setattr(accel, "prepare_in_background", lambda *a, **k: started.append(real_prepare(*a, **k)))
    assert main(["run", "--horizon", "0.01", "--out", str(tmp_path / "out")]) == 0
    assert started == [None] and not list(cache.iterdir())  # nothing made in that cache
    err = capsys.readouterr().err
    assert (f"rled-redundant: note: the compile cache {cache} is not writable, so the compiled path is off for "
            "this command and its runs are interpreted") in err
    assert Results.load(tmp_path / "out" / "paper-g1-proposed.npz").config["engine"] == "interpreted"
    monkeypatch.setenv("RLED_REDUNDANT_COMPILE", "1")
    assert main(["run", "--horizon", "0.01", "--out", str(tmp_path / "out2"), "--engine", "compiled"]) == 2
    assert one_error_line(capsys.readouterr().err) == (f"the compile cache {cache} is not writable: set "
                                                        "RLED_REDUNDANT_CACHE to a folder you can write.")


def test_every_error_is_one_line_and_debug_shows_its_traceback(tmp_path, capsys, monkeypatch):
    from rled_redundant import cli

    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nhorizon = inf\n")
    assert main(["run", str(bad), "--quiet"]) == 2
    one_error_line(capsys.readouterr().err)
    with pytest.raises(RledError, match="simulation.horizon = inf"):  # --debug: the exception and its traceback
        main(["--debug", "run", str(bad), "--quiet"])

    def bug(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli.scenarios, "command", bug)
    assert main(["scenarios"]) == 2
    assert capsys.readouterr().err == ("rled-redundant: internal error: RuntimeError: a bug (run again with --debug "
                                       "for the traceback, and please report it)\n")
    with pytest.raises(RuntimeError, match="a bug"):
        main(["--debug", "scenarios"])

@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_a_learning_runs_summary_says_what_the_networks_do_and_lap_by_lap(tmp_path, capsys):
    """paper_learning over two short laps (its period shortened by a faster reference): the
    lap-by-lap L²[e] and the networks' line, from the saved results."""
    scenario = tmp_path / "fast.toml"
    scenario.write_text('extends = "paper_learning"\n[reference]\nfrequency = [5.0, 10.0]\namplitude = 0.02\n')
    period = 2 * 3.141592653589793 / 5
    horizon = math.ceil(2e3 * period) / 1e3  # two laps, to the next whole step of 1 ms
    code = main(["run", str(scenario), "--horizon", str(horizon), "--out", str(tmp_path / "o"),
                 "--quiet", *INTERPRETED])
    assert code == 0
    out = capsys.readouterr().out
    res = Results.load(next((tmp_path / "o").glob("*.npz")))
    laps = metrics.l2_per_lap(res)
    assert len(laps) == 2 and res.config["reference_period"] == pytest.approx(period)
    assert f"L²[e] lap by lap (2 laps): {1e3 * laps[0]:.3g}, {1e3 * laps[1]:.3g} mm" in out
    net = metrics.networks(res)
    assert net["xi_max_min"] > 0.1 and net["W_norm"] > 1e-3
    assert (f"networks: largest basis value ≥ {net['xi_max_min']:.2g} (first), ≥ {net['xi1_max_min']:.2g} (second) "
            f"all along; ‖Ŵ‖ = {net['W_norm']:.3g}, ‖Ŵ₁‖ = {net['W1_norm']:.3g} at the end") in out
    assert f"they supply {100 * net['share']:.0f} % of the unknown torque" in out


# ---- every ending keeps the run; the output held; --dt keeps a sampled controller's rate


@linux_only
@pytest.mark.parametrize("signum, status", [(15, 143), (1, 129)], ids=["SIGTERM", "SIGHUP"])
def test_a_run_stopped_by_a_signal_keeps_its_samples_and_says_so(tmp_path, signum, status):
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "rled_redundant.cli", "run", "paper", "--horizon", "20", "--engine",
                             "interpreted", "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        while "paper" not in proc.stderr.readline():  # its first progress line: the run is going
            assert proc.poll() is None, "the run ended before it was signalled"
        time.sleep(1.0)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    name = signal.Signals(signum).name
    assert proc.returncode == status, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    saved = Results.load(tmp_path / "paper-g1-proposed.npz")
    assert saved.status.startswith("interrupted at t = ") and saved.status.endswith(f"({name})")
    assert 0 < saved.t.size and saved.final_time < 20.0
    assert "the run interrupted at t = " in err and f"({name})" in err and "samples before that are in" in err
    assert "L²[e]" in out  # the summary of what it had


def test_a_run_whose_results_cannot_be_written_still_prints_its_summary(tmp_path, capsys, monkeypatch):
    import errno

    args = ["run", "paper", "--horizon", "0.02", "--engine", "interpreted", "--out", str(tmp_path), "--quiet"]
    assert main(args) == 0
    path = tmp_path / "paper-g1-proposed.npz"
    before = path.read_bytes()
    capsys.readouterr()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("numpy.savez", full)
    assert main([*args, "--force"]) == 2
    captured = capsys.readouterr()
    assert "L²[e]" in captured.out and "verdict" in captured.out  # the summary, whatever the disk
    assert one_error_line(captured.err).startswith(f"cannot write {path}: No space left on device (the earlier file")
    assert path.read_bytes() == before


def test_two_runs_of_one_name_at_once_never_replace_each_other(tmp_path, capsys, held_by_another):
    other = held_by_another(tmp_path / "paper-g1-proposed.npz")
    assert main(["run", "paper", "--horizon", "0.02", "--engine", "interpreted", "--out", str(tmp_path),
                 "--quiet"]) == 2
    assert f"is being written by pid {other.pid}" in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "paper-g1-proposed.npz").exists()


def test_dt_keeps_a_sampled_controllers_rate(tmp_path, capsys):
    from rled_redundant.cli.run import scenario_for

    sampled = tmp_path / "sampled.toml"
    sampled.write_text('extends = "paper"\n[simulation]\ndt = 1e-3\ncontrol_period = 4\n')
    parse = build_parser().parse_args
    finer = scenario_for(parse(["run", str(sampled), "--dt", "5e-4"])).simulation
    assert (finer.dt, finer.control_period) == (5e-4, 8)  # still 250 Hz
    assert "keeps the controller's sample period 4 ms: simulation.control_period = 8 steps" in capsys.readouterr().err
    with pytest.raises(RledError, match=r"--dt 0.0003: the controller samples every 4 ms .* give a step that divides"):
        scenario_for(parse(["run", str(sampled), "--dt", "3e-4"]))
    assert scenario_for(parse(["run", "paper", "--dt", "5e-4"])).simulation.control_period is None


def test_a_commands_parser_imports_no_other_commands_modules():
    """``run`` builds its own parser whole and names the others only: the sweeps', tune's, compare's
    and replay's modules stay unimported (a fifth of a second of its start-up); its arguments parse
    as with the whole parser."""
    import subprocess
    import sys

    code = ("import sys; from rled_redundant.cli import build_parser; build_parser(['--debug', 'run', 'paper']); "
            "print(sorted(m for m in ('rled_redundant.sweep', 'rled_redundant.tune', 'rled_redundant.compare', "
            "'rled_redundant.replay', 'rled_redundant.show') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    argv = ["run", "paper", "--horizon", "2", "--engine", "interpreted"]
    assert vars(build_parser(argv).parse_args(argv)) == vars(build_parser().parse_args(argv))
