"""What every controller shares: its state layout, its output, and step 1 of the design
(the task-space law of eq. 29 with its adaptation laws, eqs. 35 and 37)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .._numba import Pack, law, part
from .._validation import nonnegative_entries, positive_diagonal
from .._products import dot, mv
from ..adaptation import Modifications, bound_rate, bound_regressor, delta_rate, weight_rate
from ..exceptions import ParameterError, SingularConfigurationError
from ..model import ModelTerms, RobotModel, TaskKind, chain_jacobian_derivatives
from ..rbf import RBFNetwork, gaussian_basis
from ..redundancy import (
    MANIPULABILITY_FLOOR, JointLimitAvoidance, LinearSubtask, ManipulabilityGradient, NoSubtask, _singular_message,
    joint_limit_subtask, linear_subtask, manipulability, manipulability_gradient,
)
from ..reference import CircleReference, SinusoidReference, circle_sample, sinusoid_sample
from .task_space import (
    TaskTerms, _pose_errors, eq29, network_input, network_input_dim, network_input_law, task_errors, task_space_law,
    task_space_terms,
)

__all__ = ["StateLayout", "ControlOutput", "Controller", "TaskSpaceStage", "TaskSpaceGains", "SignalRow",
           "task_space_rates", "task_space_step"]


class StateLayout:
    """Named slices of a flat controller state vector."""

    def __init__(self, **shapes: tuple[int, ...]):
        self.shapes = dict(shapes)
        self.slices: dict[str, slice] = {}
        start = 0
        for name, shape in shapes.items():
            size = int(np.prod(shape)) if shape else 1
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start
        # how view() reads each part: a scalar index, a flat slice, or a slice to reshape
        self._readers = {
            name: (self.slices[name].start, None) if shape == () else (self.slices[name], shape if len(shape) > 1 else None)
            for name, shape in shapes.items()
        }

    def view(self, z: np.ndarray, name: str) -> np.ndarray | float:
        where, shape = self._readers[name]
        if shape is None:
            return z[where]
        return z[where].reshape(shape)

    def pack(self, **parts) -> np.ndarray:
        z = np.empty(self.size)
        slices = self.slices
        for name, value in parts.items():
            z[slices[name]] = value.ravel() if isinstance(value, np.ndarray) and value.ndim > 1 else value
        return z


class SignalRow(Mapping):
    """The signals of one controller evaluation as one flat vector, read by name.

    A compiled controller step writes its signals in the order of ``layout`` (a
    :class:`StateLayout`) into ``values``; the simulator logs such a row with one copy.
    Vectors are views into ``values``, scalars are floats.
    """

    __slots__ = ("values", "layout")

    def __init__(self, values: np.ndarray, layout: StateLayout) -> None:
        self.values = values
        self.layout = layout

    def __getitem__(self, name: str):
        value = self.layout.view(self.values, name)
        return float(value) if self.layout.shapes[name] == () else value

    def __iter__(self):
        return iter(self.layout.shapes)

    def __len__(self) -> int:
        return len(self.layout.shapes)

    def __contains__(self, name) -> bool:
        return name in self.layout.shapes


@dataclass(slots=True)
class ControlOutput:
    """One evaluation of a controller: its command, its state rate, and what to log."""

    command: np.ndarray
    state_rate: np.ndarray
    signals: Mapping[str, np.ndarray | float] | None = None


class Controller(Protocol):
    """``u, ż_c = c(t, q, q̇, I, z_c)``: a system with its own state (python-control style).

    That is all the simulator needs. A controller may also offer ``fused_step`` (see
    :attr:`~rled_redundant.controllers.proposed.ProposedController.fused_step`): its compiled
    law with the plant's rate in one call, which the simulator then uses in place of
    :meth:`evaluate` for continuous runs; the results must be the same bit for bit.
    """

    output_kind: str  # "voltage" or "torque"
    layout: StateLayout

    def initial_state(self) -> np.ndarray: ...

    def evaluate(self, t: float, q: np.ndarray, v: np.ndarray, current: np.ndarray | None,
                 zc: np.ndarray, want_signals: bool = False) -> ControlOutput: ...

    def to_dict(self) -> dict: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class TaskSpaceGains:
    """Gains of step 1 (eq. 29) and its adaptation (eqs. 35, 37).

    Attributes:
        alpha: diagonal of α (m entries; the paper's diag(5, 10)) [1/s].
        K1: diagonal of K₁ (n entries; the paper's 100) [N·m·s/rad].
        gamma_W: Γ_W = γ_W I (the paper's I₅) [-].
        gamma_phi: Γ_φ = γ_φ I (the paper's "I₇", four entries used) [-].
        gamma_delta: γ of δ̇ = −γδ [1/s].
        delta0: δ(0) [N·m].
        phi0: φ̂(0), four entries [b1 N·m, b2 N·m·s/rad, b3 N·m, ε_N N·m].
    """

    alpha: np.ndarray
    K1: np.ndarray
    gamma_W: float = 1.0
    gamma_phi: float = 1.0
    gamma_delta: float = 1.0
    delta0: float = 1.0
    phi0: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", positive_diagonal(self.alpha, "Gain alpha"))
        object.__setattr__(self, "K1", positive_diagonal(self.K1, "Gain K1"))
        if self.gamma_W < 0 or self.gamma_phi < 0 or self.gamma_delta < 0 or self.delta0 < 0:
            raise ParameterError("TaskSpaceGains: adaptation gains, γ and δ(0) must be >= 0.")
        object.__setattr__(self, "phi0", nonnegative_entries(self.phi0, 4, "TaskSpaceGains.phi0", " (eq. 28)"))

    def sized(self, m: int, n: int) -> "TaskSpaceGains":
        from dataclasses import replace
        if self.alpha.size not in (1, m) or self.K1.size not in (1, n):
            raise ParameterError(
                f"alpha needs 1 or m = {m} entries and K1 1 or n = {n}, got {self.alpha.size} and {self.K1.size}.")
        return replace(self, alpha=np.broadcast_to(self.alpha, (m,)).copy(), K1=np.broadcast_to(self.K1, (n,)).copy())

    def to_dict(self) -> dict:
        return {"alpha": self.alpha.tolist(), "K1": self.K1.tolist(), "gamma_W": self.gamma_W,
                "gamma_phi": self.gamma_phi, "gamma_delta": self.gamma_delta, "delta0": self.delta0,
                "phi0": self.phi0.tolist()}


class TaskSpaceStage:
    """Step 1 of the design: the generalized force of eq. 29 and the rates of Ŵ, φ̂, δ.

    The proposed controller divides its output by K̂_m to get I_d; the baseline applies it
    as a torque. One implementation serves both.

    Its :attr:`pack` holds the gains and the first network for the compiled laws and, for a
    position task with a shipped reference (sinusoid, circle) or a shipped joint-space subtask
    (none, linear, joint limits, the manipulability gradient), their parameters, so that a
    fused controller step samples and evaluates them itself, with their own laws
    (:func:`inlined_reference`, :func:`inlined_subtask`; the manipulability gradient from
    the joint Jacobians the model's dynamics pass leaves); other references and subtasks
    are called from Python.
    """

    def __init__(self, known: RobotModel, reference, subtask, gains: TaskSpaceGains,
                 network: RBFNetwork, modifications: Modifications = Modifications()):
        self.known = known
        self._reference = reference
        self._subtask = subtask
        self.gains = gains.sized(known.m, known.n)
        self.network = network
        self.modifications = modifications
        if reference.dimension != known.m:
            raise ParameterError(
                f"The reference has {reference.dimension} coordinates but the {known.task.value} task has "
                f"m = {known.m}; give a reference of the task's dimension.")
        expected = network_input_dim(known.m, known.n)
        if network.input_dim != expected:
            raise ParameterError(
                f"The first network takes y = [z̈_d, ż_d, z_d, ė, q, q̇, g, ġ] of 4m + 4n = {expected} "
                f"entries, but its centres have {network.input_dim}.")

        net, mods = network, modifications
        self.pose = known.task is TaskKind.POSE
        self.bound_max = None if mods.bound_max is None else float(mods.bound_max)
        g = self.gains
        self.reference_code, reference_parts = _inlined_reference_parts(reference, self.pose)
        self.subtask_code, subtask_parts = _inlined_subtask_parts(subtask, known)
        self.parts = (g.alpha, g.K1, g.phi0, net.centers, net._inv_denominator, net.input_scale, net.input_offset,
                      (g.gamma_W, g.gamma_phi, g.gamma_delta, mods.sigma_weights, mods.sigma_bounds, mods.delta_floor),
                      (self.reference_code, self.subtask_code), *reference_parts, *subtask_parts)
        self.pack = Pack(*self.parts)
        self._samples: dict[float, tuple] = {}
        self._python_reference, self._python_subtask = not self.reference_code, not self.subtask_code
        self._joint_jacobians = self.subtask_code == _MANIPULABILITY

    @property
    def reference(self):
        """The desired trajectory (fixed at construction: the pack may hold its parameters)."""
        return self._reference

    @property
    def subtask(self):
        """The subtask (fixed at construction, as the reference)."""
        return self._subtask

    def step_inputs(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple:
        """What a fused step (:func:`task_space_step`) takes from Python at ``(t, q, q̇)``:
        ``(J6, J̇6, M, C, G, z, errors, samples, g, ġ, joint Jacobians)`` — the known model's
        terms, and the reference, subtask and pose errors where the pack does not hold them
        (None otherwise)."""
        known = self.known
        M, C, G, J6, Jdot6, tip = known.frame_dynamics(q, v)
        samples = np.stack(self.reference_at(t)) if self._python_reference else None
        g, gdot = self._subtask.evaluate(known, q, v) if self._python_subtask else (None, None)
        if self.pose:
            mt = ModelTerms(z=tip.translation.copy(), rotation=tip.rotation, J=J6, Jdot=Jdot6)
            z, *errors = _pose_errors(mt, self._reference, samples[0], samples[1], J6, v)
            errors = np.stack(errors)
        else:
            z, errors = tip.translation, None
        Jw = known.joint_jacobians() if self._joint_jacobians else None
        return J6, Jdot6, M, C, G, z, errors, samples, g, gdot, Jw

    def fused_inputs(self):
        """``(dynamics, views)`` for a fused controller step in the simulator, or None when the
        pack does not hold the reference and the subtask of a position task: ``dynamics(q, q̇)``
        gives the known model's ``(M, C, G, tip placement)`` (:meth:`RobotModel.dynamics_function`) and leaves
        in Pinocchio's data what ``views`` reads — ``(J_w, J̇_w, v_lin, v_ang, p, in_support,
        joint Jacobians or None)``, from which the fused step computes the tip's J and J̇
        (:func:`~rled_redundant.model.frame_jacobians_lwa`) instead of two more Pinocchio calls."""
        if self._python_reference or self._python_subtask or self.pose:
            return None
        known = self.known
        views = known.kinematics_views()
        return known.dynamics_function(), (*views, known.chain_structure()[2],
                                           views[0] if self._joint_jacobians else None)

    def evaluate_with(self, law, t, q, v, current, zc, constants: tuple, want_signals: bool, state_size: int,
                      signal_layout: StateLayout) -> ControlOutput:
        """A controller's evaluation through its compiled step ``law(t, *step_inputs(t, q, q̇), q, q̇,
        I, z_c, *constants, want_signals, command, out)``, which writes the command and
        ``[ż_c, signals]`` and returns the status of step 1 (raised here as an error)."""
        inputs = self.step_inputs(t, q, v)
        command = np.empty(self.known.n)
        out = np.empty(state_size + (signal_layout.size if want_signals else 0))
        try:
            status = law(float(t), *inputs, q, v, current, zc, *constants, want_signals, command, out)
        except np.linalg.LinAlgError:
            status = SINGULAR
        self.check(status, inputs[0], q)
        signals = SignalRow(out[state_size:], signal_layout) if want_signals else None
        return ControlOutput(command, out[:state_size], signals)

    def check(self, status: int, J6: np.ndarray, q: np.ndarray) -> None:
        """Raise :class:`SingularConfigurationError` for a fused step's status."""
        if status == REGULAR:
            return
        det = manipulability(J6[self.known.task.rows])
        if status == SINGULAR:
            raise SingularConfigurationError(_singular_message(det))
        raise SingularConfigurationError(
            f"det(J Jᵀ) = {det:.3g} at q = {q}: the arm is at a singularity, the manipulability "
            f"gradient is undefined there. Start from a configuration away from it.")

    def reference_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``reference.sample(t)``, remembered for the last two instants: an RK4 step samples
        at t, t + h/2 twice and t + h, the next step's first instant."""
        sample = self._samples.get(t)
        if sample is None:
            if len(self._samples) > 1:
                self._samples.pop(next(iter(self._samples)))
            sample = self._samples[t] = self.reference.sample(t)
        return sample

    def evaluate(self, t, q, v, W, phi, delta):
        """Return ``(force, dW, dphi, ddelta, terms, xi, rho)`` — eqs. 29, 35, 37 and δ̇ = −γδ."""
        terms: TaskTerms = task_space_terms(self.known, self.reference, self.subtask, self.gains.alpha, t, q, v)
        force, dW, dphi, ddelta, xi, rho, _ = task_space_rates(
            terms.X, terms.J, terms.e, terms.r, network_input(terms, q, v), v, np.ascontiguousarray(W),
            np.ascontiguousarray(phi), float(delta), self.pack.values, self.pack.bounds, self.bound_max)
        return force, dW, dphi, ddelta, terms, xi, rho

    def to_dict(self) -> dict:
        return {"gains": self.gains.to_dict(), "network": self.network.to_dict(),
                "modifications": self.modifications.__dict__.copy(),
                "reference": self.reference.to_dict(), "subtask": self.subtask.to_dict()}



# the parts of TaskSpaceStage.pack (the first parts of ProposedController's), in their order
(_ALPHA, _K1, _PHI0, _CENTERS, _INV_DENOMINATOR, _INPUT_SCALE, _INPUT_OFFSET, _STAGE_GAINS, _INLINED, _REFERENCE,
 _SUBTASK) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13)
STAGE_PARTS = 17  # four parts for the reference, four for the subtask

# what the pack holds of the reference and the subtask (part _INLINED)
_PYTHON, _SINUSOID, _CIRCLE = 0, 1, 2
_NO_SUBTASK, _LINEAR, _JOINT_LIMITS, _MANIPULABILITY = 1, 2, 3, 4


def _inlined_reference_parts(reference, pose: bool):
    none = np.zeros(0)
    if not pose and type(reference) is SinusoidReference:
        r = reference
        return _SINUSOID, (r.center, r.amplitude, r.frequency, r.phase)
    if not pose and type(reference) is CircleReference:
        r = reference
        b = r.radius if r.radius2 is None else r.radius2
        return _CIRCLE, (r.center, r._u, r._w, (r.radius, b, r.frequency, r.phase))
    return _PYTHON, (none, none, none, none)


def _inlined_subtask_parts(subtask, known):
    none = np.zeros(0)
    if type(subtask) is NoSubtask:
        return _NO_SUBTASK, (none, none, none, none)
    if type(subtask) is LinearSubtask and subtask.matrix.shape == (known.n, known.n):
        return _LINEAR, (subtask.matrix, subtask.offset, none, none)
    if type(subtask) is JointLimitAvoidance and subtask.applies_to(known):
        return _JOINT_LIMITS, (known.lower_limits, known.upper_limits, (subtask.gain,), none)
    if type(subtask) is ManipulabilityGradient:
        return _MANIPULABILITY, ((subtask.gain,), *known.chain_structure())
    return _PYTHON, (none, none, none, none)


@law
def inlined_reference(t, values, bounds):
    """``(z_d, ż_d, z̈_d)`` at t of the reference a stage pack holds (reference code ≠ 0)."""
    if part(values, bounds, _INLINED)[0] == _SINUSOID:
        return sinusoid_sample(t, part(values, bounds, _REFERENCE), part(values, bounds, _REFERENCE + 1),
                               part(values, bounds, _REFERENCE + 2), part(values, bounds, _REFERENCE + 3))
    c = part(values, bounds, _REFERENCE + 3)
    return circle_sample(t, part(values, bounds, _REFERENCE), part(values, bounds, _REFERENCE + 1),
                         part(values, bounds, _REFERENCE + 2), c[0], c[1], c[2], c[3])


@law
def inlined_subtask(q, v, values, bounds, joint_jacobians, tip):
    """``(g, ġ, det(J Jᵀ))`` of the subtask a stage pack holds (subtask code ≠ 0); the
    manipulability gradient (``joint_jacobians`` not None: the model's world joint
    Jacobians, ``tip`` the tip position) is undefined when det ≤ MANIPULABILITY_FLOOR."""
    n = q.size
    if joint_jacobians is not None:
        rows = part(values, bounds, _ALPHA).size
        J, H, Hd = chain_jacobian_derivatives(joint_jacobians, tip, v, part(values, bounds, _SUBTASK + 1),
                                              part(values, bounds, _SUBTASK + 2).reshape((n, n)),
                                              part(values, bounds, _SUBTASK + 3), rows)
        return manipulability_gradient(J, H, Hd, v, part(values, bounds, _SUBTASK)[0])
    code = part(values, bounds, _INLINED)[1]
    if code == _NO_SUBTASK:
        zero = np.zeros(n)
        return zero, zero, np.inf
    if code == _LINEAR:
        g, gdot = linear_subtask(part(values, bounds, _SUBTASK).reshape((n, n)), part(values, bounds, _SUBTASK + 1),
                                 q, v)
        return g, gdot, np.inf
    g, gdot = joint_limit_subtask(part(values, bounds, _SUBTASK), part(values, bounds, _SUBTASK + 1),
                                  part(values, bounds, _SUBTASK + 2)[0], q, v)
    return g, gdot, np.inf


@law
def network_parts(values, bounds, first):
    """``(centres, 1/(kσ²), input scale, input offset)`` of an RBF network stored as parts
    ``first`` to ``first + 3`` of a pack."""
    inv_denominator = part(values, bounds, first + 1)
    scale = part(values, bounds, first + 2)
    centers = part(values, bounds, first).reshape((inv_denominator.size, scale.size))
    return centers, inv_denominator, scale, part(values, bounds, first + 3)


@law
def task_space_rates(X, J, e, r, y, v, W, phi, delta, values, bounds, bound_max):
    """Step 1 after the task-space terms: ``(force, Ŵ̇, φ̂̇, δ̇, ξ, ρ̂, Ŵᵀξ)`` — eq. 29 with
    the rates of eqs. 35, 37 and δ̇ = −γδ, for the network input y; the gains are the
    parts of a :class:`TaskSpaceStage` pack."""
    K1, phi0 = part(values, bounds, _K1), part(values, bounds, _PHI0)
    gains = part(values, bounds, _STAGE_GAINS)
    gamma_W, gamma_phi, gamma_delta, sigma_weights, sigma_bounds, delta_floor = (
        gains[0], gains[1], gains[2], gains[3], gains[4], gains[5])
    centers, inv_denominator, scale, offset = network_parts(values, bounds, _CENTERS)
    xi = gaussian_basis(y, centers, inv_denominator, scale, offset)
    B = bound_regressor(v)
    rho = dot(B, phi)                                                          # eq. 28, ρ̂ = Bᵀφ̂
    nn = mv(W.T, xi)
    force = eq29(X, K1, r, J, e, nn, rho, delta)                               # eq. 29
    dW = weight_rate(gamma_W, xi, r, W, sigma_weights)                         # eq. 35
    r_norm = math.sqrt(dot(r, r))
    dphi = bound_rate(gamma_phi, B, r_norm, phi, phi0, sigma_bounds, bound_max)  # eq. 37
    ddelta = delta_rate(gamma_delta, delta, delta_floor)                      # δ̇ = −γδ
    return force, dW, dphi, ddelta, xi, rho, nn


REGULAR, SINGULAR, SINGULAR_GRADIENT = 0, 1, 2  # the status of a fused step: J Jᵀ singular, eq. 48 undefined


@law
def task_space_step(t, J6, Jdot6, M, C, G, z, errors, samples, g_given, gdot_given, joint_jacobians, q, v, W, phi,
                    delta, values, bounds, bound_max):
    """Step 1 of a fused controller step at t, the stage's parameters in ``values, bounds``:
    ``(status, force, Ŵ̇, φ̂̇, δ̇, ξ, ρ̂, Ŵᵀξ, z, z_d, e, e_N, r, g)``, status REGULAR,
    SINGULAR (J Jᵀ) or SINGULAR_GRADIENT (eq. 48 undefined).

    From the known model's terms (J6, J̇6: the tip's 6-D frame Jacobian and its rate, of which
    the task takes the first m rows); the reference and the subtask come from the pack
    (``samples``, ``g_given`` None) or, evaluated in Python, from ``samples`` (rows z_d, ż_d,
    z̈_d) and ``g_given``, ``gdot_given``; the manipulability gradient takes the model's
    world ``joint_jacobians`` (None for other subtasks). Position tasks pass
    ``errors = None`` (the errors come from ``z``, the tip position); the pose task passes
    the rows ``[e, ė, de/dt]`` of ``_pose_errors``. See :meth:`TaskSpaceStage.step_inputs`.
    """
    m = part(values, bounds, _ALPHA).size
    J, Jdot = J6[:m], Jdot6[:m]
    status = REGULAR
    if samples is None:
        zd, dzd, ddzd = inlined_reference(t, values, bounds)
    else:
        zd, dzd, ddzd = samples[0], samples[1], samples[2]
    if g_given is None:
        g, gdot, det = inlined_subtask(q, v, values, bounds, joint_jacobians, z)
        if not det > MANIPULABILITY_FLOOR:
            status = SINGULAR_GRADIENT
    else:
        g, gdot = g_given, gdot_given
    if errors is None:
        z_task = z[:m]
        e, edot = task_errors(z_task, zd, dzd, J, v)
        e_rate = edot
    else:
        z_task, e, edot, e_rate = z, errors[0], errors[1], errors[2]
    Jp, vr, vr_dot, r, eN, X, regular = task_space_law(J, Jdot, M, C, G, e, e_rate, dzd, ddzd, g, gdot,
                                                       part(values, bounds, _ALPHA), v)
    if not regular:
        status = SINGULAR
    force, dW, dphi, ddelta, xi, rho, nn = task_space_rates(
        X, J, e, r, network_input_law(ddzd, dzd, zd, edot, q, v, g, gdot), v, W, phi, delta, values, bounds, bound_max)
    return status, force, dW, dphi, ddelta, xi, rho, nn, z_task, zd, e, eN, r, g


@law
def put(out, j, x):
    """Write ``x`` into ``out`` from ``j`` on; return where it ends."""
    out[j:j + x.size] = x
    return j + x.size


@law
def put_task_signals(out, j, z, zd, e, eN, r, g):
    """Write the signals of step 1 that every controller's ``signal_layout`` starts with —
    ``z, z_d, e, e_N, r, g`` — into ``out`` from ``j`` on; return where they end."""
    j = put(out, j, z)
    j = put(out, j, zd)
    j = put(out, j, e)
    j = put(out, j, eN)
    j = put(out, j, r)
    return put(out, j, g)
