"""The engine's loop: fixed-step RK4 of the closed loop, the controller in every stage.

This file is the source of both paths of the engine. :mod:`rled_redundant.engine.compose`
puts it, unchanged, into a module of its own for each configuration, after binding the names
it leaves free: the components' laws —

* ``plant_measure(x) -> y``, ``plant_law(t, x, u, p) -> (ẋ, signals)``,
* ``sensor_law(t, y, p) -> y`` (what the controller reads of y: exact, or encoders and current sensors),
* ``known_terms(robot, q, q̇) -> KnownTerms`` (the controller's known model),
* ``reference_law(t, p)``, ``task_law(known, ref, q̇, p)``, ``subtask_law(q, q̇, known, p) -> (g, ġ)``,
* ``controller_law(t, y, known, task, sub, x_c, p) -> (u, ẋ_c, signals)``,

the ``Subtask`` type, ``borrow`` (the identity when interpreted; compiled, the same arrays as views
that own nothing, so that handing them from law to law costs no reference count), and the glue
that the schemas generate (``unpack_plant``, ``unpack_controller``, ``pack_plant``,
``pack_controller``, ``write_signals``, ``write_plant_signals``). Run as Python it is the
interpreted path; compiled by numba (:mod:`rled_redundant.accel`), the same code is the compiled
one. Nothing here knows a component by name.

The joint state ``s = [x_plant, x_controller]`` is integrated as one vector: the adaptive
parameters by the same RK4 step as the arm and the motors. A sampled controller
(``opts.period`` > 0 steps) is evaluated at its samples only; in between its command and its
state rate are held (RK4 of a constant rate is a forward-Euler step of its states); with
``opts.delay`` its command reaches the plant at the next sample (one sample's computation).
"""

import math

import numpy as np

# The names this loop leaves free, declared here and bound per configuration by engine/compose.py
# (the laws and ``borrow`` from its bindings, the rest from its glue; it checks that it binds
# exactly these).
plant_measure = sensor_law = known_terms = reference_law = task_law = subtask_law = controller_law = None
plant_law = Subtask = borrow = None
unpack_plant = unpack_controller = pack_plant = pack_controller = write_signals = write_plant_signals = None

# logs.status: the step being evaluated, the samples logged, why run() stopped (and which bound row
# or state entry), whether a previous step's k4 is in work.k4, the steps whose signals are summed,
# and (set before the run) the first step of the integrals "after the first second"
STEP, LOGGED, STOP, WHICH, HAVE_K4, SUMMED, SINCE = 0, 1, 2, 3, 4, 5, 6
STATUS_SIZE = 7
RUNNING, HORIZON, NOT_FINITE, BOUND = 0, 1, 2, 3  # logs.status[STOP]
# logs.total's rows: Σ row over every step; ∫ row² dt and ∫ row² dt from step status[SINCE], each by
# the trapezoidal rule over every step (eq. 50's integral, whatever is logged); the last step's row²
SUM, SQUARES, SQUARES_SINCE, LAST_SQUARES = 0, 1, 2, 3


def closed_loop(t, s, rate, row, log, p):
    """The closed loop at (t, s): its rate into ``rate`` (and with ``log`` its signals into
    ``row``); the command."""
    x = unpack_plant(s, p.plant_offsets)
    xc = unpack_controller(s, p.controller_offsets)
    y = sensor_law(t, plant_measure(x), p.sensor)
    known = known_terms(p.known, y.q, y.v)
    ref = reference_law(t, p.reference)
    task = task_law(known, ref, y.v, p.task)
    g, g_dot = subtask_law(y.q, y.v, known, p.subtask)
    sub = Subtask(g=g, g_dot=g_dot)
    u, xc_rate, signals = controller_law(t, y, known, task, sub, xc, p.controller)
    x_rate, plant_signals = plant_law(t, x, u, p.plant)
    pack_plant(rate, p.plant_offsets, x_rate)
    pack_controller(rate, p.controller_offsets, xc_rate)
    if log:
        write_signals(row, p.signal_offsets, task, sub, signals, plant_signals)
    return u


def held_loop(t, s, rate, row, u, held_rate, nx, p):
    """The plant at (t, s) under a held command ``u``; the controller's state at ``held_rate``."""
    x_rate, plant_signals = plant_law(t, unpack_plant(s, p.plant_offsets), u, p.plant)
    pack_plant(rate, p.plant_offsets, x_rate)
    rate[nx:] = held_rate
    write_plant_signals(row, p.signal_offsets, plant_signals)


def evaluate(t, s, rate, row, log, work, sample, nx, p):
    """One RK4 stage: the closed loop (at every stage when continuous, at a sample when sampled,
    where its command and state rate are kept to hold), else the held loop. With a delay the
    plant gets the previous sample's command (the first sample's at the first)."""
    held_u, held_rate, pending = work.held_u, work.held_rate, work.pending
    if sample:
        u = closed_loop(t, s, rate, row, log, p)
        if held_u.size:  # a sampled controller
            held_rate[:] = rate[nx:]
            if pending.size:  # the command computed now is applied at the next sample
                if not math.isfinite(pending[0]):
                    pending[:] = u
                held_u[:] = pending
                pending[:] = u
                held_loop(t, s, rate, row, held_u, held_rate, nx, p)
            else:
                held_u[:] = u
    else:
        held_loop(t, s, rate, row, held_u, held_rate, nx, p)


def check(s, row, bounds, status, value):
    """Whether the run may go on: every entry of ``s`` finite, and every bound row
    ``(kind, start, stop, limit)`` kept — kind 0: max |s[start:stop]|, kind 1: ‖row[start:stop]‖.
    Else the reason into ``status[STOP]``, ``status[WHICH]`` and the offending value into ``value[0]``."""
    if not math.isfinite(s.sum()):  # one sum (it overflows only when an entry is huge), then the entry
        for i in range(s.size):
            if not math.isfinite(s[i]):
                status[STOP], status[WHICH], value[0] = NOT_FINITE, i, s[i]
                return False
    for b in range(bounds.shape[0]):
        start, stop, limit = int(bounds[b, 1]), int(bounds[b, 2]), bounds[b, 3]
        if bounds[b, 0] == 0.0:
            size = np.max(np.abs(s[start:stop]))
        else:
            size = np.linalg.norm(row[start:stop])
        if not size <= limit:
            status[STOP], status[WHICH], value[0] = BOUND, b, size
            return False
    return True


def run(first, last, s, work, logs, p, opts):
    """Steps ``first`` to at most ``last − 1`` of the run on the joint state ``s`` (in place).

    At each step: the first stage (the controller sampled or held), the divergence checks (a
    state or signal that fails them is not logged: the status says what it was), the local
    error estimate ``(dt/6)(k₄ − k₁')`` of the previous step (k₁' this step's first stage: an
    embedded third-order pair with RK4; for a sampled controller, on the steps between its
    samples only), the log of every ``opts.log_every``-th sample and of the last step, the
    running peak, sum and integrals of the square of every signal entry, the peak and range of
    every state entry (exact whatever is logged), then the three other stages and the RK4 update. ``logs.status`` says where it is
    (step, samples logged) and why it stopped; a law's exception leaves it at the step that
    raised it. The bookkeeping writes into the work arrays (a ufunc's output argument), so that
    a step allocates nothing of its own on either path (``fmax``/``fmin``: NumPy deprecates that
    argument for maximum/minimum; the state is finite here, and a signal's NaN is left out of its
    peak)."""
    s, work, logs, p = borrow(s), borrow(work), borrow(logs), borrow(p)
    k1, k2, k3, k4, stage, row, scratch = work.k1, work.k2, work.k3, work.k4, work.stage, work.row, work.scratch
    acc, row_abs = work.acc, work.row_abs
    nx, dt = opts.nx, opts.dt
    status = logs.status
    for step in range(first, last):
        t = step * dt
        status[STEP] = step
        evaluate(t, s, k1, row, True, work, opts.period == 0 or step % opts.period == 0, nx, p)
        if not check(s, row, p.bounds, status, logs.value):
            return
        # the previous step's local error, from its k4 and this k1 — not across a sample of a
        # sampled controller, where the held command jumps between the two (the estimate would
        # measure the hold's jump, not the integration)
        if status[HAVE_K4] == 1 and (opts.period == 0 or step % opts.period != 0):
            np.subtract(k4, k1, acc)
            np.abs(acc, acc)
            np.multiply(acc, dt / 6.0, acc)
            np.fmax(logs.error, acc, logs.error)
        if step % opts.log_every == 0 or step == opts.steps:  # (the last step always: the run's end is data)
            k = status[LOGGED]
            logs.t[k] = t
            logs.state[k] = s[:nx]
            logs.signals[k] = row
            status[LOGGED] = k + 1
        summarise(s, row, logs, acc, row_abs, step, dt)
        status[SUMMED] += 1
        if step == opts.steps:
            status[STOP] = HORIZON
            return
        continuous = opts.period == 0
        stage_at(s, k1, 0.5 * dt, stage)
        evaluate(t + 0.5 * dt, stage, k2, scratch, False, work, continuous, nx, p)
        stage_at(s, k2, 0.5 * dt, stage)
        evaluate(t + 0.5 * dt, stage, k3, scratch, False, work, continuous, nx, p)
        stage_at(s, k3, dt, stage)
        evaluate(t + dt, stage, k4, scratch, False, work, continuous, nx, p)
        rk4_update(s, k1, k2, k3, k4, dt, acc, stage)
        status[HAVE_K4] = 1
        status[STEP] = step + 1


def summarise(s, row, logs, acc, row_abs, step, dt):
    """The running peak, sum and integrals of the square of every signal entry, and the peak and
    range of every state entry, in place (``acc``, ``row_abs``: work arrays of s's and the row's
    size). The integrals add step ``step``'s interval, ``(dt/2)(row²_{k−1} + row²_k)``."""
    peak_row, peak_state = logs.peak[:row.size], logs.peak[row.size:]
    np.abs(row, row_abs)
    np.fmax(peak_row, row_abs, peak_row)
    np.abs(s, acc)
    np.fmax(peak_state, acc, peak_state)
    np.fmin(logs.low, s, logs.low)
    np.fmax(logs.high, s, logs.high)
    total = logs.total
    np.add(total[SUM], row, total[SUM])
    np.multiply(row, row, row_abs)
    last = total[LAST_SQUARES]
    if step > 0:
        np.add(last, row_abs, last)
        np.multiply(last, 0.5 * dt, last)
        np.add(total[SQUARES], last, total[SQUARES])
        if step > logs.status[SINCE]:
            np.add(total[SQUARES_SINCE], last, total[SQUARES_SINCE])
    last[:] = row_abs


def put(out, start, stop, x):
    """``out[start:stop] = x``: how the glue writes an array part (a matrix raveled by the glue)
    into a flat array; a part of the wrong size raises, as the slice assignment does. One function
    for every part, so that numba compiles one slice assignment (and its shape check) per array
    type, not one per part: about 0.2 s of CPU each, 0.05 s through here."""
    out[start:stop] = x


def stage_at(s, k, h, out):
    """``out = s + h k``: the state of an RK4 stage."""
    np.multiply(k, h, out)
    np.add(s, out, out)


def rk4_update(s, k1, k2, k3, k4, dt, acc, tmp):
    """``s += (dt/6)(k₁ + 2k₂ + 2k₃ + k₄)``, in place (``acc``, ``tmp``: work arrays of s's size)."""
    np.multiply(k2, 2.0, acc)
    np.add(k1, acc, acc)
    np.multiply(k3, 2.0, tmp)
    np.add(acc, tmp, acc)
    np.add(acc, k4, acc)
    np.multiply(acc, dt / 6.0, acc)
    np.add(s, acc, s)
