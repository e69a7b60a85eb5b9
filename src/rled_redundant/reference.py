"""Desired task-space trajectories z_d(t) with exact first and second derivatives.

Positions: :class:`SinusoidReference` (eq. 46), :class:`CircleReference` (a circle or
ellipse in any plane). Full pose: :class:`PoseReference`, a position reference and an
orientation that is fixed or turns about a fixed axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from ._numba import law
from ._products import dot
from .exceptions import ParameterError
from .rotations import exp_so3

__all__ = ["Reference", "SinusoidReference", "CircleReference", "PoseReference", "PAPER_REFERENCE"]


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


@law
def sinusoid_sample(t: float, center: np.ndarray, amplitude: np.ndarray, frequency: np.ndarray,
                    phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z_d, ż_d, z̈_d)`` of :class:`SinusoidReference` at ``t``."""
    arg = frequency * t + phase
    c, s = np.cos(arg), np.sin(arg)
    a, w = amplitude, frequency
    return center + a * c, -a * w * s, -a * w * w * c


@law
def circle_sample(t: float, center: np.ndarray, u: np.ndarray, w: np.ndarray, radius: float, radius2: float,
                  frequency: float, phase: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z_d, ż_d, z̈_d)`` of :class:`CircleReference` at ``t``."""
    om = 2.0 * math.pi * frequency
    arg = om * t + phase
    cu, sw = radius * u, radius2 * w
    c, s = math.cos(arg), math.sin(arg)
    return center + c * cu + s * sw, om * (-s * cu + c * sw), -om * om * (c * cu + s * sw)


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
        return sinusoid_sample(float(t), self.center, self.amplitude, self.frequency, self.phase)

    def to_dict(self) -> dict:
        return {"kind": "sinusoid", **{k: getattr(self, k).tolist() for k in ("center", "amplitude", "frequency", "phase")}}


#: Eq. 46: x_d = 0.45 + 0.2 cos(0.5 t), y_d = 0.57 + 0.2 sin(t) [m].
PAPER_REFERENCE = SinusoidReference(
    center=(0.45, 0.57), amplitude=(0.2, 0.2), frequency=(0.5, 1.0), phase=(0.0, -math.pi / 2.0)
)


def _norm(x: np.ndarray) -> float:
    """‖x‖ in compiled arithmetic (NumPy's goes through BLAS, whose rounding depends on the processor)."""
    return math.sqrt(dot(x, x))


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
        if nrm.shape != (3,) or _norm(nrm) == 0:
            raise ParameterError("CircleReference.normal must be a non-zero 3-vector.")
        if not self.radius > 0 or (self.radius2 is not None and not self.radius2 > 0):
            raise ParameterError("CircleReference radii must be positive [m].")
        nrm = nrm / _norm(nrm)
        guess = np.asarray(self.axis, dtype=float) if self.axis is not None else (
            np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
        u = guess - dot(guess, nrm) * nrm
        if _norm(u) < 1e-9:
            raise ParameterError("CircleReference.axis must not be parallel to the normal.")
        u /= _norm(u)
        w = np.cross(nrm, u)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "normal", nrm)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_w", w)

    @property
    def dimension(self) -> int:
        return 3

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = self.radius if self.radius2 is None else self.radius2
        return circle_sample(float(t), self.center, self._u, self._w, float(self.radius), float(b),
                             float(self.frequency), float(self.phase))

    def to_dict(self) -> dict:
        return {"kind": "circle", "center": self.center.tolist(), "radius": self.radius,
                "frequency": self.frequency, "normal": self.normal.tolist(),
                "axis": None if self.axis is None else list(map(float, self.axis)),
                "radius2": self.radius2, "phase": self.phase}


@dataclass(frozen=True, kw_only=True, eq=False)
class PoseReference:
    """A desired pose of the tip: a 3-D position reference and an orientation (m = 6).

    The orientation turns about a world-fixed unit axis ``a``:
    ``R_d(t) = exp(θ(t) a) R_0`` with ``θ(t) = θ̇₀ t + A sin(2π f t)``, so that
    ``ω_d = θ̇(t) a`` and ``ω̇_d = θ̈(t) a`` exactly (the axis does not move). With
    ``rate = amplitude = 0`` the orientation is fixed at ``R_0``.

    ``sample(t)`` returns ``z_d = [p_d, θ a]``, ``ż_d = [ṗ_d, ω_d]`` and
    ``z̈_d = [p̈_d, ω̇_d]``. The orientation coordinates are the rotation vector of R_d
    *relative to R_0* (``R_d = exp(θ a) R_0``), so that with the axis fixed they are smooth
    and their rates are exactly the world-frame angular velocity [rad/s] and acceleration
    [rad/s²] that the angular rows of the task Jacobian produce. (World-frame rotation
    vectors ``log R_d`` would sit at the ambiguity θ = π for any hand pointing straight
    down.) The controller measures the tip in the same coordinates, ``log(R R_0ᵀ)``; its
    orientation error ``log(R_d Rᵀ)`` does not depend on them.

    Attributes:
        position: a 3-D position reference (e.g. :class:`CircleReference`) [m].
        rotation: R_0, the orientation at θ = 0 (3×3, world frame).
        axis: a, the world axis the orientation turns about (normalised here).
        rate: θ̇₀, constant turning rate [rad/s].
        amplitude: A, amplitude of an oscillation about the axis [rad].
        frequency: f, its frequency [Hz].
    """

    position: Reference
    rotation: np.ndarray = None
    axis: np.ndarray = (0.0, 0.0, 1.0)
    rate: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0

    def __post_init__(self) -> None:
        if self.position.dimension != 3:
            raise ParameterError(
                f"PoseReference.position must be a 3-D position reference, got dimension {self.position.dimension}.")
        R0 = np.eye(3) if self.rotation is None else np.array(self.rotation, dtype=float)
        if R0.shape != (3, 3) or not np.allclose(R0 @ R0.T, np.eye(3), atol=1e-9) or np.linalg.det(R0) < 0:
            raise ParameterError("PoseReference.rotation must be a 3×3 rotation matrix (orthonormal, det = +1).")
        a = np.asarray(self.axis, dtype=float)
        if a.shape != (3,) or not np.linalg.norm(a) > 0:
            raise ParameterError("PoseReference.axis must be a non-zero 3-vector.")
        if not all(math.isfinite(float(x)) for x in (self.rate, self.amplitude, self.frequency)) or self.frequency < 0:
            raise ParameterError("PoseReference rate [rad/s], amplitude [rad] must be finite, frequency [Hz] >= 0.")
        a = a / np.linalg.norm(a)
        R0.setflags(write=False)
        a.setflags(write=False)
        object.__setattr__(self, "rotation", R0)
        object.__setattr__(self, "axis", a)

    @property
    def dimension(self) -> int:
        return 6

    def _angle(self, t: float) -> tuple[float, float, float]:
        om = 2.0 * math.pi * self.frequency
        s, c = math.sin(om * t), math.cos(om * t)
        A = self.amplitude
        return self.rate * t + A * s, self.rate + A * om * c, -A * om * om * s

    def orientation(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R_d, ω_d, ω̇_d)`` at ``t`` [-, rad/s, rad/s²], world frame."""
        theta, dtheta, ddtheta = self._angle(t)
        a = self.axis
        return exp_so3(theta * a) @ self.rotation, dtheta * a, ddtheta * a

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, dp, ddp = self.position.sample(t)
        theta, dtheta, ddtheta = self._angle(t)
        a = self.axis
        return np.concatenate([p, theta * a]), np.concatenate([dp, dtheta * a]), np.concatenate([ddp, ddtheta * a])

    def to_dict(self) -> dict:
        return {"kind": "pose", "position": self.position.to_dict(), "rotation": self.rotation.tolist(),
                "axis": self.axis.tolist(), "rate": float(self.rate), "amplitude": float(self.amplitude),
                "frequency": float(self.frequency)}
