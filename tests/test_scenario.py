"""Scenarios: the shipped paper scenario carries section 7's values into the closed loop it
builds; its variants (cases, controllers, literal); replacement by dotted keys; files that
extend others; the initial states; a user's own subtask; and scenario files that are wrong
in each way a user can get them wrong, each refused with a message naming the key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from support import massless_tip_urdf

from rled_redundant.adaptation import Modifications
from rled_redundant.engine import simulate
from rled_redundant.exceptions import (
    FrameNotFoundError,
    ParameterError,
    RledError,
    ScenarioError,
    SingularMassMatrixError,
)
from rled_redundant.plant import sinusoids
from rled_redundant.results import Results
from rled_redundant.scenario import (
    PAPER_CASES,
    SECTIONS,
    RobotSpec,
    Scenario,
    build,
    load_scenario,
    paper_scenario,
    run,
    scenario_descriptions,
    scenario_from_dict,
    shipped_scenarios,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "src" / "rled_redundant" / "scenarios"
HORIZON = 0.05
SEED = 11
ENGINE = "interpreted"
#: what a scenario's checks raise: ScenarioError for a key or a table, ParameterError for a value
CHECKS = (ScenarioError, ParameterError)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def paper_setup(paper):
    return build(paper)


def write(tmp_path, text: str, name: str = "scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def first_sample(scenario: Scenario) -> dict:
    """The logged signals at t = 0 of the scenario's closed loop (one step of the engine)."""
    results = run(scenario.replace(**{"simulation.horizon": scenario.simulation.dt}), engine=ENGINE)
    assert results.completed, results.status
    return {name: results[name][0] for name in results.signals}


# ---- the paper's scenario, as built


def test_paper_is_shipped_with_a_description(paper):
    assert "paper" in shipped_scenarios()
    assert paper.name == "paper" and paper.source is None
    assert scenario_descriptions()["paper"] == paper.description != ""
    assert set(scenario_descriptions()) == set(shipped_scenarios())


def test_paper_motors_are_section_7(paper_setup):
    m = paper_setup.system.plant.values.motors
    np.testing.assert_array_equal(m.inductance, [5.0] * 3)         # L = diag(5, 5, 5)
    np.testing.assert_array_equal(m.resistance, [1.0] * 3)         # R = diag(1, 1, 1)
    np.testing.assert_array_equal(m.torque_constant, [2.0] * 3)    # K_m = diag(2, 2, 2)
    np.testing.assert_array_equal(m.back_emf_constant, [0.2] * 3)  # k_v = diag(0.2, 0.2, 0.2)
    assert np.all(np.isinf(m.voltage_limit)) and np.all(np.isinf(m.current_limit))  # the paper has no limits


def test_the_controller_knows_the_motors_up_to_the_stated_factors(paper, paper_setup):
    true, known = paper_setup.system.plant.values.motors, paper_setup.system.controller.values.motors
    factors = {"inductance": 0.9, "resistance": 1.1, "torque_constant": 0.95, "back_emf_constant": 1.05}
    for name, factor in factors.items():
        np.testing.assert_allclose(getattr(known, name), factor * getattr(true, name), rtol=1e-15, err_msg=name)
        np.testing.assert_array_equal(paper.motors.known_scale[name], factor)


def test_paper_arm_is_section_7_and_the_known_model_is_lighter(paper_setup):
    true, known = paper_setup.true_model, paper_setup.known_model
    assert (true.n, true.m) == (3, 2)
    np.testing.assert_allclose(true.task_position(np.zeros(3)), [0.6 + 0.4 + 0.35, 0.0], atol=1e-12)
    assert sum(i.mass for i in true.model.inertias) == pytest.approx(3.6 + 2.6 + 2.0 + 1.0)  # with the 1 kg payload
    assert sum(i.mass for i in known.model.inertias) == pytest.approx(0.9 * (3.6 + 2.6 + 2.0))  # 90 %, no payload
    assert paper_setup.system.known is known and paper_setup.system.plant.values.robot is true


def test_paper_gains_and_networks_are_section_7(paper_setup):
    g = paper_setup.system.controller.values.gains
    np.testing.assert_array_equal(g.alpha, [5.0, 10.0])      # α = diag(5, 10)
    np.testing.assert_array_equal(g.K1, [100.0] * 3)         # K_1 = diag(100, 100, 100)
    np.testing.assert_array_equal(g.Kd1, [0.5] * 3)          # K_d1 = diag(0.5, 0.5, 0.5)
    assert (g.gamma_W, g.gamma_phi, g.gamma_W1, g.gamma_psi) == (1.0, 1.0, 1.0, 1.0)  # Γ = I
    for net, inputs in ((g.network, 4 * 2 + 4 * 3), (g.current_network, 4 * 3)):
        assert net.centers.shape == (5, inputs)              # 5 nodes on y (eq. 25), y₁ (eq. 31)
        np.testing.assert_array_equal(net.centers[:, 0], [-2.0, -1.0, 0.0, 1.0, 2.0])   # centres −2…2
        np.testing.assert_allclose(net.inv_denominator, 1.0 / (2 * 0.2 ** 2))           # σ = 0.2, 2σ²
        np.testing.assert_array_equal(net.input_scale, 1.0)                               # raw inputs
    assert paper_setup.system.dims == {"n": 3, "m": 2, "N": 5, "N1": 5, "f": 3, "y": 20, "y1": 12}


@pytest.mark.parametrize("t", [0.0, 0.7, 3.1, 11.0])
def test_paper_reference_and_disturbances_are_eqs_46_and_47(paper_setup, t):
    ref = paper_setup.system.reference
    z_d = ref.law(t, ref.values).z_d
    np.testing.assert_allclose(z_d, [0.45 + 0.2 * math.cos(0.5 * t), 0.57 + 0.2 * math.sin(t)], atol=1e-15)
    plant = paper_setup.system.plant.values
    T_d = sinusoids(t, plant.torque_disturbance)
    np.testing.assert_allclose(T_d, [4 * math.cos(2 * t), math.sin(t) + math.cos(2 * t), 2 * math.sin(t)], atol=1e-14)
    np.testing.assert_allclose(sinusoids(t, plant.voltage_disturbance), [0.5 * math.sin(t)] * 3, atol=1e-15)
    assert (plant.friction.coulomb, plant.friction.viscous, plant.friction.kind) == (0.5, 0.5, "aligned")


def test_the_configuration_says_what_was_built(paper_setup):
    config = paper_setup.config
    assert config["scenario"] == paper_setup.scenario.to_dict()
    assert config["controller"]["kind"] == "proposed" and config["robot"]["urdf"] == "planar_3r"
    np.testing.assert_array_equal(config["x0"]["q"], paper_setup.system.plant.initial.q)
    assert config["unused_controller_keys"] == []
    base = build(paper_scenario("g1", "baseline"))
    assert "Kd1" in base.config["unused_controller_keys"]  # the proposed controller's gains, kept in one file


# ---- the variants of the paper's scenario


@pytest.mark.parametrize("case", ["g1", "g2", "g3"])
@pytest.mark.parametrize("controller", ["proposed", "baseline"])
def test_paper_scenario_cases_and_controllers(case, controller, paper):
    s = paper_scenario(case, controller)
    assert s.subtask.kind == {"g1": "none", "g2": "manipulability", "g3": "case3_text"}[case] == PAPER_CASES[case]
    assert s.controller.kind == controller
    assert s.name == f"paper-{case}-{controller}"
    # the rest is paper.toml's
    assert s.replace(**{"subtask.kind": "none", "controller.kind": "proposed", "name": "paper",
                        "controller.feedforward": paper.controller.gains.feedforward.value}) == paper
    if controller == "baseline":
        assert "feedforward" in s.controller.unused  # the proposed controller's key: the baseline has none


def test_literal_variant_is_the_text_as_printed(paper):
    s = paper_scenario("g2", variant="literal")
    gains = s.controller.gains
    assert gains.modifications == Modifications() and gains.modifications.is_literal
    assert gains.feedforward.value == "none"
    assert s.name == "paper-g2-proposed-literal"
    assert not paper.controller.gains.modifications.is_literal  # paper.toml departs from it
    assert s.replace(**{"controller.modifications": paper.controller.gains.modifications,
                        "controller.feedforward": "filter", "name": paper.name, "subtask.kind": "none"}) == paper


@pytest.mark.parametrize("start", ["on_path", "rest_on_path", "rest_offset"])
def test_paper_scenario_starts(start):
    assert paper_scenario("g1", start=start).initial.kind.value == start


@pytest.mark.parametrize("kwargs, match", [
    ({"case": "g4"}, r"Unknown paper case 'g4'.*g1, g2, g3"),
    ({"variant": "faithful"}, r"Unknown variant 'faithful'.*'reproduction' or 'literal'"),
    ({"controller": "pid"}, r"controller\.kind = 'pid' is not known.*baseline.*proposed"),
    ({"start": "anywhere"}, r"initial\.kind = 'anywhere' is not one of \['on_path', 'rest_on_path', 'rest_offset'\]"),
])
def test_paper_scenario_refuses_what_it_does_not_know(kwargs, match):
    with pytest.raises(CHECKS, match=match):
        paper_scenario(**kwargs)


# ---- replace, to_dict


def test_replace_changes_nested_keys_only(paper):
    s = paper.replace(**{"controller.network.width": 0.5, "simulation.horizon": 3.0, "controller.K1": 50.0})
    assert s.controller.gains.network.width == 0.5
    assert s.controller.gains.current_network.width == paper.controller.gains.current_network.width == 0.2
    assert s.controller.gains.network.nodes == paper.controller.gains.network.nodes
    assert s.simulation.horizon == 3.0 and s.simulation.dt == paper.simulation.dt
    assert s.controller.gains.K1 == 50.0 and s.controller.gains.alpha == paper.controller.gains.alpha
    assert paper.controller.gains.network.width == 0.2 and paper.simulation.horizon == 20.0  # the original is intact
    assert s.to_dict()["controller"]["network"] == {**paper.to_dict()["controller"]["network"], "width": 0.5}


def test_replace_takes_whole_tables_and_parameters_objects(paper):
    s = paper.replace(**{"controller.modifications": Modifications(delta_floor=0.5)})
    assert s.controller.gains.modifications == Modifications(delta_floor=0.5)  # the table replaced as a whole
    s = paper.replace(robot=RobotSpec(urdf="planar_4r", gravity=(0.0, 0.0, -9.81)),
                      plant={}, **{"initial.q_guess": (0.3, 0.8, 0.6, 0.4), "controller.K1": (100.0, 40.0, 10.0, 3.0)})
    assert s.robot.urdf == "planar_4r" and build(s).true_model.n == 4


@pytest.mark.parametrize("changes, match", [
    ({"controller.K2": 1.0}, r"Unknown key\(s\) controller\.K2; a proposed controller takes: K1, Kd1, alpha"),
    ({"controller.network.sigma": 0.2}, r"controller\.network\.sigma.*takes: centers, form, high, input_scale"),
    ({"solver.kind": "rk4"}, r"'solver' is not a section of a scenario; sections: robot, motors"),
    ({"simulation.horizon.x": 1.0}, r"'simulation\.horizon\.x': horizon is not a table"),
    ({"simulation.horizon": "20 s"}, r"simulation\.horizon = '20 s'.*give a number in s"),
    ({"motors.inductance": -1.0}, r"motors\.inductance = -1\.0 \[H\]: every entry must be positive"),
])
def test_replace_refuses_a_wrong_key_or_value_by_name(paper, changes, match):
    with pytest.raises(CHECKS, match=match):
        paper.replace(**changes)


def test_a_scenario_survives_to_dict_and_back():
    s = paper_scenario("g3", "baseline", start="rest_offset")
    assert scenario_from_dict(s.to_dict()) == s
    assert scenario_from_dict(s.to_dict()) != paper_scenario("g3", "baseline")


# ---- the initial states


@pytest.mark.parametrize("case", ["g1", "g2", "g3"])
def test_on_path_start_has_no_error_of_any_kind(case):
    s = first_sample(paper_scenario(case, start="on_path"))
    np.testing.assert_allclose(s["e"], 0.0, atol=1e-10)    # tip on z_d(0)
    np.testing.assert_allclose(s["r"], 0.0, atol=1e-8)     # moving with the reference joint velocity
    np.testing.assert_allclose(s["e1"], 0.0, atol=1e-8)    # drives carrying I_d(0)
    assert np.linalg.norm(s["v"]) > 0.1                      # (which is not rest)


@pytest.mark.parametrize(("start", "offset"), [("rest_on_path", 0.0), ("rest_offset", 0.05)])
def test_rest_starts(start, offset):
    setup = build(paper_scenario("g1", start=start))
    x0 = setup.system.plant.initial
    assert not x0.v.any() and not x0.I.any()
    s = first_sample(setup.scenario)
    np.testing.assert_allclose(s["e"], [0.0, offset], atol=1e-10)  # default direction: below the path


def test_rest_offset_direction_and_size():
    s = paper_scenario("g1", start="rest_offset").replace(**{"initial.offset": 0.03, "initial.direction": (3.0, 4.0)})
    # e = z_d − z = −offset · direction / ‖direction‖
    np.testing.assert_allclose(first_sample(s)["e"], [-0.018, -0.024], atol=1e-10)


def test_q_guess_chooses_the_branch():
    up = build(paper_scenario("g1")).system.plant.initial.q
    down = build(paper_scenario("g1").replace(**{"initial.q_guess": (1.5, -0.9, -0.9)})).system.plant.initial.q
    assert up[1] > 0 > down[1]  # the same tip, elbow up or down
    model = build(paper_scenario("g1")).true_model
    np.testing.assert_allclose(model.task_position(up), model.task_position(down), atol=1e-10)


def test_a_singular_start_is_refused_naming_what_to_change():
    s = paper_scenario("g1").replace(**{"initial.q_guess": (0.0, 0.0, 0.0), "reference.center": (1.15, 0.0),
                                        "reference.amplitude": (0.2, 0.0)})  # z_d(0) is the stretched arm's tip
    with pytest.raises(RledError, match=r"singular.*initial\.q_guess"):
        build(s)


# ---- files: defaults, extends, a user's subtask


def test_a_partial_file_keeps_the_defaults(tmp_path):
    s = load_scenario(write(tmp_path, "name = 'mine'\n[simulation]\nhorizon = 3.0\n"))
    assert s.name == "mine" and s.simulation.horizon == 3.0 and s.simulation.dt == 1e-3
    assert s.source == tmp_path / "scenario.toml"
    setup = build(s)
    assert setup.true_model.n == 3 and setup.scenario.controller.kind == "proposed"


def test_a_file_with_no_table_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match=r"has no tables.*extends = \"paper\""):
        load_scenario(write(tmp_path, "name = 'defaults'\n"))


def test_a_missing_file_lists_the_shipped_scenarios(tmp_path):
    with pytest.raises(ScenarioError, match=r"Scenario file not found: .*nope\.toml.*Shipped scenarios: .*paper"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"No shipped scenario 'nope'.*paper"):
        load_scenario("nope")
    with pytest.raises(ScenarioError, match=r"it is a folder"):
        load_scenario(tmp_path)


def test_a_file_extending_the_paper_changes_only_what_it_states(tmp_path, paper):
    # the variant keeps every other key of paper.toml (the feedforward, the networks' other
    # keys), where a file without `extends` would take the dataclass defaults
    path = write(tmp_path, 'extends = "paper"\nname = "faster"\n[controller]\nK1 = 50.0\n'
                           '[controller.network]\nnodes = 7\n[simulation]\nhorizon = 2.0\n', "variant.toml")
    variant = load_scenario(path)
    g, pg = variant.controller.gains, paper.controller.gains
    assert variant.name == "faster"
    assert g.K1 == 50.0 and variant.simulation.horizon == 2.0 and g.network.nodes == 7
    assert g.network.width == pg.network.width and g.feedforward == pg.feedforward
    assert variant.replace(**{"name": paper.name, "controller.K1": pg.K1, "controller.network.nodes": 5,
                              "simulation.horizon": paper.simulation.horizon}) == paper
    # a file next to it may be extended by its relative path, and so on down a chain
    write(tmp_path, 'extends = "variant.toml"\n[controller]\nKd1 = 1.0\n', "child.toml")
    child = load_scenario(tmp_path / "child.toml")
    assert child.controller.gains.Kd1 == 1.0 and child.controller.gains.K1 == 50.0 and child.name == "faster"


def test_extends_cycles_and_unknown_bases_are_refused(tmp_path):
    write(tmp_path, 'extends = "b.toml"\n', "a.toml")
    write(tmp_path, 'extends = "a.toml"\n', "b.toml")
    with pytest.raises(ScenarioError, match="extend each other in a cycle"):
        load_scenario(tmp_path / "a.toml")
    write(tmp_path, 'extends = "nowhere"\n', "c.toml")
    with pytest.raises(ScenarioError, match="No shipped scenario 'nowhere'.*paper"):
        load_scenario(tmp_path / "c.toml")
    write(tmp_path, 'extends = "sub/missing.toml"\n', "d.toml")
    with pytest.raises(ScenarioError, match=r"extends = 'sub/missing\.toml'.*relative to the file that names it"):
        load_scenario(tmp_path / "d.toml")
    write(tmp_path, "extends = 3\n[simulation]\nhorizon = 1.0\n", "e.toml")
    with pytest.raises(ScenarioError, match="extends = 3 must name a shipped scenario or a file"):
        load_scenario(tmp_path / "e.toml")


def test_a_subtask_of_ones_own_from_a_file_next_to_the_scenario(tmp_path):
    (tmp_path / "my_laws.py").write_text(
        "import numpy as np\n\n"
        "def towards(q, v, known, p):\n"
        "    \"\"\"g = −k (q − q*): the joints pulled towards q*.\"\"\"\n"
        "    return -p.gain * (q - p.target), -p.gain * v\n")
    path = write(tmp_path, 'extends = "paper"\n[subtask]\nkind = "my_laws.py:towards"\ngain = 2.0\n'
                           'target = [0.3, 0.9, 0.9]\n[simulation]\nhorizon = 0.02\n')
    s = load_scenario(path)
    assert s.subtask.kind == "my_laws.py:towards"
    results = run(s, engine=ENGINE)
    assert results.completed, results.status
    np.testing.assert_allclose(results["g"], -2.0 * (results["q"] - [0.3, 0.9, 0.9]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(results["g_dot"], -2.0 * results["v"], rtol=1e-12, atol=1e-15)
    assert results.config["scenario"]["subtask"] == {"kind": "my_laws.py:towards", "gain": 2.0,
                                                     "target": [0.3, 0.9, 0.9]}


@pytest.mark.parametrize("kind, match", [
    ("missing.py:towards", r"subtask\.kind = 'missing\.py:towards': the file .*missing\.py does not exist"),
    ("my_laws.py:nothing", r"subtask\.kind = 'my_laws\.py:nothing': my_laws\.py has no 'nothing'"),
    ("my_laws.py:NUMBER", r"subtask\.kind = 'my_laws\.py:NUMBER' is not a function"),
    ("my_laws.py:towards", r"subtask\.gain = 'big'"),
])
def test_a_subtask_of_ones_own_that_cannot_be_used_is_refused_by_name(tmp_path, kind, match):
    (tmp_path / "my_laws.py").write_text("NUMBER = 3\n\ndef towards(q, v, known, p):\n    return -q, -v\n")
    path = write(tmp_path, f'extends = "paper"\n[subtask]\nkind = "{kind}"\ngain = "big"\n')
    with pytest.raises(CHECKS, match=match):
        load_scenario(path)


# ---- files that are wrong


@pytest.mark.parametrize(("text", "match"), [
    ("[controller]\nK2 = 1.0\n", r"Unknown key\(s\) controller\.K2"),
    ("[controller.network]\nsigma = 0.2\n", r"controller\.network\.sigma"),
    ("[controller.modifications]\nsigma = 0.1\n", r"controller\.modifications\.sigma.*takes: bound_max"),
    ("[plant]\nfriction = 0.5\n", r"plant\.friction;"),
    ("[simulation]\nhorizon = \"20 s\"\n", r"simulation\.horizon = '20 s'.*give a number in s"),
    ("[simulation]\nhorizon = true\n", r"simulation\.horizon = True: true/false is not a number"),
    ("[motors]\ninductance = \"5 H\"\n", r"motors\.inductance = '5 H'.*give a number in H"),
    ("[motors]\ninductance = -1.0\n", r"motors\.inductance = -1\.0 \[H\]: every entry must be positive"),
    ("[motors]\nknown_scale = { capacitance = 2.0 }\n", r"motors\.known_scale has unknown keys \['capacitance'\]"),
    ("[simulation]\ndt = 0.0\n", r"simulation\.dt = 0\.0 \[s\]: every entry must be positive"),
    ("[simulation]\ndt = 1.0\nhorizon = 0.5\n", r"simulation\.dt = 1\.0 s is longer than the horizon"),
    ("[simulation]\nlog_every = 1.5\n", r"simulation\.log_every = 1\.5: give a whole number"),
    ("[simulation]\ncontrol_period = 2.5\n", r"simulation\.control_period = 2\.5: give a whole number of steps"),
    ("simulation = 3\n", r"\[simulation\] must be a table"),
    ("[simulation]\nhorizon = \n", r"is not valid TOML"),
    ("[controller\nK1 = 1\n", r"is not valid TOML"),
    ("[controller]\nkind = 'pid'\n",
     r"controller\.kind = 'pid' is not known; use one of \['baseline', 'baseline_torque', 'cascade', 'proposed', 'proposed_without_networks'\]"),
    ("[controller]\nbaseline_plant = 'torque'\n",
     r"controller\.baseline_plant is no longer a key: .* controller\.kind = 'baseline_torque'"),
    ("[controller]\nfeedforward = 'magic'\n", r"controller\.feedforward = 'magic' is not one of \['none', 'filter'\]"),
    ("[controller]\nalpha = [5.0, -10.0]\n",
     r"controller\.alpha = \[5\.0, -10\.0\] \[1/s\]: every entry must be positive"),
    ("[controller]\nmodifications = 3\n", r"controller\.modifications must be a table"),
    ("[controller.current_network]\nform = 'cubic'\n", r"controller\.current_network\.form = 'cubic'"),
    ("[controller.network]\nnodes = 0\n", r"controller\.network\.nodes"),
    ("[controller]\nphi0 = [1.0, 2.0]\n", r"controller\.phi0 = \[1\.0, 2\.0\]: give 4 numbers"),
    ("[initial]\nkind = 'anywhere'\n", r"initial\.kind = 'anywhere'"),
    ("[subtask]\nkind = 'dance'\n", r"subtask\.kind = 'dance' is not known; use one of .*'manipulability'"),
    ("[subtask]\nkind = 'linear'\n", r"\[subtask\] is missing subtask\.matrix"),
    ("[subtask]\nkind = 'manipulability'\ngain = 'big'\n", r"subtask\.gain = 'big'"),
    ("[subtask]\nkind = 'case3_text'\ngain = 1.0\n", r"Unknown key\(s\) subtask\.gain"),
    ("[reference]\nkind = 'square'\n", r"reference\.kind = 'square' is not known; use one of \['circle', 'sinusoid'\]"),
    ("[reference]\nradius = 0.1\n", r"reference\.radius for a sinusoid reference; \[reference\] takes:.*center"),
    ("[robot]\ntask = 'orientation'\n", r"robot\.task = 'orientation' is not one of \['planar', 'position', 'pose'\]"),
    ("[robot]\nlocked_joints = 'joint1'\n", r"robot\.locked_joints = 'joint1': give a list of joint names"),
    ("[plant]\nfriction_kind = 'sticky'\n",
     r"plant\.friction_kind = 'sticky' is not one of \['aligned', 'per_joint'\]"),
    ("[sweep]\nmass = [1.2, 0.8]\n", r"sweep\.mass = \(1\.2, 0\.8\): give \[low, high\] with low <= high"),
    ("[sweep]\ncontrollers = ['pid']\n", r"sweep\.controllers = \['pid'\]: name each of \['baseline', 'baseline_torque', 'cascade', 'proposed', 'proposed_without_networks'\]"),
    ("[solver]\nkind = 'rk4'\n", r"has no tables"),
    ("name = 'x'\nsolver = 1\n[simulation]\nhorizon = 1.0\n", r"Unknown top-level key\(s\) \['solver'\]"),
    ("name = 3\n[simulation]\nhorizon = 1.0\n", r"name = 3: give a string"),
])
def test_bad_files_are_refused_when_loaded(tmp_path, text, match):
    with pytest.raises(CHECKS, match=match):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize(("text", "match"), [
    ("[plant]\ntorque_disturbance = { frequencies = [1.0] }\n",
     r"plant\.torque_disturbance\.sine has shape \(0,\) but needs \(3, 1\)"),
    ("[controller.network]\ninput_scale = [1.0, 2.0]\n",
     r"controller\.network\.input_scale has shape \(2,\) but needs \(20,\)"),
    ("[controller]\nalpha = [5.0, 10.0, 3.0]\n", r"controller\.alpha has shape \(3,\) but needs \(2,\)"),
    ("[controller]\nK1 = [1.0, 2.0]\n", r"controller\.K1 has shape \(2,\) but needs \(3,\)"),
    ("[initial]\nq_guess = [0.1, 0.2]\n", r"initial\.q_guess has shape \(2,\) but needs \(3,\)"),
    ("[initial]\nkind = 'rest_offset'\ndirection = [0.0, 0.0]\n", r"initial\.direction must be a non-zero vector"),
    ("[reference]\ncenter = [0.45, 0.57, 0.1]\n", r"reference\.center has shape \(3,\) but needs \(2,\)"),
    ("[reference]\nkind = 'circle'\n", r"\[reference\] gives 3 coordinates but robot\.task = 'planar' needs 2"),
    ("[reference]\nrotation_rate = 0.1\n", r"orientation.*apply to robot\.task = 'pose' only"),
    ("[robot]\ntip_frame = 'hand'\n", r"Tip frame 'hand' is not in planar_3r\. Frames that exist: .*tool"),
    ("[robot]\nurdf = 'nope.urdf'\n", r"URDF file not found: .*nope\.urdf.*shipped robot names: .*planar_3r"),
    ("[subtask]\nkind = 'case3_text'\n[robot]\nurdf = 'planar_4r'\n[initial]\nq_guess = [0.3, 0.8, 0.6, 0.4]\n",
     r"subtask case3_text is the paper's eq\. 49 for its 3R arm, but this arm has n = 4"),
])
def test_bad_values_are_refused_when_built(tmp_path, text, match):
    """Values that only mean something once the robot is built are checked by build(), with
    a message of the same kind (the rest of the file is the defaults, which build)."""
    scenario = load_scenario(write(tmp_path, text))
    with pytest.raises(RledError, match=match):
        build(scenario)


def test_every_section_is_a_table_of_its_own():
    assert SECTIONS == ("robot", "motors", "plant", "known_model", "reference", "subtask", "controller", "initial",
                        "simulation", "sensors", "sweep", "verdict")
    for section in SECTIONS:
        with pytest.raises(ScenarioError, match=rf"\[{section}\] must be a table"):
            Scenario({section: [1, 2]})


def test_a_mass_matrix_singular_at_the_start_is_named_not_taken_for_a_singular_jacobian(tmp_path):
    urdf = massless_tip_urdf(tmp_path)
    with pytest.raises(SingularMassMatrixError) as info:
        build(paper_scenario("g1").replace(**{"robot.urdf": str(urdf)}))
    message = str(info.value)
    assert message.startswith(f"The mass matrix M(q) of {urdf} is singular at q = ")
    assert ("joint3 moves no inertia (M[joint3, joint3] = 0: the links it carries have no mass and no inertia about "
            "its axis), so the forward dynamics (eq. 6) do not exist. Give the links moved by joint3 a mass") in message
    assert "Jacobian" not in message


def test_ctrl_c_in_the_step_check_is_an_interruption_not_a_verdict(monkeypatch):
    """--check-step reruns the first second; the engine makes Ctrl-C there the rerun's status,
    which the verdict took for a step that moves e by inf % ("invalid"), the command then exiting 0."""
    from rled_redundant.scenario import judging as scenario_module

    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    results = simulate(setup.system, setup.scenario.simulation, config=setup.config, engine=ENGINE)

    def ctrl_c_in_the_rerun(system, options, **kwargs):  # what the engine returns when Ctrl-C comes mid-run
        return Results(t=results.t[:5], signals={k: v[:5] for k, v in results.signals.items()},
                       status="interrupted at t = 0.004 s (Ctrl-C)")

    monkeypatch.setattr(scenario_module, "simulate", ctrl_c_in_the_rerun)
    with pytest.raises(KeyboardInterrupt):
        scenario_module.judge_run(setup, results, engine=ENGINE, check_step=True)


def test_a_subtask_that_needs_joint_limits_refuses_an_arm_without_them(tmp_path):
    s = load_scenario("planar_4r").replace(subtask={"kind": "joint_limits", "gain": 1.0})
    build(s)  # the generated arm has limits
    s = load_scenario("ur5_circle").replace(**{"subtask": {"kind": "case3_text"}})
    with pytest.raises((ScenarioError, ParameterError), match=r"case3_text.*n = 6 joints.*kind = 'linear'"):
        build(s)


def _mutated(tmp_path, name: str, old: str, new: str) -> Path:
    text = (SCENARIOS / f"{name}.toml").read_text()
    assert text.count(old) == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name, old, new, message", [
    ("panda_circle", "radius = 0.1 ", "raduis = 0.1 ", r"reference\.raduis.*takes:.*radius"),
    ("panda_circle", "radius = 0.1 ", 'radius = "10 cm" ', r"reference\.radius = '10 cm'.*number in m"),
    ("panda_circle", "frequency = 0.25 ", 'frequency = "0.25 Hz" ', r"reference\.frequency = '0\.25 Hz'.*in Hz"),
    ("panda_circle", "supply_voltage = 48.0 ", 'supply_voltage = "48 V" ', r"motors\.supply_voltage.*in V"),
    ("panda_circle", 'task = "position"', 'task = "positon"', r"robot\.task = 'positon'.*'position'"),
    ("panda_circle", "center = [-0.1, 0.0, 0.0] ", "center = [-0.1, 0.0] ",
     r"reference\.center = \[-0\.1, 0\.0\]: give 3 numbers"),
    ("panda_circle", 'kind = "circle" ', 'kind = "circel" ', r"reference\.kind = 'circel' is not known"),
    ("ur5_circle", "gain = 5.0", "gain = 5.0\nweight = 1.0", r"subtask\.weight"),
    ("panda_pose", "rotation_amplitude = 0.3 ", 'rotation_amplitude = "0.3 rad" ',
     r"reference\.rotation_amplitude = '0\.3 rad'"),
    ("panda_pose", 'task = "pose" ', 'task = "position" ', r"orientation.*robot\.task = 'pose'"),
    ("planar_4r", "K1 = [100.0", "K_1 = [100.0", r"controller\.K_1"),
    ("planar_4r", "K1 = [100.0, 40.0, 10.0, 3.0]", "K1 = [100.0, 40.0, 10.0]", r"controller\.K1 has shape \(3,\)"),
])
def test_scenario_mistakes_in_the_arm_files_name_the_key(tmp_path, name, old, new, message):
    path = _mutated(tmp_path, name, old, new)
    with pytest.raises((ScenarioError, ParameterError), match=message):
        build(load_scenario(path))


def test_a_missing_tip_frame_in_a_file_falls_back_to_the_default_and_lists_the_frames(tmp_path):
    path = _mutated(tmp_path, "panda_circle", 'tip_frame = "panda_hand"\n', "")
    with pytest.raises(FrameNotFoundError, match="Tip frame 'tool' is not in panda.*panda_hand"):
        build(load_scenario(path))


def test_a_law_that_fails_only_at_a_later_start_is_said_by_name(tmp_path):
    """The start's evaluations at t = 0 share one composition (checked once, at rest); a law that
    raises at a later one — here a subtask that refuses a moving arm, met when the start moves
    with the path — is still said by its name and file, as the composition's check says it."""
    from rled_redundant.exceptions import LawError

    (tmp_path / "picky_laws.py").write_text(
        "import numpy as np\n\n\ndef picky(q, v, known, p):\n    if np.any(v != 0.0):\n"
        "        raise ValueError('a moving arm')\n    return -p.gain * (q - p.target), -p.gain * v\n")
    path = tmp_path / "picky.toml"
    path.write_text('extends = "paper"\n[subtask]\nkind = "picky_laws.py:picky"\ngain = 2.0\n'
                    'target = [0.3, 0.9, 0.9]\n')
    with pytest.raises(LawError, match="picky") as caught:
        build(load_scenario(path))
    assert "a moving arm" in str(caught.value)
