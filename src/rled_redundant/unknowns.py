"""What the proposed controller does not know, measured after a run from the true plant.

The networks of eqs. 25 and 31 are there to learn the parts of the dynamics the controller's
known model leaves out. In a simulation those parts can be computed — from the true plant,
which the controller never sees — and set beside what the networks output. This module does
that from the logged samples, after the run (a controller's ``truth``, run as a derived
signal by the engine with the plant's own values), so that knowledge and truth stay apart: no
law reads it.

With the controller's r, I_d and the measured q, q̇, I, at each logged sample:

* ``X_tilde`` = X − X̂ of eq. 21: ``(M − M̂) v̇_r + (C − Ĉ) v_r + (G − Ĝ)`` with
  ``v_r = q̇ + r`` and v̇_r by finite differences over the logged samples [N·m];
* ``unknown_torque`` = what eq. 29's network and robust term must supply together for r to
  follow its nominal dynamics (from eqs. 20 and 29): ``X − X̂ + F(q̇) + T_d + (K̂_m − K_m) I_d``
  [N·m] — the network's target Ŵᵀξ → this, in the paper's split X̃ for the network, the rest
  for ρ̂;
* ``H_tilde`` = H − Ĥ of eqs. 24 and 33: ``H = R I + k_v q̇ + L İ_d`` with the true motors,
  ``Ĥ = R̂ I + k̂_v q̇ + L̂ İ_d`` when the controller feeds it forward (else 0), İ_d by finite
  differences (the command filter's İ̂_d lags it by τ_f) [V];
* ``unknown_voltage`` = ``H − Ĥ + K_d``: what eq. 33's network and robust term must supply [V].

The finite differences are second order in the logging interval (``np.gradient``): exact
enough with ``log_every = 1`` at 1 ms, a smoothed figure at coarser logging.
"""

from __future__ import annotations

import numpy as np

from .plant import friction, sinusoids

__all__ = ["proposed_unknowns", "over_time", "UNKNOWNS"]

#: The names :func:`proposed_unknowns` adds to a run's signals, with their units.
UNKNOWNS = {"X_tilde": "N·m", "unknown_torque": "N·m", "H_tilde": "V", "unknown_voltage": "V"}


def _rate(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.gradient(x, t, axis=0) if len(t) > 1 else np.zeros_like(x)


def proposed_unknowns(t: np.ndarray, signals: dict, plant, known, known_motors, feedforward: bool) -> dict:
    """The four signals of the module docstring over the logged samples (K each, n wide).

    Args:
        t: the samples' times [s]; signals: the run's logged signals (q, v, I, r, I_d).
        plant: the true plant's values (:class:`~rled_redundant.plant.PlantValues`).
        known, known_motors: the controller's known model and motors.
        feedforward: whether the controller feeds Ĥ forward (``feedforward = "filter"``).
    """
    from .accel.samples import inverse_terms  # (here, not at the top: no law's import)

    q, v, I, r, I_d = (np.asarray(signals[k]) for k in ("q", "v", "I", "r", "I_d"))
    robot, motors = plant.robot, plant.motors
    v_r = v + r
    v_r_dot = _rate(v_r, t)
    # X − X̂ over every sample in one pass of each model (accel.samples)
    X_tilde = inverse_terms(robot, q, v, v_r_dot, v_r) - inverse_terms(known, q, v, v_r_dot, v_r)
    applied = (np.array([friction(vk, plant.friction) for vk in v]).reshape(v.shape)   # F(q̇) + T_d: what the plant
               + over_time(t, plant.torque_disturbance))                                 # adds that no model holds
    unknown_torque = X_tilde + applied + (known_motors.torque_constant - motors.torque_constant) * I_d
    I_d_dot = _rate(I_d, t)
    H = motors.resistance * I + motors.back_emf_constant * v + motors.inductance * I_d_dot
    H_hat = (known_motors.resistance * I + known_motors.back_emf_constant * v + known_motors.inductance * I_d_dot
             if feedforward else np.zeros_like(H))
    K_d = over_time(t, plant.voltage_disturbance)
    return {"X_tilde": X_tilde, "unknown_torque": unknown_torque, "H_tilde": H - H_hat,
            "unknown_voltage": H - H_hat + K_d}


def over_time(t: np.ndarray, d) -> np.ndarray:
    """The plant's :func:`~rled_redundant.plant.sinusoids` at every sample time, shape (K, n): the
    law itself, called once with the frequencies as a column (ω t is then k × K, and
    ``S sin(ω t) + C cos(ω t)`` n × K)."""
    return sinusoids(np.asarray(t, dtype=float), d._replace(frequencies=np.asarray(d.frequencies)[:, None])).T.reshape(
        len(t), d.sine.shape[0])
