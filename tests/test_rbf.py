"""The Gaussian RBF layer (eqs. 19, 25, 31) against the formula written out node by node,
and what the paper's network (5 nodes, centres −2…2, σ = 0.2, raw inputs) sees."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.controllers.task_space import network_input, task_space_terms
from rled_redundant.exceptions import ParameterError
from rled_redundant.rbf import GaussianForm, RBFNetwork
from rled_redundant.scenario import build, paper_scenario


def gaussian(y, centre, width, scale, offset, k):
    """ξ_j = exp(−‖S(y − o) − c_j‖² / (k σ_j²)), one node, written out."""
    u = scale * (y - offset) - centre
    return np.exp(-sum(x * x for x in u) / (k * width * width))


@pytest.mark.parametrize(("form", "k"), [(GaussianForm.TWO_SIGMA_SQUARED, 2.0), (GaussianForm.SIGMA_SQUARED, 1.0)])
def test_basis_is_the_gaussian_formula(form, k, rng):
    N, d = 4, 3
    centres = rng.normal(size=(N, d))
    widths = rng.uniform(0.5, 2.0, N)
    scale = rng.uniform(0.5, 2.0, d)
    offset = rng.normal(size=d)
    net = RBFNetwork(centers=centres, widths=widths, input_scale=scale, input_offset=offset, form=form)
    for _ in range(5):
        y = rng.normal(size=d)
        xi = net.basis(y)
        assert xi.shape == (N,)
        expected = [gaussian(y, centres[j], widths[j], scale, offset, k) for j in range(N)]
        np.testing.assert_allclose(xi, expected, rtol=1e-13)
    assert 0.0 < xi.min() and xi.max() <= 1.0


def test_form_accepts_its_string_value():
    net = RBFNetwork(centers=np.zeros((1, 1)), widths=1.0, form="sigma2")
    assert net.form is GaussianForm.SIGMA_SQUARED
    assert net.basis(np.array([1.0]))[0] == pytest.approx(np.exp(-1.0))
    assert RBFNetwork(centers=np.zeros((1, 1)), widths=1.0).basis(np.array([1.0]))[0] == pytest.approx(np.exp(-0.5))


def test_a_node_is_one_at_its_centre_and_falls_off_with_the_width():
    net = RBFNetwork(centers=[[1.0, -1.0]], widths=0.5)
    assert net.basis(np.array([1.0, -1.0]))[0] == 1.0
    # one σ away along any direction: exp(−1/2) for the 2σ² form
    assert net.basis(np.array([1.5, -1.0]))[0] == pytest.approx(np.exp(-0.5), rel=1e-14)
    assert net.basis(np.array([1.0, -1.0 - 0.5]))[0] == pytest.approx(np.exp(-0.5), rel=1e-14)


def test_diagonal_spreads_the_centres_on_the_input_diagonal():
    net = RBFNetwork.diagonal(5, 20, low=-2.0, high=2.0, width=0.2)
    assert net.nodes == 5 and net.input_dim == 20
    assert net.centers.shape == (5, 20)
    for j, level in enumerate([-2.0, -1.0, 0.0, 1.0, 2.0]):
        np.testing.assert_array_equal(net.centers[j], np.full(20, level))
    np.testing.assert_array_equal(net.widths, np.full(5, 0.2))
    assert net.basis(np.full(20, 1.0)).argmax() == 3  # the node at 1 on the diagonal
    assert net.basis(np.full(20, 1.0))[3] == 1.0


def test_input_scale_and_offset_map_raw_inputs_onto_the_centres():
    net = RBFNetwork.diagonal(3, 2, low=-1.0, high=1.0, width=0.3, input_scale=[0.5, 2.0], input_offset=[4.0, -1.0])
    # S (y − o) = (1, 1) at y = o + (2, 0.5): the last node, exactly
    xi = net.basis(np.array([6.0, -0.5]))
    assert xi[2] == 1.0
    np.testing.assert_allclose(xi[:2], [np.exp(-8.0 / 0.18), np.exp(-2.0 / 0.18)], rtol=1e-12)
    np.testing.assert_array_equal(net.input_scale, [0.5, 2.0])
    np.testing.assert_array_equal(net.input_offset, [4.0, -1.0])


def test_to_dict_rebuilds_the_same_network(rng):
    net = RBFNetwork.diagonal(4, 3, width=0.7, input_scale=[1.0, 0.5, 0.25], form=GaussianForm.SIGMA_SQUARED)
    again = RBFNetwork(**net.to_dict())
    y = rng.normal(size=3)
    np.testing.assert_array_equal(again.basis(y), net.basis(y))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: RBFNetwork(centers=np.zeros((2, 3)), widths=0.0), "widths σ must be positive"),
        (lambda: RBFNetwork(centers=np.zeros((2, 3)), widths=[1.0, -1.0]), "widths σ must be positive"),
        (lambda: RBFNetwork.diagonal(0, 3), "nodes >= 1"),
        (lambda: RBFNetwork.diagonal(3, 0), "dim >= 1"),
    ],
)
def test_bad_networks_are_refused(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


def test_paper_network_on_raw_inputs_is_essentially_zero_at_the_paper_start():
    """A documented finding (NOTES.md): 5 Gaussians of σ = 0.2 on the diagonal of a
    20-dimensional raw input are nowhere near the paper's y, so Ŵᵀξ contributes nothing."""
    setup = build(paper_scenario("g1").replace(**{"controller.network.input_scale": "raw",
                                                  "controller.network.form": "2sigma2"}))
    stage = setup.controller.stage
    assert stage.network.nodes == 5 and stage.network.input_dim == 20
    n = setup.known_model.n
    q, v = setup.x0[:n], setup.x0[n:2 * n]
    terms = task_space_terms(stage.known, stage.reference, stage.subtask, stage.gains.alpha, 0.0, q, v)
    y = network_input(terms, q, v)
    xi = stage.network.basis(y)
    assert xi.max() < 1e-6
    # the nearest node, written out, to show it is the geometry and not an underflow bug
    nearest = min(np.sum((y - c) ** 2) for c in np.linspace(-2.0, 2.0, 5)[:, None] * np.ones(20))
    assert xi.max() == pytest.approx(np.exp(-nearest / (2 * 0.2**2)), rel=1e-9)
