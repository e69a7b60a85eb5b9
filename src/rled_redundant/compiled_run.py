"""The fused simulation loop in compiled code, Pinocchio called through :mod:`rled_redundant.native`.

:func:`rled_redundant.simulator.simulate` steps a fused controller (its ``fused_step``) from
Python: per RK4 stage it calls the known model's Pinocchio terms, the controller's compiled
closed-loop law and Pinocchio's ABA, each through Python. When the native library is
available it hands the same run to :func:`run_steps` instead, which makes the same calls,
in the same order, on the same buffers, from compiled code: Pinocchio's algorithms through
the library's C functions (the Python objects' own Model and Data, the bindings'
instantiations), the laws directly. The RK4 sequence is that of the Python loop —
:func:`~rled_redundant.simulator.rk4_stage` and :func:`~rled_redundant.simulator.rk4_combine`
— and a logged sample is :func:`~rled_redundant.simulator.record_row` plus the controller's
Lyapunov law, so both give the same results bit for bit (``tests/test_native.py``).

The loop runs a chunk of steps per call and returns to Python with a code saying why it
stopped (chunk done, horizon reached, diverged, singular step), so that progress can be
reported, a divergence explained and every sample already logged kept.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from ._numba import borrowed, borrowed_or_none, law
from ._products import dot
from .controllers.baseline import torque_level_closed_loop, torque_level_lyapunov
from .controllers.proposed import lyapunov_function, proposed_closed_loop
from .simulator import TASK_ERROR, record_row, rk4_combine, rk4_stage, state_check

__all__ = ["run_steps", "LAWS", "CHUNK", "CHUNK_DONE", "HORIZON", "DIVERGED", "LAW_STATUS"]

LAWS = (proposed_closed_loop, torque_level_closed_loop)  # the fused steps' laws the loop runs
CHUNK = 2000  # steps per call: progress and a stopped run's samples come back this often
CHUNK_DONE, HORIZON, DIVERGED, LAW_STATUS = 0, 1, 2, 3  # why run_steps returned

# the C functions of native/pinocchio_step.cpp; addresses are passed as integers
_address = types.intp
dynamics_terms = types.ExternalFunction("rled_dynamics_terms", types.void(
    _address, _address, types.intp, types.intp, _address, _address, _address, _address, _address))
mass_matrix = types.ExternalFunction("rled_mass_matrix", types.void(_address, _address, _address, _address))
forward_dynamics = types.ExternalFunction("rled_forward_dynamics", types.void(
    _address, _address, _address, _address, _address, _address))


@law
def _stage(t, at, rate, command, want, motors, n, nx, known, tip, gravity, plant, M, C, G,
           Jw, dJw, joint_linear, joint_angular, tip_position, in_support, joint_jacobians,
           values, bounds, bound_max, feedforward, plant_values, plant_bounds):
    """One RK4 stage at the joint state ``at``: the known model's M, C, G (and J, J̇ in
    Pinocchio's data), the controller's closed-loop law (``rate`` gets ``[ẋ, ż_c, signals]``
    with the net torque in q̈'s place), then ABA's q̈; the law's status.

    ``feedforward`` is the proposed controller's feedforward code, or None for the
    torque-level baseline; ``motors`` is None for a torque-driven plant (no current), an
    array otherwise. Numba compiles only the branch these types select, so a run compiles the
    law of its own controller only."""
    q, v, x, z = at[:n], at[n:2 * n], at[:nx], at[nx:]
    dynamics_terms(known[0], known[1], tip, gravity, q.ctypes.data, v.ctypes.data, M.ctypes.data, C.ctypes.data,
                   G.ctypes.data)
    out, x_rate = rate[nx:], rate[:nx]
    if motors is None:
        status = torque_level_closed_loop(t, M, C, G, Jw, dJw, joint_linear, joint_angular, tip_position, in_support,
                                          joint_jacobians, q, v, None, z, values, bounds, bound_max, want, command,
                                          out, plant_values, plant_bounds, x, x_rate)
    elif feedforward is not None:
        status = proposed_closed_loop(t, M, C, G, Jw, dJw, joint_linear, joint_angular, tip_position, in_support,
                                      joint_jacobians, q, v, at[2 * n:nx], z, values, bounds, bound_max, feedforward,
                                      None, want, command, out, plant_values, plant_bounds, x, x_rate)
    else:
        status = torque_level_closed_loop(t, M, C, G, Jw, dJw, joint_linear, joint_angular, tip_position, in_support,
                                          joint_jacobians, q, v, at[2 * n:nx], z, values, bounds, bound_max, want,
                                          command, out, plant_values, plant_bounds, x, x_rate)
    qdd = rate[n:2 * n]
    forward_dynamics(plant[0], plant[1], q.ctypes.data, v.ctypes.data, qdd.ctypes.data, qdd.ctypes.data)  # eq. 6
    return status


@law
def run_steps(first, steps, dt, log_every, s, stage, rates, commands, check, where, motors, n, nx,
              known, tip, gravity, plant, M, C, G, Mp,
              Jw, dJw, joint_linear, joint_angular, tip_position, in_support, joint_jacobians,
              values, bounds, bound_max, feedforward, plant_values, plant_bounds,
              current_limit, max_joint_velocity, max_current, max_task_error,
              times, states, logged_commands, rows, lyapunov, logged, inductance, lyapunov_slices, N, N1,
              lyapunov_gains):
    """Steps ``first`` to at most ``first + CHUNK`` of the run (``steps`` in all) on the joint
    state ``s``, as :func:`~rled_redundant.simulator.simulate`'s loop does them; returns
    ``(why, next step, samples logged)``. ``check`` holds the last state check ``(code,
    value)`` (and gets the divergence's), ``where`` the step and stage being evaluated.

    The arguments the laws get have the types the Python loop gives them (signals wanted:
    ``where[1] == 0``, a run-time flag, not the constant True; G read-only when gravity does no
    work), so that numba compiles each law once for both loops instead of once per loop.

    Every array argument is :func:`~rled_redundant._numba.borrowed` (Python holds them for the
    call): the laws' views of them then cost no reference counting."""
    s, stage, rates, commands, check, where = (borrowed(s), borrowed(stage), borrowed(rates), borrowed(commands),
                                               borrowed(check), borrowed(where))
    motors, joint_jacobians = borrowed_or_none(motors), borrowed_or_none(joint_jacobians)
    M, C, G, Mp, Jw, dJw = borrowed(M), borrowed(C), borrowed(G), borrowed(Mp), borrowed(Jw), borrowed(dJw)
    joint_linear, joint_angular = borrowed(joint_linear), borrowed(joint_angular)
    tip_position, in_support = borrowed(tip_position), borrowed(in_support)
    values, bounds, plant_values, plant_bounds = borrowed(values), borrowed(bounds), borrowed(plant_values), \
        borrowed(plant_bounds)
    current_limit, inductance = borrowed(current_limit), borrowed(inductance)
    times, states, logged_commands, rows, lyapunov = (borrowed(times), borrowed(states), borrowed(logged_commands),
                                                      borrowed(rows), borrowed(lyapunov))
    lyapunov_slices, lyapunov_gains = borrowed(lyapunov_slices), borrowed(lyapunov_gains)
    nz = s.size - nx
    electric = motors is not None
    k = logged
    step = first
    while step < first + CHUNK and step <= steps:
        t = step * dt
        where[0], where[1] = step, 0
        status = _stage(t, s, rates[0], commands[0], where[1] == 0, motors, n, nx, known, tip, gravity, plant,
                        M, C, G, Jw, dJw, joint_linear, joint_angular, tip_position, in_support, joint_jacobians,
                        values, bounds, bound_max, feedforward, plant_values, plant_bounds)
        if status:
            check[0] = status
            return LAW_STATUS, step, k
        signals, ls = rates[0][nx + nz:], lyapunov_slices
        e = signals[ls[0]:ls[1]]
        if step % log_every == 0:
            record_row(k, t, s, commands[0], signals, times, states, logged_commands, rows)
            mass_matrix(plant[0], plant[1], s.ctypes.data, Mp.ctypes.data)
            r = signals[ls[2]:ls[3]]
            if feedforward is not None:
                lyapunov[k] = lyapunov_function(e, r, signals[ls[4]:ls[5]], Mp, inductance, s[nx:], N, N1,
                                                lyapunov_gains)
            else:
                lyapunov[k] = torque_level_lyapunov(e, r, Mp, s[nx:], N, lyapunov_gains)
            k += 1
        if check[0] != 0:  # the state check of the last combine (simulator._divergence's order)
            return DIVERGED, step, k
        norm = math.sqrt(dot(e, e))
        if not math.isfinite(norm) or norm > max_task_error:
            check[0], check[1] = TASK_ERROR, norm
            return DIVERGED, step, k
        if step == steps:
            return HORIZON, step, k
        for i in range(1, 4):
            rk4_stage(s, rates[i - 1], dt if i == 3 else dt / 2, stage)
            where[1] = i
            status = _stage(t + (dt if i == 3 else dt / 2), stage, rates[i], commands[i], where[1] == 0, motors, n,
                            nx, known, tip, gravity, plant, M, C, G, Jw, dJw, joint_linear, joint_angular,
                            tip_position, in_support, joint_jacobians, values, bounds, bound_max, feedforward,
                            plant_values, plant_bounds)
            if status:
                check[0] = status
                return LAW_STATUS, step, k
        code, value = rk4_combine(s, rates[0][:s.size], rates[1][:s.size], rates[2][:s.size], rates[3][:s.size],
                                  dt, nx, n, electric, max_joint_velocity, max_current)
        if current_limit.size:
            s[2 * n:nx] = np.clip(s[2 * n:nx], -current_limit, current_limit)
            code, value = state_check(s, nx, n, electric, max_joint_velocity, max_current)
        check[0], check[1] = code, value
        step += 1
    return CHUNK_DONE, step, k
