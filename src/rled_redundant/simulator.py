"""Fixed-step RK4 simulation of a plant and a controller together.

The joint state is ``(x_plant, z_controller)``: the adaptive parameters are integrated
by the same integrator as the arm and the motors. Optionally the controller is sampled
(zero-order hold on its command and on its state rate: RK4 of a constant rate is a
forward-Euler step of its states).
Logs are preallocated for every ``log_every``-th sample (memory does not grow during a run);
a run whose state stops being finite or leaves the given bounds ends with a status saying
why, and keeps every sample it had.

The step works in place on preallocated buffers; the RK4 sums and the divergence checks are
compiled (:mod:`rled_redundant._numba`). A controller with a fused step runs, when the native
library is available (:mod:`rled_redundant.native`), in the same loop written in compiled code
(:mod:`rled_redundant.compiled_run`: the same calls in the same order, results bit for bit the
same); otherwise, and for every other controller, in the Python loop below. A logged sample stores the state, the command, the
Lyapunov function and the controller's signals (one row copy when they come as a
:class:`~rled_redundant.controllers.base.SignalRow`); what follows from the state and the
command — the motor torque, the applied voltage, the limit hits — is computed from the logs
at the end, by the plant's own formulas.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from ._numba import law
from ._products import dot
from .controllers.base import SINGULAR, ControlOutput, SignalRow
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
    n, nx, electric = plant.n, plant.nx, plant.electric
    if z0 is None:
        zc = controller.initial_state(0.0, x0[:n], x0[n:2 * n], x0[2 * n:] if electric else None)
    else:
        zc = np.asarray(z0, dtype=float)
    dt, steps = options.dt, options.steps
    started = time.perf_counter()
    evaluate, derivative = controller.evaluate, plant.derivative
    s = np.concatenate([x0, zc])  # the joint state (x_plant, z_controller), stepped in place
    nz = s.size - nx
    stage = np.empty_like(s)  # the state an RK4 stage is evaluated at

    def state_views(buffer):  # (q, q̇, I, x_plant, z_controller) of a joint state
        return buffer[:n], buffer[n:2 * n], buffer[2 * n:nx] if electric else None, buffer[:nx], buffer[nx:]

    at_s, at_stage = state_views(s), state_views(stage)
    fused = getattr(controller, "fused_step", None) if options.control_period is None else None
    signal_size = controller.signal_layout.size if fused is not None else 0
    # per RK4 stage i: the joint-state rate k_i = [ẋ, ż_c], followed (fused) by the signals
    buffers = [np.empty(s.size + signal_size) for _ in range(4)]
    k1, k2, k3, k4 = ks = [b[:s.size] for b in buffers]
    kxs = [k[:nx] for k in ks]

    held = None  # a sampled controller's last evaluation

    if options.control_period is not None:
        def joint_rate(t, at, i, want=False):  # the command held, the controller's state at its held rate
            derivative(t, at[3], held.command, kxs[i])
            ks[i][nx:] = held.state_rate
            return held
    elif fused is None:
        def joint_rate(t, at, i, want=False):
            q, v, current, x, z = at
            out = evaluate(t, q, v, current, z, want)
            derivative(t, x, out.command, kxs[i])
            ks[i][nx:] = out.state_rate
            return out
    else:
        # The fused stage: the controller's compiled law writes its command and ż_c (and the
        # signals) straight into the stage's buffers, the plant's compiled law ẋ but q̈, and
        # Pinocchio's ABA q̈ — evaluate() and derivative() without their Python wrappers.
        law, constants, dynamics, views = fused
        (pv, pb), forward_dynamics = plant.fused_rate
        task_stage, layout = controller.stage, controller.signal_layout
        commands = [np.empty(n) for _ in range(4)]
        outs = [b[nx:] for b in buffers]  # [ż_c, signals]
        qdds = [k[n:2 * n] for k in ks]

        def joint_rate(t, at, i, want=False):
            q, v, current, x, z = at
            M, C, G, _ = dynamics(q, v)  # the known model's terms; J, J̇ from `views`, in the law
            command, out, qdd = commands[i], outs[i], qdds[i]
            try:  # the controller's law, then the plant's: q̇, İ, and the net torque in q̈'s place
                status = law(t, M, C, G, *views, q, v, current, z, *constants, want, command, out, pv, pb, x, kxs[i])
            except np.linalg.LinAlgError:
                status = SINGULAR
            if status:
                task_stage.check(status, task_stage.known.jacobian(q), q)
            qdd[:] = forward_dynamics(q, v, qdd)  # eq. 6
            return ControlOutput(command, out[:nz], SignalRow(out[nz:], layout)) if want else None

    log = _Log(steps // options.log_every + 1, plant, controller)
    vmax, imax, emax = float(options.max_joint_velocity), float(options.max_current), float(options.max_task_error)
    state = state_check(s, nx, n, electric, vmax, imax)  # then rk4_combine checks each new state
    status = COMPLETED
    if fused is not None and _compiled(fused[0]):
        compiled_status = _run_compiled(plant, controller, fused, options, s, stage, buffers, log, state, progress)
        if compiled_status is not None:
            return _finish(log, compiled_status, config, options, started)
    last_progress = -1
    lim = plant.motors.current_limit if electric else None
    for step in range(steps + 1):
        t = step * dt
        if options.control_period is not None and step % options.control_period == 0:
            held = evaluate(t, *at_s[:3], at_s[4], True)
        out = joint_rate(t, at_s, 0, True)
        if step % options.log_every == 0:
            log.record(t, s, out)
        reason = _divergence(state, out.signals, emax, options)
        if reason:
            status = f"diverged at t = {t:.3f} s: {reason}"
            break
        if step == steps:
            break
        rk4_stage(s, k1, dt / 2, stage)
        joint_rate(t + dt / 2, at_stage, 1)
        rk4_stage(s, k2, dt / 2, stage)
        joint_rate(t + dt / 2, at_stage, 2)
        rk4_stage(s, k3, dt, stage)
        joint_rate(t + dt, at_stage, 3)
        state = rk4_combine(s, k1, k2, k3, k4, dt, nx, n, electric, vmax, imax)
        if lim is not None:
            s[2 * n:nx] = np.clip(s[2 * n:nx], -lim, lim)
            state = state_check(s, nx, n, electric, vmax, imax)
        if progress is not None:
            pct = int(100 * step / steps)
            if pct != last_progress:
                last_progress = pct
                progress(t / options.horizon)
    return _finish(log, status, config, options, started)


def _finish(log: "_Log", status: str, config: dict | None, options: SimulationOptions, started: float) -> Results:
    results = Results(
        t=log.t[:log.count].copy(), signals=log.signals(),
        config={**(config or {}), "simulation": asdict(options)}, status=status,
        wall_time=time.perf_counter() - started)
    if status != COMPLETED and options.raise_on_divergence:
        err = SimulationDiverged(f"The run {status}; the results up to then are in .results.")
        err.results = results
        raise err
    return results


def _compiled(fused_law) -> bool:
    """Whether the fused step ``fused_law`` runs in :mod:`rled_redundant.compiled_run` (the
    native library is available and the loop knows the law)."""
    from . import native

    if not native.available():
        return False
    from .compiled_run import LAWS

    return fused_law in LAWS


def _run_compiled(plant: RLEDPlant, controller, fused, options: SimulationOptions, s, stage, buffers,
                  log: "_Log", state, progress) -> str | None:
    """The loop of :func:`simulate` for a fused step, in compiled code
    (:func:`rled_redundant.compiled_run.run_steps`), chunk by chunk; the run's status, or None
    (nothing run) when the library cannot reach this pinocchio's objects."""
    from . import native
    from .compiled_run import DIVERGED, HORIZON, LAW_STATUS, run_steps
    from .controllers.proposed import proposed_closed_loop

    law_, constants, _, views = fused
    values, bounds, bound_max = constants[:3]
    feedforward = constants[3] if law_ is proposed_closed_loop else None  # None: the torque-level baseline
    (plant_values, plant_bounds), _ = plant.fused_rate
    known, task_stage = controller.stage.known, controller.stage
    n, nx, electric = plant.n, plant.nx, plant.electric
    known_addresses, plant_addresses = native.addresses(known), native.addresses(plant.model)
    if known_addresses is None or plant_addresses is None:
        return None
    G = known.constant_gravity  # the read-only zeros the Python loop passes, or None: computed
    gravity = int(G is None)
    G = np.empty(n) if G is None else G
    M, C, Mp = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    rates, commands = np.stack(buffers), np.empty((4, n))
    check, where = np.array([float(state[0]), float(state[1])]), np.zeros(2, dtype=np.int64)
    lim = plant.motors.current_limit if electric else None
    current_limit = np.zeros(0) if lim is None else np.asarray(lim, dtype=float) * np.ones(n)
    inductance = np.asarray(plant.motors.inductance, dtype=float) if electric else np.zeros(0)
    slices, N, N1, gains = controller.lyapunov_terms
    log.allocate(controller.signal_layout, (n,))
    motors = np.zeros(0) if electric else None
    step = 0
    while True:
        try:
            why, step, log.count = run_steps(
                step, options.steps, options.dt, options.log_every, s, stage, rates, commands, check, where,
                motors, n, nx, known_addresses, known.tip_id, gravity, plant_addresses, M, C, G, Mp, *views,
                values, bounds, bound_max, feedforward, plant_values, plant_bounds, current_limit,
                float(options.max_joint_velocity), float(options.max_current), float(options.max_task_error),
                log.t, log.x, log.command, log.rows, log.lyapunov, log.count, inductance, slices, N, N1, gains)
        except np.linalg.LinAlgError:
            why, check[0] = LAW_STATUS, SINGULAR
        if why == LAW_STATUS:
            q = (s if where[1] == 0 else stage)[:n]
            task_stage.check(int(check[0]), known.jacobian(q), q)
        if why == DIVERGED:
            return f"diverged at t = {step * options.dt:.3f} s: {_reason(int(check[0]), float(check[1]), options)}"
        if why == HORIZON:
            return COMPLETED
        if progress is not None:
            progress(step * options.dt / options.horizon)


class _Log:
    """Preallocated logs of one run: ``capacity`` samples of the state, the command, the
    Lyapunov function and the controller's signals."""

    def __init__(self, capacity: int, plant: RLEDPlant, controller) -> None:
        self.plant, self.controller = plant, controller
        self.capacity, self.count = capacity, 0
        self.t = np.empty(capacity)
        self.x = np.empty((capacity, plant.nx))
        self.lyapunov = np.empty(capacity)
        self.command = None  # allocated at the first sample, as the signals
        self.rows = None  # SignalRow values, or
        self.named: dict[str, np.ndarray] = {}  # one array per signal of a plain mapping
        self.layout = None
        self.inductance = plant.motors.inductance if plant.electric else None

    def allocate(self, layout, command_shape: tuple) -> None:
        """The command and signal-row logs (at the first sample; before it for compiled code,
        which writes rows of ``layout``)."""
        self.command = np.empty((self.capacity, *command_shape))
        self.layout = layout
        self.rows = np.empty((self.capacity, layout.size))

    def record(self, t: float, s: np.ndarray, out) -> None:
        k, nx, n = self.count, self.plant.nx, self.plant.n
        signals = out.signals
        if k == 0:
            if isinstance(signals, SignalRow):
                self.allocate(signals.layout, np.shape(out.command))
            else:
                self.command = np.empty((self.capacity, *np.shape(out.command)))
        if self.rows is not None:
            record_row(k, t, s, out.command, signals.values, self.t, self.x, self.command, self.rows)
        else:
            self.t[k] = t
            self.x[k] = s[:nx]
            self.command[k] = out.command
            for name, value in (signals or {}).items():
                if name not in self.named:
                    value = np.asarray(value)
                    self.named[name] = np.zeros((self.capacity, *value.shape), dtype=value.dtype)
                self.named[name][k] = value
        M = self.plant.model.mass_matrix(s[:n])
        self.lyapunov[k] = self.controller.lyapunov(signals, M, self.inductance, s[nx:])
        self.count = k + 1

    def signals(self) -> dict[str, np.ndarray]:
        """The logged signals by name, as :class:`Results` holds them (new arrays)."""
        plant, K, n = self.plant, self.count, self.plant.n
        x, u = self.x[:K], self.command[:K] if self.command is not None else np.zeros((0, n))
        out = {"q": x[:, :n].copy(), "v": x[:, n:2 * n].copy()}
        if plant.electric:
            m = plant.motors
            current = x[:, 2 * n:].copy()
            out["I"] = current
            out["tau"] = m.torque_constant * current                                   # eq. 10
            out["U"] = u.copy()
            out["U_applied"] = plant.applied_voltage(u).copy()
            out["voltage_limit_hit"] = (np.zeros(u.shape, bool) if m.voltage_limit is None
                                        else np.abs(u) > m.voltage_limit)
            out["current_limit_hit"] = (np.zeros(current.shape, bool) if m.current_limit is None
                                        else np.abs(current) >= m.current_limit)
        else:
            out["tau"] = u.copy()
        if self.rows is not None:
            rows = self.rows[:K]
            out.update({name: _columns(rows, self.layout, name) for name in self.layout.shapes})
        else:
            out.update({name: values[:K].copy() for name, values in self.named.items()})
        out["lyapunov"] = self.lyapunov[:K].copy()
        return out


def _columns(rows: np.ndarray, layout, name: str) -> np.ndarray:
    """Signal ``name`` of every logged row, shape (K, *shape), a new contiguous array."""
    where = layout.slices[name]
    return np.ascontiguousarray(rows[:, where]).reshape(rows.shape[0], *layout.shapes[name])


@law
def record_row(k, t, s, command, row, times, states, commands, rows):
    """Row k of the logs: the time, the plant state (the first entries of the joint state
    ``s``), the command and the controller's signal row."""
    times[k] = t
    states[k] = s[:states.shape[1]]
    commands[k] = command
    rows[k] = row


@law
def rk4_stage(s: np.ndarray, k: np.ndarray, h: float, out: np.ndarray) -> None:
    """``out = s + h k``: the state at an RK4 stage."""
    for i in range(s.size):
        out[i] = s[i] + h * k[i]


@law
def rk4_update(s: np.ndarray, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, dt: float) -> None:
    """``s ← s + dt/6 (k1 + 2 k2 + 2 k3 + k4)`` in place: one RK4 step."""
    h = dt / 6.0
    for i in range(s.size):
        s[i] = s[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@law
def rk4_combine(s, k1, k2, k3, k4, dt, nx, n, electric, max_joint_velocity, max_current):
    """:func:`rk4_update` of the joint state, then :func:`state_check` of the new state."""
    rk4_update(s, k1, k2, k3, k4, dt)
    return state_check(s, nx, n, electric, max_joint_velocity, max_current)


def _divergence(state: tuple[int, float], signals, max_task_error: float, options: SimulationOptions) -> str:
    """Why the run must stop, or "": the state check (:func:`state_check`) and ‖e‖."""
    code, value = state
    if code:
        return _reason(code, value, options)
    if signals is not None and "e" in signals:
        e = np.asarray(signals["e"], dtype=float)
        enorm = math.sqrt(dot(e, e))
        if not math.isfinite(enorm) or enorm > max_task_error:
            return _reason(TASK_ERROR, enorm, options)
    return ""


TASK_ERROR = 5  # a divergence code past state_check's: ‖e‖ above max_task_error (value ‖e‖)


def _reason(code: int, value: float, options: SimulationOptions) -> str:
    """The message of a divergence ``code`` (:func:`state_check`'s, or TASK_ERROR)."""
    if code == 1:
        return "the plant state is no longer finite"
    if code == 2:
        return "the controller state (adaptive parameters) is no longer finite"
    if code == 3:
        return f"a joint velocity reached {value:.3g} rad/s (limit {options.max_joint_velocity:g})"
    if code == 4:
        return f"a motor current reached {value:.3g} A (limit {options.max_current:g})"
    return f"the task error reached {value:.3g} m (limit {options.max_task_error:g})"


@law
def state_check(s, nx, n, electric, max_joint_velocity, max_current):
    """``(code, value)``: 0 when the joint state may go on; 1, 2: the plant, the controller
    part is not finite; 3, 4: max |q̇_i|, max |I_i| is past its bound (``value``)."""
    for i in range(s.size):
        if not math.isfinite(s[i]):
            for j in range(nx):
                if not math.isfinite(s[j]):
                    return 1, 0.0
            return 2, 0.0
    vmax = np.max(np.abs(s[n:2 * n]))
    if vmax > max_joint_velocity:
        return 3, vmax
    if electric:
        imax = np.max(np.abs(s[2 * n:nx]))
        if imax > max_current:
            return 4, imax
    return 0, 0.0
