"""Gaussian radial basis function networks (section 4, eqs. 19, 25, 31).

``f(y) = Ŵᵀ ξ(y)`` with ``ξ_j(y) = exp(−‖S (y − o) − c_j‖² / (k σ_j²))``, where ``S`` is
a diagonal input scaling, ``o`` an input offset, ``c_j`` the centres and ``k`` = 2 (the
usual Gaussian) or 1 (the paper's "variance d_j²" read literally). The weights Ŵ are
not stored here: they are controller states (see :mod:`rled_redundant.adaptation`).
The basis is a compiled law, :func:`gaussian_basis` (see :mod:`rled_redundant._numba`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ._numba import law
from .exceptions import ParameterError

__all__ = ["GaussianForm", "RBFNetwork", "gaussian_basis"]


class GaussianForm(enum.Enum):
    TWO_SIGMA_SQUARED = "2sigma2"
    """ξ = exp(−‖·‖² / (2σ²))."""
    SIGMA_SQUARED = "sigma2"
    """ξ = exp(−‖·‖² / σ²)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class RBFNetwork:
    """A Gaussian RBF layer.

    Attributes:
        centers: c, shape (N, d), in scaled input units.
        widths: σ, scalar or shape (N,).
        input_scale: S, scalar or shape (d,) (1 = raw inputs).
        input_offset: o, scalar or shape (d,).
        form: the Gaussian's denominator.
    """

    centers: np.ndarray
    widths: np.ndarray | float
    input_scale: np.ndarray | float = 1.0
    input_offset: np.ndarray | float = 0.0
    form: GaussianForm = GaussianForm.TWO_SIGMA_SQUARED

    def __post_init__(self) -> None:
        c = np.atleast_2d(np.asarray(self.centers, dtype=float))
        N, d = c.shape
        w = np.broadcast_to(np.asarray(self.widths, dtype=float), (N,)).copy()
        if np.any(~(w > 0)):
            raise ParameterError(f"RBFNetwork widths σ must be positive, got {w.tolist()}.")
        scale = np.broadcast_to(np.asarray(self.input_scale, dtype=float), (d,)).copy()
        offset = np.broadcast_to(np.asarray(self.input_offset, dtype=float), (d,)).copy()
        form = GaussianForm(self.form)
        k = 2.0 if form is GaussianForm.TWO_SIGMA_SQUARED else 1.0
        for name, arr in (("centers", c), ("widths", w), ("input_scale", scale), ("input_offset", offset)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "form", form)
        object.__setattr__(self, "_inv_denominator", 1.0 / (k * w * w))

    @classmethod
    def diagonal(
        cls, nodes: int, dim: int, *, low: float = -2.0, high: float = 2.0, width: float = 0.2,
        input_scale: np.ndarray | float = 1.0, input_offset: np.ndarray | float = 0.0,
        form: GaussianForm = GaussianForm.TWO_SIGMA_SQUARED,
    ) -> "RBFNetwork":
        """``nodes`` centres evenly spread from ``low`` to ``high`` on the diagonal of the input
        space (every coordinate of c_j equal): the paper's "centres chosen from −2 to 2"."""
        if nodes < 1 or dim < 1:
            raise ParameterError(f"RBFNetwork needs nodes >= 1 and dim >= 1, got {nodes}, {dim}.")
        levels = np.linspace(low, high, nodes)
        return cls(centers=np.repeat(levels[:, None], dim, axis=1), widths=width,
                   input_scale=input_scale, input_offset=input_offset, form=form)

    @classmethod
    def paper(cls, dim: int) -> "RBFNetwork":
        """Section 7's configuration: 5 nodes, centres spread over −2…2, σ = 0.2, raw inputs."""
        return cls.diagonal(5, dim, low=-2.0, high=2.0, width=0.2)

    @property
    def nodes(self) -> int:
        return self.centers.shape[0]

    @property
    def input_dim(self) -> int:
        return self.centers.shape[1]

    def basis(self, y: np.ndarray) -> np.ndarray:
        """ξ(y), shape (N,)."""
        return gaussian_basis(np.asarray(y, dtype=float), self.centers, self._inv_denominator,
                              self.input_scale, self.input_offset)

    def to_dict(self) -> dict:
        return {"centers": self.centers.tolist(), "widths": self.widths.tolist(),
                "input_scale": self.input_scale.tolist(), "input_offset": self.input_offset.tolist(),
                "form": self.form.value}


@law
def gaussian_basis(y: np.ndarray, centers: np.ndarray, inv_denominator: np.ndarray,
                   input_scale: np.ndarray, input_offset: np.ndarray) -> np.ndarray:
    """``ξ_j(y) = exp(−‖S (y − o) − c_j‖² / (k σ_j²))`` (eqs. 19, 25, 31), with
    ``inv_denominator = 1 / (k σ²)``; shape (N,)."""
    nodes, dim = centers.shape
    u = np.empty(dim)  # S (y − o), in one array rather than two
    for i in range(dim):
        u[i] = input_scale[i] * (y[i] - input_offset[i])
    xi = np.empty(nodes)
    for j in range(nodes):
        square = 0.0
        for i in range(dim):
            diff = u[i] - centers[j, i]
            square += diff * diff
        xi[j] = math.exp(-square * inv_denominator[j])
    return xi
