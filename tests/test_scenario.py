"""Scenarios: the shipped paper scenario carries section 7's values; its variants; nested
replacement; the initial states; and scenario files that are wrong in each way a user can
get them wrong, each refused with a message naming the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rled_redundant.adaptation import Modifications
from rled_redundant.controllers.task_space import task_space_terms
from rled_redundant.exceptions import ScenarioError
from rled_redundant.scenario import (
    PAPER_CASES,
    build,
    load_scenario,
    paper_scenario,
    scenario_from_dict,
    shipped_scenarios,
)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def paper_setup(paper):
    return build(paper)


def test_paper_is_shipped(paper):
    assert "paper" in shipped_scenarios()
    assert paper.name == "paper"


def test_paper_motors_are_section_7(paper_setup):
    m = paper_setup.plant.motors
    np.testing.assert_array_equal(m.inductance, [5.0] * 3)         # L = diag(5, 5, 5)
    np.testing.assert_array_equal(m.resistance, [1.0] * 3)         # R = diag(1, 1, 1)
    np.testing.assert_array_equal(m.torque_constant, [2.0] * 3)    # K_m = diag(2, 2, 2)
    np.testing.assert_array_equal(m.back_emf_constant, [0.2] * 3)  # k_v = diag(0.2, 0.2, 0.2)


def test_the_controller_knows_the_motors_up_to_the_stated_factors(paper, paper_setup):
    true, known = paper_setup.plant.motors, paper_setup.controller.motors
    for name in ("inductance", "resistance", "torque_constant", "back_emf_constant"):
        factor = paper.motors.known_scale.get(name, 1.0)
        np.testing.assert_allclose(getattr(known, name), factor * getattr(true, name), rtol=1e-15, err_msg=name)


def test_paper_arm_is_section_7(paper_setup):
    model = paper_setup.plant.model
    assert (model.n, model.m) == (3, 2)
    np.testing.assert_allclose(model.task_position(np.zeros(3)), [0.6 + 0.4 + 0.35, 0.0], atol=1e-12)
    masses = sum(inertia.mass for inertia in model.model.inertias)
    assert masses == pytest.approx(3.6 + 2.6 + 2.0 + 1.0)  # links and the 1 kg payload


def test_paper_gains_and_networks_are_section_7(paper_setup):
    c = paper_setup.controller
    g = c.stage.gains
    np.testing.assert_array_equal(g.alpha, [5.0, 10.0])      # α = diag(5, 10)
    np.testing.assert_array_equal(g.K1, [100.0] * 3)         # K_1 = diag(100, 100, 100)
    np.testing.assert_array_equal(c.Kd1, [0.5] * 3)          # K_d1 = diag(0.5, 0.5, 0.5)
    assert g.gamma_W == 1.0 and g.gamma_phi == 1.0           # Γ_W = I_5, Γ_φ = I
    assert c.current_gains.gamma_W1 == 1.0 and c.current_gains.gamma_psi == 1.0
    for net in (c.stage.network, c.current_network):
        assert net.nodes == 5                                # 5 nodes
        np.testing.assert_array_equal(net.centers[:, 0], [-2.0, -1.0, 0.0, 1.0, 2.0])  # centres −2…2
        np.testing.assert_array_equal(net.widths, [0.2] * 5)  # σ = 0.2
    assert c.stage.network.input_dim == 4 * 2 + 4 * 3


@pytest.mark.parametrize("t", [0.0, 0.7, 3.1, 11.0])
def test_paper_reference_and_disturbance_are_eqs_46_and_47(paper_setup, t):
    z, _, _ = paper_setup.controller.stage.reference.sample(t)
    np.testing.assert_allclose(z, [0.45 + 0.2 * math.cos(0.5 * t), 0.57 + 0.2 * math.sin(t)], atol=1e-15)
    Td = paper_setup.plant.torque_disturbance(t)
    np.testing.assert_allclose(Td, [4 * math.cos(2 * t), math.sin(t) + math.cos(2 * t), 2 * math.sin(t)], atol=1e-14)


@pytest.mark.parametrize("case", ["g1", "g2", "g3"])
@pytest.mark.parametrize("controller", ["proposed", "baseline"])
def test_paper_scenario_cases_and_controllers(case, controller):
    s = paper_scenario(case, controller)
    assert s.subtask.kind == {"g1": "none", "g2": "manipulability", "g3": "case3_text"}[case]
    assert s.subtask.kind == PAPER_CASES[case]
    assert s.controller.kind == controller
    assert s.name == f"paper-{case}-{controller}"
    if controller == "baseline":
        assert s.controller.feedforward == "none"  # the baseline ignores the motors


def test_literal_variant_is_the_text_as_printed(paper):
    s = paper_scenario("g2", variant="literal")
    assert s.controller.modifications == Modifications() and s.controller.modifications.is_literal
    assert s.controller.feedforward == "none"
    assert s.name.endswith("-literal")
    # everything else is the reproduction's
    assert s.replace(**{"controller.modifications": paper.controller.modifications,
                        "controller.feedforward": paper.controller.feedforward,
                        "name": paper.name, "subtask.kind": "none"}) == paper


def test_paper_scenario_refuses_unknown_cases_and_variants():
    with pytest.raises(ScenarioError, match="Unknown paper case 'g4'.*g1, g2, g3"):
        paper_scenario("g4")
    with pytest.raises(ScenarioError, match="Unknown variant 'faithful'"):
        paper_scenario("g1", variant="faithful")


def test_replace_changes_nested_fields_only(paper):
    s = paper.replace(**{"controller.network.width": 0.5, "simulation.horizon": 3.0, "controller.K1": 50.0})
    assert s.controller.network.width == 0.5
    assert s.controller.current_network.width == paper.controller.current_network.width
    assert s.simulation.horizon == 3.0 and s.simulation.dt == paper.simulation.dt
    assert s.controller.K1 == 50.0
    assert paper.controller.network.width == 0.2 and paper.simulation.horizon != 3.0  # the original is intact
    with pytest.raises(ScenarioError, match="'K2' is not a field of ControllerSpec"):
        paper.replace(**{"controller.K2": 1.0})


def test_a_scenario_survives_to_dict_and_back():
    s = paper_scenario("g3", "baseline", start="rest_offset")
    assert scenario_from_dict(s.to_dict()) == s


def start_terms(setup, t=0.0):
    c = setup.controller
    n = setup.known_model.n
    q, v = setup.x0[:n], setup.x0[n:2 * n]
    return q, v, setup.x0[2 * n:], task_space_terms(setup.known_model, c.stage.reference, c.stage.subtask,
                                                    c.stage.gains.alpha, t, q, v)


@pytest.mark.parametrize("case", ["g1", "g2", "g3"])
def test_on_path_start_has_no_error_of_any_kind(case):
    setup = build(paper_scenario(case, start="on_path"))
    q, v, current, terms = start_terms(setup)
    np.testing.assert_allclose(terms.e, 0.0, atol=1e-10)   # tip on z_d(0)
    np.testing.assert_allclose(terms.r, 0.0, atol=1e-8)    # moving with the reference joint velocity
    out = setup.controller.evaluate(0.0, q, v, current, setup.controller.initial_state(0.0, q, v, current), True)
    np.testing.assert_allclose(out.signals["e1"], 0.0, atol=1e-8)  # drives carrying I_d(0)


@pytest.mark.parametrize(("start", "offset"), [("rest_on_path", 0.0), ("rest_offset", 0.05)])
def test_rest_starts(start, offset):
    setup = build(paper_scenario("g1", start=start))
    _, v, current, terms = start_terms(setup)
    assert not v.any() and not current.any()
    np.testing.assert_allclose(terms.e, [0.0, offset], atol=1e-10)  # default direction: below the path


def test_rest_offset_direction_and_size():
    s = paper_scenario("g1", start="rest_offset").replace(**{"initial.offset": 0.03, "initial.direction": (3.0, 4.0)})
    _, _, _, terms = start_terms(build(s))
    np.testing.assert_allclose(terms.e, [-0.018, -0.024], atol=1e-10)  # e = z_d − z = −offset · direction


def write(tmp_path, text: str):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[controller]\nK2 = 1.0\n", r"controller\.K2"),
        ("[controller.network]\nsigma = 0.2\n", r"controller\.network\.sigma"),
        ("[plant]\nfriction = 0.5\n", r"plant\.friction\b"),
        ("[solver]\nkind = 'rk4'\n", r"'solver'"),
        ("[simulation]\nhorizon = \"20 s\"\n", r"simulation\.horizon = '20 s': give a number in s"),
        ("[motors]\ninductance = \"5 H\"\n", r"motors\.inductance = '5 H': give a number in H"),
        ("[simulation]\ndt = 0.0\n", r"\[simulation\]: horizon and dt must be positive"),
        ("simulation = 3\n", r"\[simulation\] must be a table"),
        ("[simulation]\nhorizon = \n", r"is not valid TOML"),
        ("[controller\nK1 = 1\n", r"is not valid TOML"),
    ],
)
def test_bad_files_are_refused_when_loaded(tmp_path, text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[controller]\nkind = 'pid'\n", r"\[controller\.kind\] = 'pid' is not one of \['proposed', 'baseline'\]"),
        ("[initial]\nkind = 'anywhere'\n", r"\[initial\.kind\] = 'anywhere'"),
        ("[subtask]\nkind = 'dance'\n", r"\[subtask\] kind = 'dance' is not known"),
        ("[reference]\nkind = 'square'\n", r"\[reference\] kind = 'square'"),
        ("[robot]\ntask = 'orientation'\n", r"\[robot\.task\] = 'orientation'"),
        ("[plant]\nfriction_kind = 'sticky'\n", r"\[plant\.friction_kind\] = 'sticky'"),
        ("[controller]\nfeedforward = 'magic'\n", r"\[controller\.feedforward\] = 'magic'"),
        ("[controller.current_network]\nform = 'cubic'\n", r"\[controller\.current_network\.form\] = 'cubic'"),
        ("[controller]\nbaseline_plant = 'hydraulic'\n", r"baseline_plant = 'hydraulic'"),
        # a disturbance missing its required amplitudes
        ("[plant]\ntorque_disturbance = { frequencies = [1.0] }\n", r"\[plant\.torque_disturbance\].*'sine'"),
        ("[motors]\ninductance = -1.0\n", r"\[motors\]"),
        ("[controller]\nalpha = [5.0, -10.0]\n", r"\[controller\]: Gain alpha must be positive definite"),
        ("[controller.network]\ninput_scale = [1.0, 2.0]\n", r"\[controller\.network\] input_scale needs 20 factors"),
        ("[initial]\nq_guess = [0.1, 0.2]\n", r"\[initial\] q_guess needs 3 joint angles"),
    ],
)
def test_bad_values_are_refused_when_built(tmp_path, text, match):
    """Values that only mean something once the robot is built are checked by build(), with
    the same kind of error (the rest of the file is the defaults, which build)."""
    scenario = load_scenario(write(tmp_path, text))
    with pytest.raises(ScenarioError, match=match):
        build(scenario)


def test_a_file_of_defaults_builds(tmp_path):
    setup = build(load_scenario(write(tmp_path, "name = 'defaults'\n")))
    assert setup.scenario.name == "defaults" and setup.x0.shape == (9,)


def test_a_missing_file_lists_the_shipped_scenarios(tmp_path):
    with pytest.raises(ScenarioError, match=r"Scenario file not found: .*nope\.toml.*Shipped scenarios: .*paper"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"No shipped scenario 'nope'.*paper"):
        load_scenario("nope")


def test_a_partial_file_keeps_the_defaults(tmp_path):
    s = load_scenario(write(tmp_path, "name = 'mine'\n[simulation]\nhorizon = 3.0\n"))
    assert s.name == "mine" and s.simulation.horizon == 3.0 and s.simulation.dt == 1e-3


def test_a_file_extending_the_paper_changes_only_what_it_states(tmp_path):
    # the variant keeps every other key of paper.toml (the feedforward, the networks' other
    # keys), where a file without `extends` would take the dataclass defaults
    path = tmp_path / "variant.toml"
    path.write_text('extends = "paper"\nname = "faster"\n[controller]\nK1 = 50.0\n'
                    '[controller.network]\nnodes = 7\n[simulation]\nhorizon = 2.0\n')
    variant, paper = load_scenario(path), load_scenario("paper")
    assert variant.name == "faster"
    assert variant.controller.K1 == 50.0 and variant.simulation.horizon == 2.0
    assert variant.controller.network.nodes == 7
    assert variant.controller.network.width == paper.controller.network.width
    assert variant.controller.feedforward == paper.controller.feedforward == "filter"
    assert variant.replace(**{"name": paper.name, "controller.K1": paper.controller.K1,
                              "controller.network": paper.controller.network,
                              "simulation.horizon": paper.simulation.horizon}) == paper
    # a file next to it may be extended by its relative path, and so on down a chain
    (tmp_path / "child.toml").write_text('extends = "variant.toml"\n[controller]\nKd1 = 1.0\n')
    child = load_scenario(tmp_path / "child.toml")
    assert child.controller.Kd1 == 1.0 and child.controller.K1 == 50.0 and child.name == "faster"


def test_extends_cycles_and_unknown_bases_are_refused(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match="cycle"):
        load_scenario(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text('extends = "nowhere"\n')
    with pytest.raises(ScenarioError, match="No shipped scenario 'nowhere'.*paper"):
        load_scenario(tmp_path / "c.toml")
