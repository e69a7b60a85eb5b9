"""The arm along its reference, as tune sees it before any run: configurations by inverse
kinematics at samples of z_d(t), the torque the reference needs there (inverse dynamics,
τ = M q̈ + C q̇ + G), friction's damping through the arm's inertia, λ_max(M⁻¹ ∂F/∂q̇), and the
motors' electromechanical mode with the joints they drive."""

from __future__ import annotations

import numpy as np

from ..accel.samples import inverse_terms, mass_matrices
from ..exceptions import ParameterError
from ..plant import friction_damping
from ..reference import exp_turning
from .reach import out_of_reach

__all__ = ["path_configurations", "path_step", "path_span", "friction_mode", "electromechanical_mode",
           "electromechanical_modes", "lightest", "torque_along", "torque_history"]

#: How far along the reference tune looks [s] at most (its samples spread over this span).
SPAN_MAX = 10.0


def path_span(setup) -> float:
    """[s] the span the samples cover: the scenario's horizon, at most :data:`SPAN_MAX`."""
    return min(setup.scenario.simulation.horizon, SPAN_MAX)


def _target(ref, t: float, pose: bool):
    zd = ref.law(t, ref.values).z_d
    rotation = exp_turning(t, ref.values.orientation) if pose else None
    return (zd[:3] if pose else zd), rotation


def path_configurations(setup, samples: int = 60) -> np.ndarray:
    """Configurations along the reference (inverse kinematics from the start, step by step);
    a reference that leaves the reach is said by how much, with a centre and a size that fit
    (:func:`~rled_redundant.tune.reach.out_of_reach`)."""
    ref = setup.system.reference
    model = setup.true_model
    q = np.array(setup.system.plant.initial.q, dtype=float)
    pose = model.task.value == "pose"
    out = [q.copy()]
    times = np.linspace(0.0, path_span(setup), samples)
    for t in times[1:]:
        target, rotation = _target(ref, t, pose)
        try:
            q = model.inverse_kinematics(target, q, rotation=rotation)
        except ParameterError:
            try:  # lost by the previous sample's branch? once more from the start
                q = model.inverse_kinematics(target, out[0], rotation=rotation)
            except ParameterError:
                raise out_of_reach(setup, times, float(t)) from None
        out.append(q.copy())
    return np.array(out)


def path_step(setup, path: np.ndarray) -> float:
    """[s] between two configurations of :func:`path_configurations`."""
    return path_span(setup) / (len(path) - 1)


def friction_mode(model, friction, path: np.ndarray, step: float) -> tuple[float, str]:
    """The fastest mode friction gives the arm along the path: λ_max(M(q)⁻¹) times
    :func:`~rled_redundant.plant.friction_damping` at the path's speed."""
    speeds = np.gradient(path, step, axis=0)
    modes = [friction_damping(v, friction) * float(np.max(np.linalg.eigvalsh(np.linalg.inv(model.mass_matrix(q)))))
             for q, v in zip(path, speeds)]
    at = int(np.argmax(modes))
    return modes[at], f"(b1 = {friction.coulomb:g} N·m, b2 = {friction.viscous:g} N·m·s/rad; at the path's sample {at})"


def electromechanical_mode(model, motors, path) -> tuple[float, str]:
    """[rad/s] the fastest exchange between a joint's inertia and its motor's inductance through
    torque and back-EMF (eqs. 6, 9, 10 for one joint alone, L İ = −R I − k_v q̇, q̈ = (M⁻¹)_jj K_m I):
    ω_j = √(K_m k_v (M⁻¹)_jj / L), lightly damped where (M⁻¹)_jj is large (a light wrist on a motor
    sized for its effort limit); with the joint, where."""
    omega, inverse = electromechanical_modes(model, motors, path)
    j = int(np.argmax(omega))
    return float(omega[j]), (f"the motors' electromechanical mode √(K_m k_v (M⁻¹)_jj / L) at {model.joint_names[j]} "
                             f"(K_m = {motors.torque_constant[j]:.3g} N·m/A, L = {motors.inductance[j]:.3g} H, "
                             f"(M⁻¹)_jj up to {inverse[j]:.3g} 1/(kg·m²) along the path)")


def lightest(model, path: np.ndarray) -> np.ndarray:
    """[1/(kg·m²)] max over the path of each joint's (M⁻¹)_jj: how light the joint is that its motor drives."""
    return np.max(np.diagonal(np.linalg.inv(mass_matrices(model, path)), axis1=1, axis2=2), axis=0)


def electromechanical_modes(model, motors, path) -> tuple[np.ndarray, np.ndarray]:
    """[rad/s] each joint's ω_j = √(K_m k_v (M⁻¹)_jj / L) (:func:`electromechanical_mode`), and the
    (M⁻¹)_jj it took (:func:`lightest`)."""
    inverse = lightest(model, path)
    return mode_of(motors.torque_constant, motors.back_emf_constant, motors.inductance, inverse), inverse


def mode_of(torque_constant, back_emf_constant, inductance, inverse) -> np.ndarray:
    """[rad/s] ω_j = √(K_m k_v (M⁻¹)_jj / L) of motors with these constants on joints this light."""
    return np.sqrt(torque_constant * back_emf_constant * inverse / inductance)


def torque_history(model, path: np.ndarray, dt: float) -> np.ndarray:
    """|τ| = |M q̈ + C q̇ + G| per sample and joint (samples × n), q̇ and q̈ by differences of the path."""
    v = np.gradient(path, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    return np.abs(inverse_terms(model, path, v, a, v))


def torque_along(model, path: np.ndarray, dt: float) -> np.ndarray:
    """max over the path of |τ| = |M q̈ + C q̇ + G| per joint (:func:`torque_history`)."""
    return np.max(torque_history(model, path, dt), axis=0)
