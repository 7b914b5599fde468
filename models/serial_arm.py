"""Serial arms from a Denavit-Hartenberg table: one pinocchio model and the matching MuJoCo MJCF.

The shared builder of every serial arm in the project (SCORBOT ER-4u, the 7-DoF human arm,
ABB IRB140). A :class:`DHTable` of :class:`DHJoint` rows (geometry, limits, speed limits,
masses and inertias) becomes a :class:`SerialArm` holding

* a pinocchio ``Model`` for numeric forward kinematics, Jacobians and dynamics (RNEA, CRBA);
* an MJCF string describing the same bodies for MuJoCo (:meth:`SerialArm.mjcf`);
* a CasADi ``SX`` forward kinematics written from the same table (pinocchio's CasADi bindings
  are not installed), for derivative back-ends such as IPOPT.

Conventions (standard DH, SI units: m, rad, kg, kg m^2)
    Joint ``i`` (1-based in the DH literature, index ``i-1`` here) is revolute about ``z_{i-1}``
    and the DH frame ``i`` is ``F_i = F_{i-1} Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with
    ``theta_i = q_i + theta_offset_i``. ``F_0 = base`` (the arm's base in the world) and the
    tool frame is ``F_n tool``. Gravity is ``(0, 0, -9.81)`` in the world frame unless given.

    Link ``i`` is the body moved by joint ``i``; its centre of mass ``com`` and its rotational
    inertia ``inertia`` (about the centre of mass) are expressed in DH frame ``F_i``.

    pinocchio frames: ``"link0"`` ... ``"link<n>"`` (the DH frames) and ``"tool"``. Jacobians
    are 6 x n with the linear rows first; ``reference="world"`` (pinocchio
    ``LOCAL_WORLD_ALIGNED``) gives the velocity of the frame's origin in world axes,
    ``"local"`` in the frame's own axes, ``"spatial"`` the spatial (``WORLD``) twist.

    MuJoCo: body ``link<i>`` (i >= 1) has its origin on joint ``i``'s axis (frame
    ``F_{i-1} Rz(q_i)``), hinge axis ``z``; geoms are visual only (no contacts); joint damping
    and armature are zero unless given, so MuJoCo's inverse dynamics equal pinocchio's RNEA.

Example:
    >>> import numpy as np
    >>> from wellposed.models.serial_arm import DHJoint, SerialArm
    >>> arm = SerialArm.from_dh([DHJoint("j1", a=0.5, alpha=0.0, d=0.0, mass=1.0,
    ...                                  com=(-0.25, 0, 0), inertia=np.diag([1e-3, 2e-2, 2e-2]))])
    >>> np.round(arm.forward_kinematics([np.pi / 2])[:3, 3], 6).tolist()
    [0.0, 0.5, 0.0]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from wellposed.models.mjcf import mjcf_full_inertia, mjcf_numbers, mjcf_quaternion

GRAVITY = (0.0, 0.0, -9.81)
REFERENCES = {
    "world": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "local": pin.ReferenceFrame.LOCAL,
    "spatial": pin.ReferenceFrame.WORLD,
}


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """The standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 array."""
    ct, st, ca_, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca_, st * sa, a * ct],
            [st, ct * ca_, -ct * sa, a * st],
            [0.0, sa, ca_, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_transform_symbolic(a: float, alpha: float, d: float, theta: ca.SX) -> ca.SX:
    """The same transform with a CasADi ``theta`` (for IPOPT-ready kinematics)."""
    ct, st = ca.cos(theta), ca.sin(theta)
    ca_, sa = math.cos(alpha), math.sin(alpha)
    return ca.vertcat(
        ca.horzcat(ct, -st * ca_, st * sa, a * ct),
        ca.horzcat(st, ct * ca_, -ct * sa, a * st),
        ca.horzcat(0.0, sa, ca_, d),
        ca.horzcat(0.0, 0.0, 0.0, 1.0),
    )


def _as_transform(value: Any | None, what: str) -> np.ndarray:
    if value is None:
        return np.eye(4)
    array = np.asarray(value, dtype=float)
    if array.shape != (4, 4) or not np.allclose(array[3], [0, 0, 0, 1]):
        raise ValueError(f"{what} must be a 4x4 homogeneous transform, got shape {array.shape}")
    rotation = array[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9):
        raise ValueError(f"{what}: the rotation block is not orthonormal")
    return array


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint and the link it moves, in standard DH form.

    Attributes:
        name: joint name (also names the MuJoCo joint and actuator).
        a: link length along ``x_i`` [m].
        alpha: link twist about ``x_i`` [rad].
        d: link offset along ``z_{i-1}`` [m].
        theta_offset: ``theta_i = q_i + theta_offset`` [rad].
        lower, upper: joint limits on ``q_i`` [rad].
        velocity_limit: largest ``|dq_i/dt|`` [rad/s].
        acceleration_limit: largest ``|d2q_i/dt2|`` [rad/s^2] (used for retiming).
        effort_limit: largest ``|tau_i|`` [N m].
        mass: mass of the link moved by this joint [kg].
        com: centre of mass in DH frame ``F_i`` [m].
        inertia: 3x3 rotational inertia about the centre of mass, axes of ``F_i`` [kg m^2].
    """

    name: str
    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0
    lower: float = -math.pi
    upper: float = math.pi
    velocity_limit: float = math.inf
    acceleration_limit: float = math.inf
    effort_limit: float = math.inf
    mass: float = 0.0
    com: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)
    inertia: Any = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        if not self.lower <= self.upper:
            raise ValueError(f"joint '{self.name}': lower limit {self.lower} > upper {self.upper}")
        if self.mass < 0:
            raise ValueError(f"joint '{self.name}': negative mass {self.mass}")
        for limit in ("velocity_limit", "acceleration_limit", "effort_limit"):
            if not getattr(self, limit) > 0:
                raise ValueError(f"joint '{self.name}': {limit} must be positive")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T):
            raise ValueError(f"joint '{self.name}': inertia must be a symmetric 3x3 matrix")
        if np.linalg.eigvalsh(inertia).min() < -1e-12:
            raise ValueError(f"joint '{self.name}': inertia is not positive semi-definite")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "com", np.asarray(self.com, dtype=float).reshape(3))

    def transform(self, q: float) -> np.ndarray:
        """``F_{i-1} -> F_i`` at joint value ``q``."""
        return dh_transform(self.a, self.alpha, self.d, q + self.theta_offset)

    def link_transform(self) -> np.ndarray:
        """The fixed part ``Rz(theta_offset) Tz(d) Tx(a) Rx(alpha)`` after the joint rotation."""
        return dh_transform(self.a, self.alpha, self.d, self.theta_offset)


@dataclass(frozen=True)
class DHTable:
    """A serial chain of :class:`DHJoint` rows with a base and a tool transform."""

    joints: tuple[DHJoint, ...]
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "serial_arm"

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        if not self.joints:
            raise ValueError("a DH table needs at least one joint")
        names = [j.name for j in self.joints]
        if len(set(names)) != len(names):
            raise ValueError(f"joint names must be unique, got {names}")
        object.__setattr__(self, "base", _as_transform(self.base, "base"))
        object.__setattr__(self, "tool", _as_transform(self.tool, "tool"))

    @property
    def dof(self) -> int:
        return len(self.joints)

    def _array(self, attribute: str) -> np.ndarray:
        array = np.array([getattr(j, attribute) for j in self.joints], dtype=float)
        array.flags.writeable = False  # cached: shared by every caller
        return array

    @cached_property
    def lower(self) -> np.ndarray:
        return self._array("lower")

    @cached_property
    def upper(self) -> np.ndarray:
        return self._array("upper")

    @cached_property
    def velocity_limit(self) -> np.ndarray:
        return self._array("velocity_limit")

    @cached_property
    def acceleration_limit(self) -> np.ndarray:
        return self._array("acceleration_limit")

    @cached_property
    def effort_limit(self) -> np.ndarray:
        return self._array("effort_limit")

    @property
    def total_mass(self) -> float:
        return float(self._array("mass").sum())

    def frames(self, q: Sequence[float]) -> list[np.ndarray]:
        """The DH frames ``F_0 ... F_n`` and the tool frame in the world (plain matrix product)."""
        q = np.asarray(q, dtype=float).reshape(self.dof)
        frames = [self.base.copy()]
        for joint, value in zip(self.joints, q, strict=True):
            frames.append(frames[-1] @ joint.transform(value))
        frames.append(frames[-1] @ self.tool)
        return frames

    def forward_kinematics(self, q: Sequence[float]) -> np.ndarray:
        """The tool frame in the world, by the DH product of transforms (the reference)."""
        return self.frames(q)[-1]

    def symbolic_forward_kinematics(self, q: ca.SX, frame: str = "tool") -> ca.SX:
        """The same product with CasADi symbols: a 4x4 ``SX`` of ``q`` (n x 1).

        Args:
            q: joint values, an ``SX`` column of length ``dof``.
            frame: ``"tool"`` or ``"link<i>"`` (DH frame ``F_i``).
        """
        last = self.dof if frame == "tool" else int(frame.removeprefix("link"))
        transform = ca.SX(self.base)
        for index in range(last):
            joint = self.joints[index]
            transform = ca.mtimes(
                transform,
                dh_transform_symbolic(joint.a, joint.alpha, joint.d, q[index] + joint.theta_offset),
            )
        if frame == "tool":
            transform = ca.mtimes(transform, ca.SX(self.tool))
        return transform


@dataclass
class IKSolution:
    """Result of :meth:`SerialArm.inverse_kinematics`."""

    q: np.ndarray
    success: bool
    position_error: float  # m
    orientation_error: float  # rad (0 when position only)
    iterations: int
    reason: str  # "converged", "iteration_limit" or "non_finite"


def _se3(transform: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(transform[:3, :3]), np.asarray(transform[:3, 3]))


class SerialArm:
    """A serial arm built from a :class:`DHTable`: pinocchio model, MJCF, CasADi kinematics.

    Attributes:
        table: the DH table it was built from.
        model: the pinocchio ``Model`` (``nq == nv == dof``, revolute-z joints).
        data: a pinocchio ``Data`` for the numeric queries of this object.
        gravity: gravity in the world frame [m/s^2].
    """

    def __init__(self, table: DHTable, gravity: Sequence[float] = GRAVITY):
        self.table = table
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.model = self._build_model()
        self.data = self.model.createData()
        self.tool_frame_id = self.model.getFrameId("tool")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dh(
        cls,
        joints: Sequence[DHJoint],
        base: np.ndarray | None = None,
        tool: np.ndarray | None = None,
        name: str = "serial_arm",
        gravity: Sequence[float] = GRAVITY,
    ) -> SerialArm:
        """Build an arm from DH rows, an optional base (world <- F_0) and tool (F_n <- tool)."""
        table = DHTable(
            tuple(joints),
            np.eye(4) if base is None else np.asarray(base, float),
            np.eye(4) if tool is None else np.asarray(tool, float),
            name,
        )
        return cls(table, gravity)

    def _build_model(self) -> pin.Model:
        table = self.table
        model = pin.Model()
        model.name = table.name
        model.gravity = pin.Motion(self.gravity, np.zeros(3))
        parent, placement = 0, table.base
        model.addFrame(pin.Frame("link0", 0, 0, _se3(table.base), pin.FrameType.OP_FRAME))
        for index, joint in enumerate(table.joints):
            effort = np.array([joint.effort_limit if math.isfinite(joint.effort_limit) else 1e10])
            velocity = np.array(
                [joint.velocity_limit if math.isfinite(joint.velocity_limit) else 1e10]
            )
            joint_id = model.addJoint(
                parent,
                pin.JointModelRZ(),
                _se3(placement),
                joint.name,
                effort,
                velocity,
                np.array([joint.lower]),
                np.array([joint.upper]),
            )
            link = joint.link_transform()  # joint frame -> DH frame F_i
            inertia = pin.Inertia(
                joint.mass,
                link[:3, :3] @ joint.com + link[:3, 3],
                link[:3, :3] @ joint.inertia @ link[:3, :3].T,
            )
            model.appendBodyToJoint(joint_id, inertia, pin.SE3.Identity())
            model.addFrame(
                pin.Frame(f"link{index + 1}", joint_id, 0, _se3(link), pin.FrameType.OP_FRAME)
            )
            parent, placement = joint_id, link
        model.addFrame(
            pin.Frame("tool", parent, 0, _se3(placement @ table.tool), pin.FrameType.OP_FRAME)
        )
        return model

    # ------------------------------------------------------------------ properties
    @property
    def dof(self) -> int:
        return self.table.dof

    @property
    def name(self) -> str:
        return self.table.name

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.table.joints]

    @property
    def lower(self) -> np.ndarray:
        return self.table.lower

    @property
    def upper(self) -> np.ndarray:
        return self.table.upper

    @property
    def velocity_limit(self) -> np.ndarray:
        return self.table.velocity_limit

    @property
    def acceleration_limit(self) -> np.ndarray:
        return self.table.acceleration_limit

    @property
    def effort_limit(self) -> np.ndarray:
        return self.table.effort_limit

    def within_limits(self, q: Sequence[float], tolerance: float = 1e-9) -> bool:
        """True when every joint lies inside its limits (up to ``tolerance`` rad)."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tolerance) and np.all(q <= self.upper + tolerance))

    def _q(self, q: Sequence[float]) -> np.ndarray:
        array = np.asarray(q, dtype=float).reshape(-1)
        if array.size != self.dof:
            raise ValueError(f"{self.name}: expected {self.dof} joint values, got {array.size}")
        return array

    def _frame_id(self, frame: str) -> int:
        ids = self.__dict__.setdefault("_frame_ids", {})  # looked up by name on every call
        if frame not in ids:
            if not self.model.existFrame(frame):
                names = ", ".join(f.name for f in self.model.frames if f.name != "universe")
                raise ValueError(f"{self.name}: unknown frame '{frame}' (frames: {names})")
            ids[frame] = self.model.getFrameId(frame)
        return ids[frame]

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, q: Sequence[float], frame: str = "tool") -> np.ndarray:
        """The 4x4 pose of ``frame`` (``"tool"``, ``"link<i>"``) in the world at ``q``."""
        frame_id = self._frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[frame_id].homogeneous.copy()

    def position(self, q: Sequence[float], frame: str = "tool") -> np.ndarray:
        """Position of ``frame``'s origin in the world [m]."""
        return self.forward_kinematics(q, frame)[:3, 3]

    def jacobian(
        self, q: Sequence[float], frame: str = "tool", reference: str = "world"
    ) -> np.ndarray:
        """The 6 x n frame Jacobian, linear rows first.

        Args:
            q: joint values [rad].
            frame: ``"tool"`` or ``"link<i>"``.
            reference: ``"world"`` (origin velocity in world axes), ``"local"`` (in the frame's
                axes) or ``"spatial"`` (pinocchio ``WORLD``: the spatial twist).
        """
        if reference not in REFERENCES:
            raise ValueError(f"reference must be one of {sorted(REFERENCES)}, got '{reference}'")
        frame_id = self._frame_id(frame)
        return pin.computeFrameJacobian(
            self.model, self.data, self._q(q), frame_id, REFERENCES[reference]
        ).copy()

    def poses_and_jacobians(
        self, q: Sequence[float], frames: Sequence[str], reference: str = "world"
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """The 4x4 poses and 6 x n Jacobians of several frames from one kinematics pass.

        The same values as :meth:`forward_kinematics` and :meth:`jacobian` per frame, for the
        price of one (an iterative IK needs both, of more than one frame, at every step).
        """
        if reference not in REFERENCES:
            raise ValueError(f"reference must be one of {sorted(REFERENCES)}, got '{reference}'")
        ids = [self._frame_id(frame) for frame in frames]
        pin.computeJointJacobians(self.model, self.data, self._q(q))
        pin.updateFramePlacements(self.model, self.data)
        poses = [self.data.oMf[i].homogeneous.copy() for i in ids]
        jacobians = [
            pin.getFrameJacobian(self.model, self.data, i, REFERENCES[reference]).copy()
            for i in ids
        ]
        return poses, jacobians

    def manipulability(self, q: Sequence[float], rows: Sequence[int] = (0, 1, 2)) -> float:
        """Yoshikawa's ``sqrt(det(J J^T))`` of the chosen rows of the world tool Jacobian."""
        jacobian = self.jacobian(q)[list(rows)]
        return float(math.sqrt(max(np.linalg.det(jacobian @ jacobian.T), 0.0)))

    # ------------------------------------------------------------------ dynamics
    def rnea(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> np.ndarray:
        """Joint torques ``M(q) qdd + C(q, qd) qd + g(q)`` by recursive Newton-Euler [N m]."""
        return pin.rnea(self.model, self.data, self._q(q), self._q(qd), self._q(qdd)).copy()

    def gravity_torques(self, q: Sequence[float]) -> np.ndarray:
        """Joint torques that hold the arm still at ``q`` [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()

    def mass_matrix(self, q: Sequence[float]) -> np.ndarray:
        """The joint-space inertia matrix ``M(q)`` (symmetric, by CRBA) [kg m^2]."""
        upper = pin.crba(self.model, self.data, self._q(q))
        return np.triu(upper) + np.triu(upper, 1).T

    def torques_along(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """RNEA torques at every sample of a trajectory; arrays (N, dof) in, (N, dof) out."""
        return np.vstack([self.rnea(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])

    # ------------------------------------------------------------------ inverse kinematics
    def inverse_kinematics(
        self,
        target: np.ndarray,
        q0: Sequence[float],
        *,
        position_only: bool = False,
        orientation_weight: float = 1.0,
        damping: float = 1e-4,
        max_iterations: int = 200,
        tolerance: float = 1e-8,
        max_step: float = 0.5,
    ) -> IKSolution:
        """Damped least-squares IK of the tool frame, clamped to the joint limits.

        Iterates ``dq = J^T (J J^T + damping^2 I)^{-1} e`` with the world Jacobian, where ``e``
        stacks the position error and (unless ``position_only``) ``orientation_weight`` times
        the rotation error ``log(R_target R^T)`` (world axes); each step is limited to
        ``max_step`` rad and the result clipped to the limits.

        Args:
            target: a 4x4 pose, or a 3-vector position (implies ``position_only``).
            q0: starting joint values.

        Returns:
            :class:`IKSolution`; ``success`` when the norm of the stacked error (position in m,
            unweighted orientation in rad) falls below ``tolerance`` within ``max_iterations``.
        """
        target = np.asarray(target, dtype=float)
        if target.shape == (3,):
            position_only, goal = True, np.eye(4)
            goal[:3, 3] = target
        else:
            goal = _as_transform(target, "target")
        q = np.clip(self._q(q0).copy(), self.lower, self.upper)
        rows = slice(0, 3) if position_only else slice(0, 6)
        position_error = orientation_error = math.inf
        for iteration in range(max_iterations + 1):
            pose = self.forward_kinematics(q)
            error_p = goal[:3, 3] - pose[:3, 3]
            error_r = pin.log3(goal[:3, :3] @ pose[:3, :3].T)
            position_error = float(np.linalg.norm(error_p))
            orientation_error = 0.0 if position_only else float(np.linalg.norm(error_r))
            if not (math.isfinite(position_error) and math.isfinite(orientation_error)):
                return IKSolution(
                    q, False, position_error, orientation_error, iteration, "non_finite"
                )
            if math.hypot(position_error, orientation_error) <= tolerance:
                return IKSolution(
                    q, True, position_error, orientation_error, iteration, "converged"
                )
            if iteration == max_iterations:
                break
            error = np.concatenate([error_p, orientation_weight * error_r])[rows]
            jacobian = self.jacobian(q)
            jacobian[3:] *= orientation_weight
            jacobian = jacobian[rows]
            normal = jacobian @ jacobian.T + damping**2 * np.eye(jacobian.shape[0])
            step = jacobian.T @ np.linalg.solve(normal, error)
            largest = np.max(np.abs(step))
            if largest > max_step:
                step *= max_step / largest
            q = np.clip(q + step, self.lower, self.upper)
        return IKSolution(
            q, False, position_error, orientation_error, max_iterations, "iteration_limit"
        )

    # ------------------------------------------------------------------ MuJoCo
    def mjcf(
        self,
        actuators: str = "none",
        kp: float | Sequence[float] = 100.0,
        kv: float | Sequence[float] = 0.0,
        timestep: float = 1e-3,
        damping: float | Sequence[float] = 0.0,
        armature: float | Sequence[float] = 0.0,
        link_radius: float = 0.02,
    ) -> str:
        """The MJCF text of this arm (same bodies, masses and inertias as the pinocchio model).

        Args:
            actuators: ``"none"``, ``"position"`` (``kp``/``kv`` servo per joint, control =
                joint target, force limited by ``effort_limit``) or ``"motor"`` (control =
                torque, limited by ``effort_limit``).
            kp, kv: position and velocity gains of position actuators (per joint or one).
            timestep: integration step [s] (implicit-fast integrator).
            damping, armature: joint damping [N m s/rad] and reflected rotor inertia
                [kg m^2]; zero by default so that MuJoCo's dynamics equal pinocchio's.
            link_radius: radius of the visual capsules [m].
        """
        if actuators not in ("none", "position", "motor"):
            raise ValueError(f"actuators must be 'none', 'position' or 'motor', got {actuators!r}")
        n = self.dof
        kp_, kv_ = np.broadcast_to(kp, n), np.broadcast_to(kv, n)
        damping_, armature_ = np.broadcast_to(damping, n), np.broadcast_to(armature, n)
        table = self.table
        lines = [
            f'<mujoco model="{table.name}">',
            '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
            f'  <option timestep="{timestep:.12g}" gravity="{mjcf_numbers(self.gravity)}" '
            'integrator="implicitfast"/>',
            "  <default>",
            '    <geom contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>',
            "  </default>",
            "  <worldbody>",
            '    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>',
        ]
        placement, indent = table.base, "    "
        base_top = table.base[:3, 3]
        half_height = max(base_top[2], 1e-3) / 2
        centre = mjcf_numbers([base_top[0], base_top[1], base_top[2] / 2])
        lines.append(
            f'{indent}<geom name="pedestal" type="cylinder" '
            f'size="{2 * link_radius:.6g} {half_height:.6g}" pos="{centre}"/>'
        )
        for index, joint in enumerate(table.joints):
            link = joint.link_transform()
            body = f"link{index + 1}"
            lines.append(
                f'{indent}<body name="{body}" pos="{mjcf_numbers(placement[:3, 3])}" '
                f'quat="{mjcf_numbers(mjcf_quaternion(placement[:3, :3]))}">'
            )
            inner = indent + "  "
            com = link[:3, :3] @ joint.com + link[:3, 3]
            mass = max(joint.mass, 1e-9)
            inertia = joint.inertia if joint.mass > 0 else np.eye(3) * 1e-12
            inertia = link[:3, :3] @ inertia @ link[:3, :3].T  # in the body (joint) axes
            full = mjcf_full_inertia(inertia)
            lines.append(
                f'{inner}<inertial pos="{mjcf_numbers(com)}" '
                f'mass="{mass:.12g}" fullinertia="{mjcf_numbers(full)}"/>'
            )
            lines.append(
                f'{inner}<joint name="{joint.name}" type="hinge" axis="0 0 1" '
                f'range="{joint.lower:.12g} {joint.upper:.12g}" '
                f'damping="{float(damping_[index]):.12g}" '
                f'armature="{float(armature_[index]):.12g}"/>'
            )
            end = link[:3, 3] if index + 1 < n else (link @ table.tool)[:3, 3]
            if np.linalg.norm(end) > 1e-9:
                lines.append(
                    f'{inner}<geom name="{body}_geom" type="capsule" size="{link_radius:.6g}" '
                    f'fromto="0 0 0 {mjcf_numbers(end)}"/>'
                )
            else:
                lines.append(
                    f'{inner}<geom name="{body}_geom" type="sphere" size="{link_radius:.6g}"/>'
                )
            placement, indent = link, inner
        tool = table.joints[-1].link_transform() @ table.tool
        lines.append(
            f'{indent}<site name="tool" pos="{mjcf_numbers(tool[:3, 3])}" '
            f'quat="{mjcf_numbers(mjcf_quaternion(tool[:3, :3]))}" size="{link_radius:.6g}"/>'
        )
        for level in range(n):
            lines.append("    " + "  " * (n - 1 - level) + "</body>")
        lines.append("  </worldbody>")
        if actuators != "none":
            lines.append("  <actuator>")
            for index, joint in enumerate(table.joints):
                force = (
                    f' forcelimited="true" forcerange="{-joint.effort_limit:.12g} '
                    f'{joint.effort_limit:.12g}"'
                    if math.isfinite(joint.effort_limit)
                    else ""
                )
                if actuators == "position":
                    lines.append(
                        f'    <position name="{joint.name}" joint="{joint.name}" '
                        f'kp="{float(kp_[index]):.12g}" kv="{float(kv_[index]):.12g}" '
                        f'ctrlrange="{joint.lower:.12g} {joint.upper:.12g}"{force}/>'
                    )
                else:
                    lines.append(
                        f'    <motor name="{joint.name}" joint="{joint.name}" gear="1"{force}/>'
                    )
            lines.append("  </actuator>")
        lines.append("</mujoco>")
        return "\n".join(lines) + "\n"

    def mujoco_model(self, **mjcf_options: Any):
        """A compiled ``mujoco.MjModel`` of :meth:`mjcf` (same options)."""
        import mujoco

        return mujoco.MjModel.from_xml_string(self.mjcf(**mjcf_options))

    # ------------------------------------------------------------------ CasADi
    def symbolic_forward_kinematics(self, q: ca.SX, frame: str = "tool") -> ca.SX:
        """The 4x4 pose of ``frame`` as a CasADi ``SX`` of ``q`` (see :class:`DHTable`)."""
        return self.table.symbolic_forward_kinematics(q, frame)


def rod_inertia(mass: float, length: float, radius: float, axis: int = 0) -> np.ndarray:
    """Rotational inertia of a solid cylinder about its centre, its axis along ``axis``.

    Used for documented link-inertia estimates when a manufacturer gives none.
    """
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    diagonal = np.full(3, transverse)
    diagonal[axis] = axial
    return np.diag(diagonal)
