"""Gaussian radial basis function networks (section 4, eqs. 19, 25, 31).

``f(y) = Ŵᵀ ξ(y)`` with ``ξ_j(y) = exp(−‖S (y − o) − c_j‖² / (k σ_j²))``, where ``S`` is
a diagonal input scaling, ``o`` an input offset, ``c_j`` the centres and ``k`` = 2 (the
usual Gaussian) or 1 (the paper's "variance d_j²" read literally). The weights Ŵ are not
here: they are controller states, adapted by eqs. 35–36 (:mod:`rled_redundant.adaptation`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .exceptions import ParameterError
from .schema import POSITIVE, Parameters, numbers, param, shape_of, sized

__all__ = ["GaussianForm", "NetworkSpec", "Network", "gaussian_basis"]


class GaussianForm(enum.Enum):
    TWO_SIGMA_SQUARED = "2sigma2"
    """ξ = exp(−‖·‖² / (2σ²))."""
    SIGMA_SQUARED = "sigma2"
    """ξ = exp(−‖·‖² / σ²)."""


class Network(NamedTuple):
    """An RBF layer as the laws read it (:meth:`NetworkSpec.law_values`)."""

    centers: np.ndarray          # c, (N, d), in scaled input units
    inv_denominator: np.ndarray  # 1 / (k σ²), (N,)
    input_scale: np.ndarray      # S, (d,)
    input_offset: np.ndarray     # o, (d,)


def gaussian_basis(y: np.ndarray, net: Network) -> np.ndarray:
    """``ξ_j(y) = exp(−‖S (y − o) − c_j‖² / (k σ_j²))`` (eqs. 19, 25, 31), shape (N,)."""
    d = net.centers - net.input_scale * (y - net.input_offset)
    return np.exp(-np.sum(d * d, axis=1) * net.inv_denominator)


@dataclass(frozen=True, kw_only=True)
class NetworkSpec(Parameters):
    """An RBF network: ``nodes`` centres evenly spread on the input space's diagonal from
    ``low`` to ``high`` (every coordinate of c_j equal: the paper's "centres chosen from −2
    to 2"), width σ, the Gaussian's ``form``, and the input scaling."""

    nodes: int = param(5, shape=None, doc="N, the number of nodes", check=POSITIVE)
    low: float = param(-2.0, doc="the first centre's coordinates (scaled input units)")
    high: float = param(2.0, doc="the last centre's coordinates (scaled input units)")
    width: float = param(0.2, doc="σ, the width of every Gaussian (scaled input units)", check=POSITIVE)
    form: GaussianForm = param(GaussianForm.TWO_SIGMA_SQUARED.value, shape=None,
                               doc="the Gaussian's denominator: '2sigma2' (2σ²) or 'sigma2' (σ²)")
    input_scale: Any = param("raw", shape=None, doc="S: 'raw' (S = 1, the paper) or one factor per input")

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.input_scale, str):
            if self.input_scale != "raw":
                raise ParameterError(f"{self.key()}.input_scale = {self.input_scale!r}: give 'raw' or factors.")
        else:
            object.__setattr__(self, "input_scale", numbers(self.input_scale, f"{self.key()}.input_scale",
                                                            check=POSITIVE, ndim=1))

    def law_values(self, dims, key: str, meta) -> Network:
        """The :class:`Network` of ``nodes`` × d, d the input dimension its field declares."""
        d = shape_of(meta.shape, dims, key)[0]
        scale = sized(1.0 if self.input_scale == "raw" else self.input_scale, (d,), {}, f"{key}.input_scale")
        k = 2.0 if self.form is GaussianForm.TWO_SIGMA_SQUARED else 1.0
        centers = np.repeat(np.linspace(self.low, self.high, self.nodes)[:, None], d, axis=1)
        return Network(centers=centers, inv_denominator=np.full(self.nodes, 1.0 / (k * self.width ** 2)),
                       input_scale=scale, input_offset=np.zeros(d))
