"""Rigid-body dynamics of the paper's planar two-link (SCARA) arm, eqs. (13)-(16).

The model is two point masses at the link ends in the horizontal plane (no gravity):
``m1`` at the elbow, ``m2 + m_load`` at the tip. Eqs. (14)-(15) are exactly the Lagrangian of that
model. ``theta1`` is measured from the x axis, ``theta2`` relative to link 1, both positive
counter-clockwise; torques likewise.

Every function takes ``q`` and ``dq`` with shape ``(..., 2)`` (any leading batch dimensions), is
pure, and works under ``jit``, ``vmap`` and ``grad``. Parameters are a NamedTuple, so a batch of
arms is just an ``ArmParams`` whose fields are arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.sim.trig import SinCos, xla_sincos

#: A tip force field: (x, y) [m] -> (fx, fy) [N].
TipForce = Callable[[Array, Array], tuple[Array, Array]]


class ArmParams(NamedTuple):
    """Physical parameters of the two-link arm. Paper values (Sec. 4) as defaults; SI units."""

    l1: float = 0.4  #: [m] length of link 1
    l2: float = 0.3  #: [m] length of link 2
    m1: float = 15.0  #: [kg] point mass at the end of link 1 (the elbow)
    m2: float = 3.0  #: [kg] point mass at the end of link 2 (the tip)
    m_load: float = 0.0  #: [kg] payload, a point mass at the tip of link 2
    b1: float = 0.0  #: [N·m·s/rad] viscous friction of joint 1
    b2: float = 0.0  #: [N·m·s/rad] viscous friction of joint 2
    tau_max1: float = math.inf  #: [N·m] torque limit of motor 1 (symmetric)
    tau_max2: float = math.inf  #: [N·m] torque limit of motor 2 (symmetric)


def _mass_entries(params: ArmParams, c2: Array) -> tuple[Array, Array, Array]:
    """Eq. (14): the entries (M11, M12, M22) of the symmetric inertia matrix, from
    c2 = cos(theta2)."""
    m_tip = params.m2 + params.m_load
    a = m_tip * params.l2**2
    b = params.l1 * params.l2 * m_tip * c2
    m11 = a + 2.0 * b + params.l1**2 * (params.m1 + m_tip)
    m12 = a + b
    m22 = jnp.broadcast_to(a, jnp.shape(c2)).astype(c2.dtype)
    return m11, m12, m22


def _bias_entries(params: ArmParams, s2: Array, dq: Array) -> tuple[Array, Array]:
    """Eq. (15): centrifugal and Coriolis torques (V1, V2), from s2 = sin(theta2)."""
    h = (params.m2 + params.m_load) * params.l1 * params.l2 * s2
    dq1, dq2 = dq[..., 0], dq[..., 1]
    return -h * dq2 * dq2 - 2.0 * h * dq1 * dq2, h * dq1 * dq1


def _pair(a: Array, b: Array) -> Array:
    return jnp.stack([a, b], axis=-1)


def _matrix(a11: Array, a12: Array, a21: Array, a22: Array) -> Array:
    return jnp.stack([_pair(a11, a12), _pair(a21, a22)], axis=-2)


def mass_matrix(params: ArmParams, q: Array) -> Array:
    """Eq. (14): inertia matrix M(theta), shape ``(..., 2, 2)`` [kg·m²]."""
    m11, m12, m22 = _mass_entries(params, jnp.cos(jnp.asarray(q)[..., 1]))
    return _matrix(m11, m12, m12, m22)


def bias_torques(params: ArmParams, q: Array, dq: Array) -> Array:
    """Eq. (15): the nonlinear term V(theta, dtheta) of eq. (13), shape ``(..., 2)`` [N·m]."""
    return _pair(*_bias_entries(params, jnp.sin(jnp.asarray(q)[..., 1]), jnp.asarray(dq)))


def friction_torques(params: ArmParams, dq: Array) -> Array:
    """Viscous joint friction b * dtheta [N·m] (not in the paper's eq. 13; docs/paper-readings.md,
    "Section 5 plant")."""
    dq = jnp.asarray(dq)
    return _pair(params.b1 * dq[..., 0], params.b2 * dq[..., 1])


def clip_torque(params: ArmParams, tau: Array) -> Array:
    """Saturate motor torques at the limits ``±tau_max`` [N·m]."""
    tau = jnp.asarray(tau)
    return _pair(
        jnp.clip(tau[..., 0], -params.tau_max1, params.tau_max1),
        jnp.clip(tau[..., 1], -params.tau_max2, params.tau_max2),
    )


def _solve(m11: Array, m12: Array, m22: Array, r1: Array, r2: Array) -> Array:
    """Closed-form 2x2 symmetric solve M x = r: one fused expression, no batched LAPACK call."""
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    return _pair((m22 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det)


def forward_dynamics(
    params: ArmParams, q: Array, dq: Array, tau: Array, sincos: SinCos = xla_sincos
) -> Array:
    """Eq. (13) solved for the joint accelerations: ddtheta = M⁻¹ (tau - V - b dtheta).

    ``tau`` is the total joint torque (motors, contact J^T F, disturbances). ``sincos``
    evaluates the trigonometry (``armrl.sim.trig``: XLA's, or polynomials that vectorise).
    """
    q, dq, tau = jnp.asarray(q), jnp.asarray(dq), jnp.asarray(tau)
    s2, c2 = sincos(q[..., 1])
    m11, m12, m22 = _mass_entries(params, c2)
    v1, v2 = _bias_entries(params, s2, dq)
    r1 = tau[..., 0] - v1 - params.b1 * dq[..., 0]
    r2 = tau[..., 1] - v2 - params.b2 * dq[..., 1]
    return _solve(m11, m12, m22, r1, r2)


def forward_dynamics_with_tip_force(
    params: ArmParams,
    q: Array,
    dq: Array,
    tau: Array,
    tip_force: TipForce,
    sincos: SinCos = xla_sincos,
) -> Array:
    """Eq. (13) with an external force at the tip: ddtheta = M⁻¹ (tau + J^T f - V - b dtheta).

    ``tip_force(tip_xy) -> (fx, fy)`` is evaluated at the tip position. The same physics as
    ``forward_dynamics(params, q, dq, tau + jacobian(params, q).T @ f)``, but sharing one set of
    trigonometric evaluations between M, V, the kinematics and J: the simulator's hot path.
    ``sincos`` as in ``forward_dynamics``.
    """
    q, dq, tau = jnp.asarray(q), jnp.asarray(dq), jnp.asarray(tau)
    t = _trig(q, sincos)
    fx, fy = tip_force(*_tip_from(params, t))
    j11, j12, j21, j22 = _jacobian_from(params, t)
    h = params.l1 * params.l2 * (params.m2 + params.m_load) * t.s2
    dq1, dq2 = dq[..., 0], dq[..., 1]
    r1 = tau[..., 0] + j11 * fx + j21 * fy + h * dq2 * (dq2 + 2.0 * dq1) - params.b1 * dq1
    r2 = tau[..., 1] + j12 * fx + j22 * fy - h * dq1 * dq1 - params.b2 * dq2
    return _solve(*_mass_entries(params, t.c2), r1, r2)


def kinetic_energy(params: ArmParams, q: Array, dq: Array) -> Array:
    """Kinetic energy ½ dthetaᵀ M dtheta [J] (the arm's only energy: planar, no gravity)."""
    dq = jnp.asarray(dq)
    m11, m12, m22 = _mass_entries(params, jnp.cos(jnp.asarray(q)[..., 1]))
    dq1, dq2 = dq[..., 0], dq[..., 1]
    return 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)


class _Trig(NamedTuple):
    """cos/sin of theta1, theta2 and theta1 + theta2 (the last by angle addition: 4 trig calls)."""

    c1: Array
    s1: Array
    c2: Array
    s2: Array
    c12: Array
    s12: Array


def _trig(q: Array, sincos: SinCos = xla_sincos) -> _Trig:
    q = jnp.asarray(q)
    (s1, c1), (s2, c2) = sincos(q[..., 0]), sincos(q[..., 1])
    return _Trig(c1, s1, c2, s2, c1 * c2 - s1 * s2, s1 * c2 + c1 * s2)


def _tip_from(params: ArmParams, t: _Trig) -> tuple[Array, Array]:
    return params.l1 * t.c1 + params.l2 * t.c12, params.l1 * t.s1 + params.l2 * t.s12


def _jacobian_from(params: ArmParams, t: _Trig) -> tuple[Array, Array, Array, Array]:
    j12, j22 = -params.l2 * t.s12, params.l2 * t.c12
    return -params.l1 * t.s1 + j12, j12, params.l1 * t.c1 + j22, j22


def tip_position(params: ArmParams, q: Array) -> Array:
    """Forward kinematics: tip (end of link 2) position [m], shape ``(..., 2)``."""
    return _pair(*_tip_from(params, _trig(q)))


def jacobian(params: ArmParams, q: Array) -> Array:
    """Tip Jacobian J(theta) = d(tip)/d(theta) [m/rad], shape ``(..., 2, 2)``."""
    return _matrix(*_jacobian_from(params, _trig(q)))


def jacobian_dot(params: ArmParams, q: Array, dq: Array) -> Array:
    """Time derivative dJ/dt of the tip Jacobian, shape ``(..., 2, 2)``."""
    t, dq = _trig(q), jnp.asarray(dq)
    w1, w12 = dq[..., 0], dq[..., 0] + dq[..., 1]
    return _matrix(
        -params.l1 * t.c1 * w1 - params.l2 * t.c12 * w12,
        -params.l2 * t.c12 * w12,
        -params.l1 * t.s1 * w1 - params.l2 * t.s12 * w12,
        -params.l2 * t.s12 * w12,
    )


def tip_velocity(params: ArmParams, q: Array, dq: Array) -> Array:
    """Tip velocity J(theta) dtheta [m/s], shape ``(..., 2)``."""
    return jnp.einsum("...ij,...j->...i", jacobian(params, q), jnp.asarray(dq))


def cartesian_dynamics(params: ArmParams, q: Array, dq: Array) -> tuple[Array, Array]:
    """Eq. (16): the Cartesian form f = Mx(theta) ddx + Vx(theta, dtheta).

    Mx = J⁻ᵀ M J⁻¹ and Vx = J⁻ᵀ (V - M J⁻¹ dJ/dt dtheta). Singular at theta2 = 0 (outstretched
    arm), which is why the simulator integrates the joint-space form (docs/paper-readings.md,
    "Simulation").
    """
    m = mass_matrix(params, q)
    j_inv = jnp.linalg.inv(jacobian(params, q))
    j_inv_t = jnp.swapaxes(j_inv, -1, -2)
    mx = j_inv_t @ m @ j_inv
    jdot_dq = jnp.einsum("...ij,...j->...i", jacobian_dot(params, q, dq), jnp.asarray(dq))
    inner = bias_torques(params, q, dq) - jnp.einsum("...ij,...j->...i", m @ j_inv, jdot_dq)
    vx = jnp.einsum("...ij,...j->...i", j_inv_t, inner)
    return mx, vx


def one_link_inertia(params: ArmParams) -> float | Array:
    """Inertia of link 2 about joint 2 with link 1 held fixed: (m2 + m_load) l2² [kg·m²]."""
    return (params.m2 + params.m_load) * params.l2**2


def one_link_forward_dynamics(params: ArmParams, q2: Array, dq2: Array, tau2: Array) -> Array:
    """Link 1 held fixed (paper Sec. 5.1): ddtheta2 = (tau2 - b2 dtheta2) / M22.

    Eq. (13) with dtheta1 = ddtheta1 = 0: the coupling term V2 = h dtheta1² vanishes.
    """
    del q2  # the one-link inertia does not depend on the angle
    return (jnp.asarray(tau2) - params.b2 * jnp.asarray(dq2)) / one_link_inertia(params)


_ARM_RULES = {
    "l1": "positive",
    "l2": "positive",
    "m1": "positive",
    "m2": "positive",
    "m_load": "nonnegative",
    "b1": "nonnegative",
    "b2": "nonnegative",
    "tau_max1": "nonnegative_or_inf",
    "tau_max2": "nonnegative_or_inf",
}


def validate_arm(params: ArmParams, prefix: str = "arm") -> ArmParams:
    """Check concrete (non-traced) parameters; raise ``ConfigError`` naming the bad field."""
    from armrl.errors import check_fields

    check_fields(prefix, params._asdict(), _ARM_RULES)
    return params
