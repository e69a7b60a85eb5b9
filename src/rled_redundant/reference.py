"""Desired task-space trajectories z_d(t) with exact first and second derivatives."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from .exceptions import ParameterError

__all__ = ["Reference", "SinusoidReference", "CircleReference", "PAPER_REFERENCE"]


class Reference(Protocol):
    """A desired trajectory: ``sample(t)`` returns ``(z_d, ż_d, z̈_d)``."""

    dimension: int

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def to_dict(self) -> dict: ...


def _as_vector(x: Sequence[float] | float, m: int | None = None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(x, dtype=float)).copy()
    if m is not None and arr.size == 1:
        arr = np.full(m, float(arr[0]))
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class SinusoidReference:
    """Each coordinate a sinusoid: ``z_d,i = c_i + a_i cos(ω_i t + φ_i)``.

    Attributes:
        center: c [m].
        amplitude: a [m].
        frequency: ω [rad/s].
        phase: φ [rad].
    """

    center: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        c = _as_vector(self.center)
        m = c.size
        vals = {"center": c}
        for name in ("amplitude", "frequency", "phase"):
            arr = _as_vector(getattr(self, name), m)
            if arr.size != m:
                raise ParameterError(f"SinusoidReference.{name} needs {m} entries (one per task coordinate), got {arr.size}.")
            vals[name] = arr
        for name, arr in vals.items():
            object.__setattr__(self, name, arr)

    @property
    def dimension(self) -> int:
        return self.center.size

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        arg = self.frequency * t + self.phase
        c, s = np.cos(arg), np.sin(arg)
        a, w = self.amplitude, self.frequency
        return self.center + a * c, -a * w * s, -a * w * w * c

    def to_dict(self) -> dict:
        return {"kind": "sinusoid", **{k: getattr(self, k).tolist() for k in ("center", "amplitude", "frequency", "phase")}}


#: Eq. 46: x_d = 0.45 + 0.2 cos(0.5 t), y_d = 0.57 + 0.2 sin(t) [m].
PAPER_REFERENCE = SinusoidReference(
    center=(0.45, 0.57), amplitude=(0.2, 0.2), frequency=(0.5, 1.0), phase=(0.0, -math.pi / 2.0)
)


@dataclass(frozen=True, kw_only=True, eq=False)
class CircleReference:
    """A circle (or ellipse) in any plane of 3-D space.

    ``z_d = c + a cos(2π f t + φ) u + b sin(2π f t + φ) w`` with ``u``, ``w`` orthonormal.

    Attributes:
        center: c [m].
        radius: a (and b unless ``radius2`` is given) [m].
        frequency: f [Hz].
        normal: normal of the plane; ``u`` and ``w`` are built from it unless ``axis`` is given.
        axis: direction u of the t = 0 point from the centre (projected onto the plane).
        radius2: b, for an ellipse [m].
        phase: φ [rad].
    """

    center: np.ndarray
    radius: float
    frequency: float
    normal: np.ndarray = (0.0, 0.0, 1.0)
    axis: np.ndarray | None = None
    radius2: float | None = None
    phase: float = 0.0

    def __post_init__(self) -> None:
        c = _as_vector(self.center)
        if c.size != 3:
            raise ParameterError(f"CircleReference.center must have 3 entries, got {c.size}.")
        nrm = np.asarray(self.normal, dtype=float)
        if nrm.shape != (3,) or np.linalg.norm(nrm) == 0:
            raise ParameterError("CircleReference.normal must be a non-zero 3-vector.")
        if not self.radius > 0 or (self.radius2 is not None and not self.radius2 > 0):
            raise ParameterError("CircleReference radii must be positive [m].")
        nrm = nrm / np.linalg.norm(nrm)
        guess = np.asarray(self.axis, dtype=float) if self.axis is not None else (
            np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
        u = guess - (guess @ nrm) * nrm
        if np.linalg.norm(u) < 1e-9:
            raise ParameterError("CircleReference.axis must not be parallel to the normal.")
        u /= np.linalg.norm(u)
        w = np.cross(nrm, u)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "normal", nrm)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_w", w)

    @property
    def dimension(self) -> int:
        return 3

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        om = 2.0 * math.pi * self.frequency
        arg = om * t + self.phase
        a = self.radius
        b = self.radius if self.radius2 is None else self.radius2
        cu, sw = a * self._u, b * self._w
        c, s = math.cos(arg), math.sin(arg)
        return self.center + c * cu + s * sw, om * (-s * cu + c * sw), -om * om * (c * cu + s * sw)

    def to_dict(self) -> dict:
        return {"kind": "circle", "center": self.center.tolist(), "radius": self.radius,
                "frequency": self.frequency, "normal": self.normal.tolist(),
                "axis": None if self.axis is None else list(map(float, self.axis)),
                "radius2": self.radius2, "phase": self.phase}
