"""Inverse dynamics of a Stewart platform with massive two-part legs, by virtual work.

For a pose, pose rate and pose acceleration, the actuator forces ``f`` solve::

    J(pose)^T f = w(pose, rate, accel)

where ``J`` is the twist Jacobian (:func:`~wellposed.models.stewart.kinematics.twist_jacobian`)
and ``w`` the generalised inertial-minus-gravity force of all moving bodies with respect to the
twist ``(v, omega)`` (Tsai 2000, principle of virtual work):

* platform: ``[F; r_c x F + I_w alpha + omega x I_w omega]`` with ``F = m (a_c - g)``;
* leg i: its cylinder and piston move with the leg axis ``s_i`` (ball joints, no spin about the
  axis), so their inertial forces reduce to one equivalent force at the platform joint,
  ``F_a = (e1/l) P F_1 + (s s^T + (l - e2)/l P) F_2 + (tau x s) / l`` with ``P = I - s s^T``,
  ``F_k = m_k (a_k - g)`` and ``tau = (I_t1 + I_t2) alpha_leg``, which enters ``w`` as
  ``[F_a; R a_i x F_a]``.

Multiplying by ``C1^T`` gives the paper's form (eq. A1),
``M_p(x) x'' + D_p(x, x') x' + G_p(x) = C1^T J^T f`` with ``M_p`` symmetric positive definite;
:meth:`~wellposed.models.stewart.model.StewartModel.paper_form` returns its three terms.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from wellposed.models.stewart.kinematics import (
    LegGeometry,
    leg_geometry,
    rotation,
    twist_from_rate,
    twist_rate_from_rate,
)
from wellposed.models.stewart.platform import StewartPlatform


@dataclass
class LegMotion:
    """Motion of one leg (base frame): extension speed and acceleration, axis derivatives, and
    the angular velocity and acceleration of the leg (perpendicular to its axis: no spin)."""

    speed: ca.SX  # dl/dt
    accel: ca.SX  # d2l/dt2
    axis_rate: ca.SX  # ds/dt
    axis_accel: ca.SX  # d2s/dt2
    angular_velocity: ca.SX  # s x ds/dt
    angular_accel: ca.SX  # s x d2s/dt2


def leg_motion(
    arm: ca.SX,
    s: ca.SX,
    length: ca.SX,
    velocity: ca.SX,
    omega: ca.SX,
    acceleration: ca.SX,
    alpha: ca.SX,
) -> LegMotion:
    """Leg motion from the platform twist and its rate (``arm = R a_i``, ``s`` the leg axis)."""
    joint_velocity = velocity + ca.cross(omega, arm)
    joint_accel = acceleration + ca.cross(alpha, arm) + ca.cross(omega, ca.cross(omega, arm))
    speed = ca.dot(s, joint_velocity)
    axis_rate = (joint_velocity - speed * s) / length
    accel = ca.dot(s, joint_accel) + ca.dot(axis_rate, joint_velocity)
    axis_accel = (joint_accel - accel * s - 2 * speed * axis_rate) / length
    return LegMotion(
        speed, accel, axis_rate, axis_accel, ca.cross(s, axis_rate), ca.cross(s, axis_accel)
    )


def generalised_force(
    platform: StewartPlatform,
    pose: ca.SX,
    rate: ca.SX,
    accel: ca.SX,
    geometry: LegGeometry | None = None,
) -> ca.SX:
    """``w`` (6,): what ``J^T f`` must equal to move the platform as asked (see module doc).

    ``geometry`` is the pose's :func:`leg_geometry` when the caller has it already: sharing it
    keeps an expression graph that also holds the Jacobian from computing it twice.
    """
    gravity = ca.DM(platform.gravity)
    velocity, omega = twist_from_rate(pose, rate)
    acceleration, alpha = twist_rate_from_rate(pose, rate, accel)
    if geometry is None:
        geometry = leg_geometry(pose, platform.base_joints, platform.platform_joints)
    R = geometry.rotation

    # platform: Newton-Euler about its centre of mass, moved to the platform origin
    com_arm = ca.mtimes(R, ca.DM(platform.platform_com))
    com_accel = acceleration + ca.cross(alpha, com_arm) + ca.cross(omega, ca.cross(omega, com_arm))
    inertia = ca.mtimes([R, ca.DM(platform.platform_inertia), R.T])
    force = platform.platform_mass * (com_accel - gravity)
    moment = (
        ca.cross(com_arm, force)
        + ca.mtimes(inertia, alpha)
        + ca.cross(omega, ca.mtimes(inertia, omega))
    )
    total_force, total_moment = force, moment

    cylinder, piston = platform.cylinder, platform.piston
    leg_inertia = cylinder.transverse_inertia + piston.transverse_inertia
    for arm, s, length in zip(geometry.arms, geometry.units, geometry.lengths, strict=True):
        leg = leg_motion(arm, s, length, velocity, omega, acceleration, alpha)
        cylinder_force = cylinder.mass * (cylinder.com_distance * leg.axis_accel - gravity)
        piston_accel = (
            leg.accel * s
            + 2 * leg.speed * leg.axis_rate
            + (length - piston.com_distance) * leg.axis_accel
        )
        piston_force = piston.mass * (piston_accel - gravity)
        # transverse projections P F = F - s (s . F)
        transverse_cylinder = cylinder_force - s * ca.dot(s, cylinder_force)
        transverse_piston = piston_force - s * ca.dot(s, piston_force)
        joint_force = (
            (cylinder.com_distance / length) * transverse_cylinder
            + s * ca.dot(s, piston_force)
            + ((length - piston.com_distance) / length) * transverse_piston
            + ca.cross(leg_inertia * leg.angular_accel, s) / length
        )
        total_force = total_force + joint_force
        total_moment = total_moment + ca.cross(arm, joint_force)
    return ca.vertcat(total_force, total_moment)


def potential_energy(platform: StewartPlatform, pose: ca.SX) -> ca.SX:
    """Gravitational potential energy (J) of platform and legs, zero at the base plane."""
    gravity = ca.DM(platform.gravity)
    R = rotation(pose[3:6])
    com = pose[0:3] + ca.mtimes(R, ca.DM(platform.platform_com))
    energy = -platform.platform_mass * ca.dot(gravity, com)
    geometry = leg_geometry(pose, platform.base_joints, platform.platform_joints)
    for b, s, length in zip(platform.base_joints, geometry.units, geometry.lengths, strict=True):
        cylinder_com = ca.DM(b) + platform.cylinder.com_distance * s
        piston_com = ca.DM(b) + (length - platform.piston.com_distance) * s
        energy -= platform.cylinder.mass * ca.dot(gravity, cylinder_com)
        energy -= platform.piston.mass * ca.dot(gravity, piston_com)
    return energy


def kinetic_energy(platform: StewartPlatform, pose: ca.SX, rate: ca.SX) -> ca.SX:
    """Kinetic energy (J) of platform and legs, from the body velocities directly.

    Independent of :func:`generalised_force` (it is built from positions and velocities only),
    so ``d/dt (T + V) = f . dl/dt`` is a check of the inverse dynamics.
    """
    velocity, omega = twist_from_rate(pose, rate)
    R = rotation(pose[3:6])
    com_arm = ca.mtimes(R, ca.DM(platform.platform_com))
    com_velocity = velocity + ca.cross(omega, com_arm)
    inertia = ca.mtimes([R, ca.DM(platform.platform_inertia), R.T])
    energy = 0.5 * platform.platform_mass * ca.sumsqr(com_velocity)
    energy += 0.5 * ca.dot(omega, ca.mtimes(inertia, omega))
    cylinder, piston = platform.cylinder, platform.piston
    geometry = leg_geometry(pose, platform.base_joints, platform.platform_joints)
    for arm, s, length in zip(geometry.arms, geometry.units, geometry.lengths, strict=True):
        joint_velocity = velocity + ca.cross(omega, arm)
        speed = ca.dot(s, joint_velocity)
        s_rate = (joint_velocity - speed * s) / length
        leg_omega = ca.cross(s, s_rate)
        cylinder_velocity = cylinder.com_distance * s_rate
        piston_velocity = speed * s + (length - piston.com_distance) * s_rate
        energy += 0.5 * cylinder.mass * ca.sumsqr(cylinder_velocity)
        energy += 0.5 * piston.mass * ca.sumsqr(piston_velocity)
        energy += (
            0.5 * (cylinder.transverse_inertia + piston.transverse_inertia) * ca.sumsqr(leg_omega)
        )
    return energy
