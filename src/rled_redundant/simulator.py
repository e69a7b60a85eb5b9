"""Fixed-step RK4 simulation of a plant and a controller together.

The joint state is ``(x_plant, z_controller)``: the adaptive parameters are integrated
by the same integrator as the arm and the motors. Optionally the controller is sampled
(zero-order hold on its command, forward-Euler update of its states at each sample).
Logs are preallocated; a run whose state stops being finite or leaves the given bounds
ends with a status saying why, and keeps every sample it had.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from .exceptions import ParameterError, SimulationDiverged
from .plant import RLEDPlant
from .results import COMPLETED, Results

__all__ = ["SimulationOptions", "simulate"]


@dataclass(frozen=True, kw_only=True)
class SimulationOptions:
    """How to integrate.

    Attributes:
        horizon: final time [s].
        dt: integration step [s].
        log_every: keep every k-th sample (memory is bounded by horizon / (dt k)).
        control_period: controller sample period in steps (None: evaluated continuously,
            inside every RK4 stage).
        max_joint_velocity: a run with |q̇_i| above this has diverged [rad/s].
        max_current: a run with |I_i| above this has diverged [A].
        max_task_error: a run with ‖e‖ above this has diverged [m].
        raise_on_divergence: raise :class:`SimulationDiverged` (with the results so far
            attached) instead of returning them.
    """

    horizon: float = 20.0
    dt: float = 1e-3
    log_every: int = 1
    control_period: int | None = None
    max_joint_velocity: float = 50.0
    max_current: float = 1e3
    max_task_error: float = 5.0
    raise_on_divergence: bool = False

    def __post_init__(self) -> None:
        if not (self.horizon > 0 and self.dt > 0):
            raise ParameterError(f"horizon and dt must be positive, got {self.horizon} s and {self.dt} s.")
        if self.dt > self.horizon:
            raise ParameterError(f"dt = {self.dt} s is longer than the horizon {self.horizon} s.")
        if self.log_every < 1 or (self.control_period is not None and self.control_period < 1):
            raise ParameterError("log_every and control_period must be >= 1 step.")

    @property
    def steps(self) -> int:
        return int(round(self.horizon / self.dt))


def simulate(plant: RLEDPlant, controller, x0: np.ndarray, options: SimulationOptions = SimulationOptions(),
             *, z0: np.ndarray | None = None, config: dict | None = None,
             progress: Callable[[float], None] | None = None) -> Results:
    """Run ``controller`` on ``plant`` from ``x0`` and return the :class:`Results`."""
    if controller.output_kind == "voltage" and not plant.electric:
        raise ParameterError("This controller outputs motor voltages but the plant has no motors; "
                             "give the plant MotorParameters, or use a torque-level controller.")
    if controller.output_kind == "torque" and plant.electric:
        raise ParameterError("This controller outputs torques but the plant is driven by voltages; "
                             "give the controller a motor_model (static motor model) or drop the plant's motors.")
    if options.control_period is not None:
        period = options.control_period * options.dt
        limit = getattr(controller, "max_sample_period", None)
        if limit is not None and period >= limit:
            raise ParameterError(
                f"A sampled controller at {period:g} s is unstable for this controller: its states are "
                f"updated by forward Euler between samples, which needs a period below {limit:g} s "
                f"(twice the command filter's time constant). Shorten control_period, or lengthen "
                f"the filter time constant.")
    x0 = np.asarray(x0, dtype=float)
    plant.split(x0)
    n, nx = plant.n, plant.nx
    if z0 is None:
        zc = controller.initial_state(0.0, x0[:n], x0[n:2 * n], x0[2 * n:] if plant.electric else None)
    else:
        zc = np.asarray(z0, dtype=float)
    dt, steps = options.dt, options.steps
    n_log = steps // options.log_every + 1
    started = time.perf_counter()

    def joint_rate(t, s, want=False):
        x, z = s[:nx], s[nx:]
        out = controller.evaluate(t, x[:n], x[n:2 * n], x[2 * n:] if plant.electric else None, z, want)
        return np.concatenate([plant.derivative(t, x, out.command), out.state_rate]), out

    logs: dict[str, np.ndarray] = {}
    t_log = np.empty(n_log)

    def record(k, t, s, out):
        x, z = s[:nx], s[nx:]
        q, v = x[:n], x[n:2 * n]
        row = {"q": q, "v": v}
        if plant.electric:
            row["I"] = x[2 * n:]
            row["tau"] = plant.torque(x)
            row["U"] = out.command
            row["U_applied"] = plant.applied_voltage(out.command)
            v_hit, c_hit = plant.limits_hit(x, out.command)
            row["voltage_limit_hit"] = v_hit
            row["current_limit_hit"] = c_hit
        else:
            row["tau"] = out.command
        row.update(out.signals)
        M = plant.model.mass_matrix(q)
        L = plant.motors.inductance if plant.electric else None
        row["lyapunov"] = controller.lyapunov(out.signals, M, L, z)
        if not logs:
            for name, value in row.items():
                value = np.asarray(value)
                logs[name] = np.zeros((n_log, *value.shape), dtype=value.dtype)
        for name, value in row.items():
            logs[name][k] = value
        t_log[k] = t

    s = np.concatenate([x0, zc])
    status = COMPLETED
    k_log = 0
    t = 0.0
    held = None
    last_progress = -1
    for step in range(steps + 1):
        t = step * dt
        sampled = options.control_period is None or step % options.control_period == 0
        want = step % options.log_every == 0
        if options.control_period is None:
            k1, out = joint_rate(t, s, True)
        else:
            if sampled:
                held = controller.evaluate(t, s[:n], s[n:2 * n], s[2 * n:nx] if plant.electric else None, s[nx:], True)
            out = held
        if want:
            record(k_log, t, s, out)
            k_log += 1
        reason = _divergence(s, nx, n, plant.electric, out.signals, options)
        if reason:
            status = f"diverged at t = {t:.3f} s: {reason}"
            break
        if step == steps:
            break
        if options.control_period is None:
            k2, _ = joint_rate(t + dt / 2, s + dt / 2 * k1)
            k3, _ = joint_rate(t + dt / 2, s + dt / 2 * k2)
            k4, _ = joint_rate(t + dt, s + dt * k3)
            s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        else:
            s = _rk4_held(plant, s, nx, t, dt, held)
        if plant.electric and plant.motors.current_limit is not None:
            lim = plant.motors.current_limit
            s[2 * n:nx] = np.clip(s[2 * n:nx], -lim, lim)
        if progress is not None:
            pct = int(100 * step / steps)
            if pct != last_progress:
                last_progress = pct
                progress(t / options.horizon)
    results = Results(
        t=t_log[:k_log].copy(), signals={k: v[:k_log].copy() for k, v in logs.items()},
        config={**(config or {}), "simulation": asdict(options)}, status=status,
        wall_time=time.perf_counter() - started)
    if status != COMPLETED and options.raise_on_divergence:
        err = SimulationDiverged(f"The run {status}; the results up to then are in .results.")
        err.results = results
        raise err
    return results


def _rk4_held(plant, s, nx, t, dt, held):
    """RK4 of the plant with the command held, Euler for the sampled controller's states."""
    x = s[:nx]
    u = held.command
    k1 = plant.derivative(t, x, u)
    k2 = plant.derivative(t + dt / 2, x + dt / 2 * k1, u)
    k3 = plant.derivative(t + dt / 2, x + dt / 2 * k2, u)
    k4 = plant.derivative(t + dt, x + dt * k3, u)
    out = s.copy()
    out[:nx] = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    out[nx:] = s[nx:] + dt * held.state_rate
    return out


def _divergence(s, nx, n, electric, signals, options: SimulationOptions) -> str:
    if not np.all(np.isfinite(s)):
        bad = "plant state" if not np.all(np.isfinite(s[:nx])) else "controller state (adaptive parameters)"
        return f"the {bad} is no longer finite"
    vmax = float(np.max(np.abs(s[n:2 * n])))
    if vmax > options.max_joint_velocity:
        return f"a joint velocity reached {vmax:.3g} rad/s (limit {options.max_joint_velocity:g})"
    if electric:
        imax = float(np.max(np.abs(s[2 * n:nx])))
        if imax > options.max_current:
            return f"a motor current reached {imax:.3g} A (limit {options.max_current:g})"
    if signals is not None and "e" in signals:
        enorm = float(np.linalg.norm(signals["e"]))
        if not math.isfinite(enorm) or enorm > options.max_task_error:
            return f"the task error reached {enorm:.3g} m (limit {options.max_task_error:g})"
    return ""
