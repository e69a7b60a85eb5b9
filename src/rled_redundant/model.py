"""The robot model: the one module that talks to Pinocchio.

From a URDF, a tip frame and a task kind, :class:`RobotModel` gives the task
coordinates ``z(q)`` (eq. 1), the task Jacobian ``J(q)`` (eq. 3), ``J̇(q, q̇)``
(eq. 2), and the terms of eq. 6: the inertia matrix ``M(q)``, Pinocchio's Coriolis
matrix ``C(q, q̇)`` (the paper's ``V``, with ``Ṁ − 2C`` skew-symmetric, eq. 8) and
the gravity vector ``G(q)``.

The *known* model a controller uses is the same URDF with perturbed inertial
parameters (:class:`InertialPerturbation`), built by Pinocchio in the same way
(:meth:`RobotModel.perturbed`).
"""

from __future__ import annotations

import enum
import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from ._numba import law
from ._products import cross_into, dot, mm, mv
from .exceptions import (
    FrameNotFoundError,
    MalformedUrdfError,
    ParameterError,
    SingularConfigurationError,
    StateSizeError,
    UnsupportedRobotError,
)
from .urdf import resolve_robot

__all__ = [
    "TaskKind",
    "GRAVITY_IN_PLANE",
    "GRAVITY_ALONG_AXES",
    "InertialPerturbation",
    "ModelTerms",
    "RobotModel",
    "SINGULAR_TOLERANCE",
]

#: Smallest singular value of J below which a configuration counts as singular [m/rad or rad/rad].
SINGULAR_TOLERANCE = 1e-3

#: Gravity in the plane of motion of a planar arm whose joints turn about z: a vertical arm [m/s²].
GRAVITY_IN_PLANE = (0.0, -9.81, 0.0)
#: Gravity along the joint axes of such an arm: a horizontal arm, for which G(q) = 0 [m/s²].
GRAVITY_ALONG_AXES = (0.0, 0.0, -9.81)

_SUPPORTED_JOINTS = {
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
}


class TaskKind(enum.Enum):
    """What the task coordinates ``z`` of eq. 1 are."""

    PLANAR = "planar"
    """x–y position of the tip frame in the world frame (m = 2)."""
    POSITION = "position"
    """3-D position of the tip frame in the world frame (m = 3)."""
    POSE = "pose"
    """Position and orientation of the tip frame (m = 6); orientation errors are rotation vectors."""

    @property
    def dimension(self) -> int:
        return {TaskKind.PLANAR: 2, TaskKind.POSITION: 3, TaskKind.POSE: 6}[self]

    @property
    def rows(self) -> slice:
        """Rows of Pinocchio's 6-D LOCAL_WORLD_ALIGNED frame Jacobian that form J."""
        return {TaskKind.PLANAR: slice(0, 2), TaskKind.POSITION: slice(0, 3), TaskKind.POSE: slice(0, 6)}[self]


@dataclass(frozen=True, kw_only=True)
class InertialPerturbation:
    """How a known model's inertial parameters differ from the true ones.

    Attributes:
        mass_scale: factor on every link mass, or ``{link_name: factor}`` (others 1) [-].
            A single factor leaves the payload link alone (see ``payload_mass``); a
            mapping that names the payload link scales it too.
        inertia_scale: factor on every link's rotational inertia about its centre of
            mass, or ``{link_name: factor}``, with the same rule for the payload link [-].
        payload_link: link that carries the payload; ``None`` means the link of the tip frame.
        payload_mass: the payload mass the known model assumes [kg]; ``None`` keeps the
            URDF's, ``0.0`` removes it. The payload is a point mass at its link's origin
            in the known model.
    """

    mass_scale: float | Mapping[str, float] = 1.0
    inertia_scale: float | Mapping[str, float] = 1.0
    payload_link: str | None = None
    payload_mass: float | None = None

    def __post_init__(self) -> None:
        for label in ("mass_scale", "inertia_scale"):
            value = getattr(self, label)
            factors = value.values() if isinstance(value, Mapping) else [value]
            if any(not (float(f) > 0.0) for f in factors):
                raise ParameterError(f"InertialPerturbation.{label} must be positive, got {value!r}.")
            if isinstance(value, Mapping):
                object.__setattr__(self, label, dict(value))
        if self.payload_mass is not None and self.payload_mass < 0.0:
            raise ParameterError(f"InertialPerturbation.payload_mass must be >= 0 kg, got {self.payload_mass}.")

    def scale_for(self, label: str, link: str) -> float:
        value = getattr(self, label)
        if isinstance(value, Mapping):
            return float(value.get(link, 1.0))
        return float(value)

    @property
    def is_identity(self) -> bool:
        return (
            self.payload_mass is None
            and all(
                (set(getattr(self, k).values()) <= {1.0}) if isinstance(getattr(self, k), Mapping)
                else getattr(self, k) == 1.0
                for k in ("mass_scale", "inertia_scale")
            )
        )


@dataclass(slots=True)
class ModelTerms:
    """Everything one model evaluation gives at ``(q, q̇)``.

    Attributes:
        z: task position (eq. 1): x–y, or 3-D; for POSE the 3-D position, the orientation
            being in ``rotation``.
        rotation: world orientation of the tip frame (3×3).
        J: task Jacobian (m×n), eq. 3.
        Jdot: its time derivative (m×n).
        M: inertia matrix (n×n) [kg·m²].
        C: Coriolis matrix (n×n), eq. 6's V [kg·m²/s].
        G: gravity torque (n,) [N·m].
    """

    z: np.ndarray
    rotation: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    M: np.ndarray | None = None
    C: np.ndarray | None = None
    G: np.ndarray | None = None


class RobotModel:
    """A fixed-base serial arm from URDF, its tip frame and its task.

    Build one with :meth:`from_urdf`. All arrays are in SI units, joint-space
    quantities ordered as Pinocchio's velocity vector (``nv`` = n).
    """

    def __init__(
        self,
        *,
        urdf_text: str,
        package_dirs: Sequence[str] = (),
        tip_frame: str,
        task: TaskKind = TaskKind.PLANAR,
        gravity: Sequence[float] = GRAVITY_IN_PLANE,
        locked_joints: Sequence[str] = (),
        locked_positions: Mapping[str, float] | None = None,
        allow_no_redundancy: bool = False,
        source: str = "<string>",
    ) -> None:
        self.urdf_text = urdf_text
        self.package_dirs = list(package_dirs)
        self.task = TaskKind(task)
        self.gravity = tuple(float(g) for g in gravity)
        self.locked_joints = tuple(locked_joints)
        self.locked_positions = dict(locked_positions or {})
        self.allow_no_redundancy = allow_no_redundancy
        self.source = source
        self.tip_frame = tip_frame

        full = _build_pinocchio_model(urdf_text, source)
        self.full_model = full
        self.model = _reduce(full, self.locked_joints, self.locked_positions, source)
        self.model.gravity = pin.Motion(np.array([*self.gravity, 0.0, 0.0, 0.0]))
        _check_joint_types(self.model, source)
        if not self.model.existFrame(tip_frame):
            names = [f.name for f in self.model.frames if f.name != "universe"]
            raise FrameNotFoundError(
                f"Tip frame '{tip_frame}' is not in {source}. Frames that exist: {', '.join(names)}."
            )
        self.tip_id = self.model.getFrameId(tip_frame)
        self.n = self.model.nv
        self.m = self.task.dimension
        if self.m >= self.n and not allow_no_redundancy:
            raise UnsupportedRobotError(
                f"The {self.task.value} task has m = {self.m} coordinates and the arm n = {self.n} "
                f"joints: there is no redundancy to use for a subtask. Choose a task with fewer "
                f"coordinates, or pass allow_no_redundancy=True (in a scenario file: robot.allow_no_redundancy = true) "
                f"to run it anyway."
            )
        self.data = self.model.createData()
        self._rows = self.task.rows
        self._zdim = min(self.m, 3)
        self._lower = np.tril_indices(self.n, -1)
        self.identity = np.eye(self.n)
        self.identity.setflags(write=False)
        self._has_gravity = _gravity_acts(self.model)
        self._crba_symmetric = _crba_is_symmetric(self.model)
        self._no_gravity = np.zeros(self.n)
        self._no_gravity.setflags(write=False)
        self.joint_names = [self.model.names[i] for i in range(1, self.model.njoints)]
        self.lower_limits = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper_limits = np.array(self.model.upperPositionLimit, dtype=float)
        self.effort_limits = np.array(self.model.effortLimit, dtype=float)
        self.velocity_limits = np.array(self.model.velocityLimit, dtype=float)
        self._col_joints = [j for j in range(1, self.model.njoints)]
        self._revolute = np.array(
            [self.model.joints[j].shortname().startswith("JointModelR") for j in self._col_joints])
        parents = list(self.model.parents)
        anc = np.zeros((self.n, self.n), dtype=bool)
        for col, j in enumerate(self._col_joints):
            k = parents[j]
            while k > 0:
                anc[self.model.joints[k].idx_v, col] = True
                k = parents[k]
        self._strict_ancestor = anc
        support = set(self.model.supports[self.model.frames[self.tip_id].parentJoint])
        self._in_support = np.array([j in support for j in self._col_joints], dtype=float)

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        tip_frame: str = "tool",
        task: TaskKind | str = TaskKind.PLANAR,
        *,
        gravity: Sequence[float] = GRAVITY_IN_PLANE,
        locked_joints: Sequence[str] = (),
        locked_positions: Mapping[str, float] | None = None,
        allow_no_redundancy: bool = False,
    ) -> "RobotModel":
        """Load a URDF file, or a shipped robot by name (``planar_3r``, ``panda``, …)."""
        text, dirs = resolve_robot(urdf)
        return cls(
            urdf_text=text, package_dirs=dirs, tip_frame=tip_frame, task=TaskKind(task),
            gravity=gravity, locked_joints=locked_joints, locked_positions=locked_positions,
            allow_no_redundancy=allow_no_redundancy, source=str(urdf),
        )

    def perturbed(self, perturbation: InertialPerturbation) -> "RobotModel":
        """The known model: the same URDF with ``perturbation`` applied, built by Pinocchio."""
        text = _perturb_urdf(self.urdf_text, perturbation, self.payload_link(perturbation))
        return RobotModel(
            urdf_text=text, package_dirs=self.package_dirs, tip_frame=self.tip_frame, task=self.task,
            gravity=self.gravity, locked_joints=self.locked_joints,
            locked_positions=self.locked_positions, allow_no_redundancy=self.allow_no_redundancy,
            source=f"{self.source} (perturbed)",
        )

    def payload_link(self, perturbation: InertialPerturbation | None = None) -> str:
        """The link a perturbation's payload is added to: its ``payload_link``, or by default
        the link carrying the tip frame."""
        if perturbation is not None and perturbation.payload_link is not None:
            return perturbation.payload_link
        frame = self.model.frames[self.tip_id]
        if frame.type == pin.FrameType.BODY:
            return frame.name
        parent = self.model.frames[frame.parentFrame]
        return parent.name

    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames if f.name != "universe"]

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def check_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Raise :class:`StateSizeError` unless ``q`` (and ``v``) have n entries."""
        for label, x in (("q", q), ("v", v)):
            if x is not None and np.shape(x) != (self.n,):
                raise StateSizeError(
                    f"{label} must have shape ({self.n},) for this {self.n}-joint model "
                    f"({', '.join(self.joint_names)}), got shape {np.shape(x)}."
                )

    def evaluate(self, q: np.ndarray, v: np.ndarray, *, dynamics: bool = True) -> ModelTerms:
        """Task kinematics and (optionally) the terms of eq. 6 at ``(q, q̇)``, in one pass."""
        if dynamics:
            M, C, G, J, Jdot, placement = self.task_and_dynamics(q, v)
            G = G.copy() if G is self._no_gravity else G
        else:
            pin.computeJointJacobiansTimeVariation(self.model, self.data, q, v)
            M = C = G = None
            J, Jdot, placement = self._tip_jacobians()
        return ModelTerms(z=placement.translation[: self._zdim].copy(), rotation=placement.rotation.copy(), J=J, Jdot=Jdot,
                          M=M, C=C, G=G)

    def task_and_dynamics(self, q: np.ndarray, v: np.ndarray) -> tuple:
        """``(M, C, G, J, J̇, tip placement)`` at ``(q, q̇)``: :meth:`evaluate` without its
        wrapper, for the simulation step. The arrays are new (G of an arm gravity cannot act
        on is a read-only zero vector); read the tip position from the placement
        (``placement.translation`` is a view into it: keep the placement alive)."""
        M, C, G, J6, Jdot6, placement = self.frame_dynamics(q, v)
        return M, C, G, J6[self._rows], Jdot6[self._rows], placement

    def frame_dynamics(self, q: np.ndarray, v: np.ndarray) -> tuple:
        """:meth:`task_and_dynamics` with the tip's whole 6-D LOCAL_WORLD_ALIGNED Jacobian and
        its time variation, of which the task's J and J̇ are the first m rows."""
        M, C, G, placement = self.dynamics_function()(q, v)
        model, data, tip = self.model, self.data, self.tip_id
        return M, C, G, _frame_jacobian(model, data, tip, _LWA), _frame_jacobian_rate(model, data, tip, _LWA), placement

    def dynamics_function(self):
        """A plain function ``(q, q̇) -> (M, C, G, tip placement)`` bound to this model and its
        choices (gravity, Pinocchio's crba layout), for the simulation step (:func:`_dynamics_terms`):
        the Pinocchio calls of :meth:`frame_dynamics` but the two frame Jacobians, which
        :func:`frame_jacobians_lwa` computes from what it leaves in :meth:`kinematics_views`."""
        return functools.partial(_dynamics_terms, self.model, self.data, self.tip_id, self._crba_symmetric,
                                 self._lower, self._has_gravity, self._no_gravity)

    @property
    def constant_gravity(self) -> np.ndarray | None:
        """G(q) when gravity can do no work on this arm (every joint axis parallel to it): the
        read-only zeros :meth:`dynamics_function` returns for G; None when G depends on q."""
        return None if self._has_gravity else self._no_gravity

    def kinematics_views(self) -> tuple:
        """``(J_w, J̇_w, v_lin, v_ang, p)``: views into Pinocchio's data, updated in place by each
        call of :meth:`dynamics_function`'s function — the world joint Jacobians and their time
        variation, the world velocity of the tip's joint and the tip position — for
        :func:`frame_jacobians_lwa`."""
        data, joint = self.data, self.model.frames[self.tip_id].parentJoint
        return data.J, data.dJ, data.ov[joint].linear, data.ov[joint].angular, data.oMf[self.tip_id].translation

    def _tip_jacobians(self):
        """J, J̇ of the task and the tip placement, from the joint Jacobians already in ``data``."""
        model, data, tip, rows = self.model, self.data, self.tip_id, self._rows
        placement = pin.updateFramePlacement(model, data, tip)
        J = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[rows]
        Jdot = pin.getFrameJacobianTimeVariation(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[rows]
        return J, Jdot, placement

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates z(q) of eq. 1 (position part for POSE)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tip_id].translation[: min(self.m, 3)].copy()

    def tip_placement(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tip_id].copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Task Jacobian J(q) (m×n), eq. 3."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.tip_id, pin.LOCAL_WORLD_ALIGNED)
        return J6[self._rows].copy()

    def jacobian_derivatives(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(J, H, Ḣ)`` with ``H[:, :, k] = ∂J/∂q_k`` and ``Ḣ = dH/dt`` along ``q̇``.

        Closed form for a chain of revolute and prismatic joints, from the world joint
        Jacobians Pinocchio computes (see :func:`chain_jacobian_derivatives`): with joint
        axes ``a_j`` through points ``o_j``, a point ``x`` carried by the
        bodies after a revolute joint ``k`` moves as ``∂x/∂q_k = a_k × (x − o_k)``, a
        direction as ``a_k × x`` (a prismatic joint: ``a_k`` and 0). Differentiating the
        Jacobian columns ``a_j × (p − o_j)`` (``a_j``) once more with these rules gives H;
        the same rules in time (``ȧ_j = Σ_k ∂a_j/∂q_k q̇_k``, …) give Ḣ. Used for the
        manipulability gradient of eq. 48 and its rate, with no finite differences.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        placement = pin.updateFramePlacement(model, data, self.tip_id)
        return chain_jacobian_derivatives(data.J, placement.translation, np.asarray(v, dtype=float),
                                          *self.chain_structure(), self._rows.stop)

    def chain_structure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(revolute, ancestor, in_support)`` for :func:`chain_jacobian_derivatives`: which
        joints are revolute, ``ancestor[k, j]`` whether joint k moves joint j's frame, and
        whether each joint moves the tip (as 0/1)."""
        return self._revolute, self._strict_ancestor, self._in_support

    def joint_jacobians(self) -> np.ndarray:
        """The world-frame joint Jacobians (6×n) of the configuration of the last
        :meth:`frame_dynamics` (or :meth:`evaluate`): a view into Pinocchio's data, which the
        next call overwrites. :func:`chain_jacobian_derivatives` takes them."""
        return self.data.J

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q)  # a new array
        if not self._crba_symmetric:
            M[self._lower] = M.T[self._lower]
        return M

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ from eq. 6 with the given net joint torque (articulated-body algorithm)."""
        return pin.aba(self.model, self.data, q, v, tau)

    def forward_dynamics_function(self):
        """:meth:`forward_dynamics` as a plain function ``(q, q̇, τ) -> q̈`` bound to this
        model's data (no method lookup per call, for the simulation step)."""
        return functools.partial(pin.aba, self.model, self.data)

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def potential_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def inverse_kinematics(
        self, z_target: np.ndarray, q0: np.ndarray, *, rotation: np.ndarray | None = None,
        tol: float = 1e-12, max_iter: int = 200,
    ) -> np.ndarray:
        """A joint configuration near ``q0`` whose tip is at ``z_target`` (damped least squares,
        minimum-norm steps so the result stays close to ``q0``); with ``rotation`` (3×3, world)
        the tip also takes that orientation (the 6-D frame Jacobian, the error
        ``[p* − p, log(R* Rᵀ)]``).

        The steps are compiled arithmetic (:func:`damped_least_squares_step`), not NumPy's
        BLAS and LAPACK, whose kernels (and rounding) depend on the processor: the start of a
        run is the same to the bit on every machine (and so is the run, but for pose tasks,
        whose orientation error is NumPy code)."""
        q = np.array(q0, dtype=float)
        target = np.asarray(z_target, dtype=float)
        R_target = None if rotation is None else np.ascontiguousarray(rotation, dtype=float)
        for _ in range(max_iter):
            if R_target is None:
                err = target - self.task_position(q)
                J = self.jacobian(q)[: err.size]
            else:
                tip = self.tip_placement(q)
                err = np.concatenate([target[:3] - tip.translation,
                                      pin.log3(mm(R_target, np.ascontiguousarray(tip.rotation.T)))])
                J = pin.computeFrameJacobian(self.model, self.data, q, self.tip_id, pin.LOCAL_WORLD_ALIGNED)
            residual = math.sqrt(dot(err, err))
            if residual < tol:
                return q
            q = q + damped_least_squares_step(np.ascontiguousarray(J), err, 1e-10)
        raise ParameterError(
            f"Inverse kinematics did not reach z = {target}{'' if rotation is None else ' with the given orientation'} "
            f"from q0 = {q0} (residual {residual:.3g}): the point may be out of reach."
        )

    def check_regular(self, q: np.ndarray, *, tolerance: float = SINGULAR_TOLERANCE, hint: str = "") -> None:
        """Raise :class:`SingularConfigurationError` if the task Jacobian at ``q`` is singular:
        its smallest singular value below ``tolerance`` (then ``det(J Jᵀ)`` ≈ 0 and J⁺, eq. 4,
        does not exist). ``hint`` says what to change."""
        J = self.jacobian(q)
        sigma = np.linalg.svd(J, compute_uv=False)
        if sigma[-1] < tolerance:
            det = float(np.linalg.det(J @ J.T))
            raise SingularConfigurationError(
                f"The {self.task.value} task Jacobian of {self.source} is singular at q = "
                f"{np.array2string(np.asarray(q), precision=4)} rad: det(J Jᵀ) = {det:.3g}, smallest singular "
                f"value {sigma[-1]:.3g} < {tolerance:g}, so J⁺ (eq. 4) does not exist there. "
                + (hint or "Start from a configuration away from the singularity (bend the arm, e.g. the elbow).")
            )

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.source!r}, tip_frame={self.tip_frame!r}, task={self.task.value}, "
            f"n={self.n}, m={self.m}, gravity={self.gravity})"
        )


@law
def frame_jacobians_lwa(Jw, dJw, joint_linear, joint_angular, p, in_support):
    """``(J, J̇)`` of the tip frame in LOCAL_WORLD_ALIGNED (6×n), from the world joint Jacobians
    ``Jw``, their time variation ``dJw``, the world velocity of the tip's joint and the tip
    position ``p`` (:meth:`RobotModel.kinematics_views`): the columns of the joints that move
    the tip (``in_support``), shifted to the tip,

        J_v = Jw_v − p × Jw_ω,    J̇_v = (J̇w_v − p × J̇w_ω) − ṗ × Jw_ω,   ṗ = v_lin + v_ang × p,

    with the angular rows as they are — the arithmetic, in its order, of Pinocchio's
    getFrameJacobian and getFrameJacobianTimeVariation (tests/test_model.py checks them bit for
    bit)."""
    n = Jw.shape[1]
    J, Jdot = np.zeros((6, n)), np.zeros((6, n))
    pd0 = joint_linear[0] + (joint_angular[1] * p[2] - joint_angular[2] * p[1])
    pd1 = joint_linear[1] + (joint_angular[2] * p[0] - joint_angular[0] * p[2])
    pd2 = joint_linear[2] + (joint_angular[0] * p[1] - joint_angular[1] * p[0])
    for j in range(n):
        if in_support[j] == 0.0:
            continue
        a0, a1, a2 = Jw[3, j], Jw[4, j], Jw[5, j]
        b0, b1, b2 = dJw[3, j], dJw[4, j], dJw[5, j]
        J[0, j] = Jw[0, j] - (p[1] * a2 - p[2] * a1)
        J[1, j] = Jw[1, j] - (p[2] * a0 - p[0] * a2)
        J[2, j] = Jw[2, j] - (p[0] * a1 - p[1] * a0)
        Jdot[0, j] = (dJw[0, j] - (p[1] * b2 - p[2] * b1)) - (pd1 * a2 - pd2 * a1)
        Jdot[1, j] = (dJw[1, j] - (p[2] * b0 - p[0] * b2)) - (pd2 * a0 - pd0 * a2)
        Jdot[2, j] = (dJw[2, j] - (p[0] * b1 - p[1] * b0)) - (pd0 * a1 - pd1 * a0)
        J[3, j], J[4, j], J[5, j] = a0, a1, a2
        Jdot[3, j], Jdot[4, j], Jdot[5, j] = b0, b1, b2
    return J, Jdot


@law
def chain_jacobian_derivatives(Jw: np.ndarray, p: np.ndarray, v: np.ndarray, revolute: np.ndarray,
                               ancestor: np.ndarray, in_support: np.ndarray, rows: int):
    """``(J, H, Ḣ)`` of :meth:`RobotModel.jacobian_derivatives`, first ``rows`` rows of the
    6-D LOCAL_WORLD_ALIGNED versions, from the world joint Jacobians ``Jw`` (6×n, Pinocchio's
    ``data.J``) and the tip position ``p``.

    A revolute joint's column of ``Jw`` is ``(o × a, a)`` for its world axis ``a`` through
    any point ``o`` of the axis; we take ``o = a × (o × a)``, the point nearest the world
    origin (J and its derivatives do not depend on the choice). A prismatic joint's column
    is ``(a, 0)``. ``D[j, k] = ∂(·)_j/∂q_k``; ``ancestor[k, j]``: joint k moves joint j's
    frame; ``in_support[j]``: joint j moves the tip. (Cross products go into preallocated
    rows, and the rows of the axes, points and their derivatives into a few stacked arrays:
    a small array costs more to allocate than to compute.)
    """
    n = v.size
    points = np.zeros((6, n, 3))  # a, o, the J_v columns Dp, and their rates ad, od, Dpd
    a, o, Dp, ad, od, Dpd = points[0], points[1], points[2], points[3], points[4], points[5]
    partials = np.zeros((4, n, n, 3))  # ∂a_j/∂q_k, ∂o_j/∂q_k and their rates
    Da, Do, Dad, Dod = partials[0], partials[1], partials[2], partials[3]
    vectors = np.zeros((5, 3))  # scratch 3-vectors
    d, pd, rel, reld, h = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    for j in range(n):
        if revolute[j]:
            a[j] = Jw[3:6, j]
            cross_into(o[j], a[j], Jw[0:3, j])
        else:
            a[j] = Jw[0:3, j]
    r = p - o  # p − o_j
    # first derivatives of the axes, axis points and tip: ∂a_j/∂q_k = a_k × a_j, ∂x/∂q_k = a_k × (x − o_k)
    for k in range(n):
        if in_support[k]:
            if revolute[k]:
                cross_into(Dp[k], a[k], r[k])
            else:
                Dp[k] = a[k]
        for j in range(n):
            if ancestor[k, j]:
                if revolute[k]:
                    cross_into(Da[j, k], a[k], a[j])
                    for x in range(3):
                        d[x] = o[j, x] - o[k, x]
                    cross_into(Do[j, k], a[k], d)
                else:
                    Do[j, k] = a[k]
    # their time rates along q̇
    for k in range(n):
        for x in range(3):
            pd[x] += Dp[k, x] * v[k]
            for j in range(n):
                ad[j, x] += Da[j, k, x] * v[k]
                od[j, x] += Do[j, k, x] * v[k]
    rd = pd - od  # d(p − o_j)/dt
    for k in range(n):
        if in_support[k]:
            if revolute[k]:
                cross_into(Dpd[k], ad[k], r[k])
                cross_into(Dpd[k], a[k], rd[k], True)
            else:
                Dpd[k] = ad[k]
        for j in range(n):
            if ancestor[k, j]:
                if revolute[k]:
                    cross_into(Dad[j, k], ad[k], a[j])
                    cross_into(Dad[j, k], a[k], ad[j], True)
                    for x in range(3):
                        d[x] = o[j, x] - o[k, x]
                    cross_into(Dod[j, k], ad[k], d)
                    for x in range(3):
                        d[x] = od[j, x] - od[k, x]
                    cross_into(Dod[j, k], a[k], d, True)
                else:
                    Dod[j, k] = ad[k]
    # H[:, j, k] = ∂(column j of J)/∂q_k, columns a_j × (p − o_j) and a_j (revolute), a_j and 0 (prismatic)
    H = np.zeros((6, n, n))
    Hd = np.zeros((6, n, n))
    J = np.zeros((6, n))
    for j in range(n):
        if not in_support[j]:
            continue  # the column of a joint that does not move the tip is zero
        for x in range(3):
            J[x, j] = Dp[j, x]
            if revolute[j]:
                J[3 + x, j] = a[j, x]
        for k in range(n):
            if revolute[j]:
                for x in range(3):
                    rel[x] = Dp[k, x] - Do[j, k, x]  # ∂(p − o_j)/∂q_k
                    reld[x] = Dpd[k, x] - Dod[j, k, x]
                cross_into(h, Da[j, k], r[j])
                cross_into(h, a[j], rel, True)
                for x in range(3):
                    H[x, j, k] = h[x]
                    H[3 + x, j, k] = Da[j, k, x]
                cross_into(h, Dad[j, k], r[j])
                cross_into(h, Da[j, k], rd[j], True)
                cross_into(h, ad[j], rel, True)
                cross_into(h, a[j], reld, True)
                for x in range(3):
                    Hd[x, j, k] = h[x]
                    Hd[3 + x, j, k] = Dad[j, k, x]
            else:
                for x in range(3):
                    H[x, j, k] = Da[j, k, x]
                    Hd[x, j, k] = Dad[j, k, x]
    return J[:rows], H[:rows], Hd[:rows]


@law
def damped_least_squares_step(J, err, damping):
    """``Jᵀ (J Jᵀ + λ I)⁻¹ e``, the minimum-norm step of :meth:`RobotModel.inverse_kinematics`
    (λ = ``damping``): J Jᵀ and the products as :mod:`~rled_redundant._products` rounds them,
    the solve by Gaussian elimination with partial pivoting."""
    m = err.size
    A = mm(J, J.T)
    b = err.copy()
    for i in range(m):
        A[i, i] += damping
    for k in range(m):  # A = L U, b ← L⁻¹ b
        pivot = k
        for i in range(k + 1, m):
            if abs(A[i, k]) > abs(A[pivot, k]):
                pivot = i
        if pivot != k:
            for j in range(m):
                A[k, j], A[pivot, j] = A[pivot, j], A[k, j]
            b[k], b[pivot] = b[pivot], b[k]
        for i in range(k + 1, m):
            f = A[i, k] / A[k, k]
            for j in range(k, m):
                A[i, j] -= f * A[k, j]
            b[i] -= f * b[k]
    y = np.empty(m)  # U y = L⁻¹ b
    for i in range(m - 1, -1, -1):
        total = b[i]
        for j in range(i + 1, m):
            total -= A[i, j] * y[j]
        y[i] = total / A[i, i]
    return mv(J.T, y)


# the Pinocchio calls of the simulation step, looked up once
_crba, _gravity, _coriolis = pin.crba, pin.computeGeneralizedGravity, pin.computeCoriolisMatrix
_frame_placement, _frame_jacobian = pin.updateFramePlacement, pin.getFrameJacobian
_frame_jacobian_rate, _LWA = pin.getFrameJacobianTimeVariation, pin.LOCAL_WORLD_ALIGNED


def _dynamics_terms(model, data, tip, crba_symmetric, lower, has_gravity, no_gravity, q, v):
    """``(M, C, G, tip placement)`` at ``(q, q̇)`` (see :meth:`RobotModel.dynamics_function`)."""
    M = _crba(model, data, q)
    if not crba_symmetric:
        M[lower] = M.T[lower]  # Pinocchio versions whose crba fills the upper triangle only
    G = _gravity(model, data, q) if has_gravity else no_gravity
    # computeCoriolisMatrix also fills the joint Jacobians and their time variation, with the
    # arithmetic of computeJointJacobiansTimeVariation (tests/test_model.py checks it bit for bit)
    C = _coriolis(model, data, q, v)
    return M, C, G, _frame_placement(model, data, tip)


def _crba_is_symmetric(model: pin.Model) -> bool:
    """Whether Pinocchio's crba returns all of M (recent versions) or its upper triangle."""
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) if model.nq else np.zeros(0)
    M = pin.crba(model, model.createData(), q)
    return bool(np.array_equal(M, M.T))


def _gravity_acts(model: pin.Model) -> bool:
    """False when gravity can do no work: every joint axis is parallel to it (a horizontal
    planar arm), so G(q) = 0 for every q and need not be computed."""
    g = np.asarray(model.gravity.linear)
    if not np.any(g):
        return False
    data = model.createData()
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) if model.nq else np.zeros(0)
        if np.any(np.abs(pin.computeGeneralizedGravity(model, data, q)) > 1e-12):
            return True
    return False


def _build_pinocchio_model(urdf_text: str, source: str) -> pin.Model:
    try:
        ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise MalformedUrdfError(
            f"{source} is not well-formed XML ({exc}); fix the file or regenerate it."
        ) from None
    try:
        return pin.buildModelFromXML(urdf_text)
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        raise MalformedUrdfError(
            f"Pinocchio could not read {source} as a URDF ({exc}); check that it has one root "
            f"link and that every joint names existing parent and child links."
        ) from None


def _reduce(model: pin.Model, locked: Sequence[str], positions: Mapping[str, float], source: str) -> pin.Model:
    if not locked:
        return model
    ids = []
    q_ref = pin.neutral(model)
    for name in locked:
        if not model.existJointName(name):
            names = [model.names[i] for i in range(1, model.njoints)]
            raise FrameNotFoundError(
                f"Joint '{name}' to lock is not in {source}. Joints that exist: {', '.join(names)}."
            )
        jid = model.getJointId(name)
        ids.append(jid)
        if name in positions:
            q_ref[model.joints[jid].idx_q] = positions[name]
    return pin.buildReducedModel(model, ids, q_ref)


def _check_joint_types(model: pin.Model, source: str) -> None:
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind not in _SUPPORTED_JOINTS:
            hint = (
                "a floating or planar base is not supported: fix the base in the URDF"
                if kind in ("JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical")
                else "continuous joints (nq = 2) are not supported: give the joint limits and type 'revolute'"
                if kind.startswith("JointModelRUB")
                else "only revolute and prismatic joints are supported"
            )
            raise UnsupportedRobotError(
                f"Joint '{model.names[i]}' of {source} is of type {kind}; {hint}, or lock the joint."
            )
    if model.nq != model.nv:
        raise UnsupportedRobotError(f"{source} has nq = {model.nq} != nv = {model.nv}; only 1-DoF joints are supported.")


def _perturb_urdf(text: str, p: InertialPerturbation, payload_link: str) -> str:
    """Apply ``p`` to the <inertial> elements of a URDF text."""
    root = ET.fromstring(text)
    links = {link.get("name"): link for link in root.findall("link")}
    if payload_link not in links:
        raise FrameNotFoundError(
            f"Payload link '{payload_link}' is not a link of the URDF. Links: {', '.join(links)}."
        )
    for name, link in links.items():
        inertial = link.find("inertial")
        if name == payload_link and p.payload_mass is not None:
            if inertial is not None:
                link.remove(inertial)
            if p.payload_mass > 0.0:
                link.append(_point_mass(p.payload_mass))
            continue
        if inertial is None:
            continue
        # payload_mass=None promises the URDF's payload: a single factor is for the links only
        mass_factor, inertia_factor = (
            1.0 if name == payload_link and not isinstance(getattr(p, label), Mapping)
            else p.scale_for(label, name)
            for label in ("mass_scale", "inertia_scale")
        )
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * mass_factor))
        inertia = inertial.find("inertia")
        if inertia is not None:
            factor = inertia_factor
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(key) is not None:
                    inertia.set(key, repr(float(inertia.get(key)) * factor))
    return ET.tostring(root, encoding="unicode")


def _point_mass(mass: float) -> ET.Element:
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    return inertial
