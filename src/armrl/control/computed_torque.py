"""Model-based peers for Sec. 5: inverse dynamics, computed torque, PID plus model feed-forward.

Inverse dynamics, eq. (13) read the other way: tau = M(theta) ddtheta + V(theta, dtheta)
+ b dtheta (two links), tau2 = M22 ddtheta2 + b2 dtheta2 (one link, link 1 fixed). The model is
an ``ArmParams`` that may differ from the plant's (e.g. the 3 kg load unknown: ``m_load=0``).

Computed torque: tau = M(theta) (ddtheta_d + kp e + kd de) + V + b dtheta, with e = theta_d -
theta [rad]; with the exact model the closed loop is e'' + kd e' + kp e = 0 (critically damped
at kd = 2 sqrt(kp)). Feed-forward: tau_ff = inverse dynamics at (theta_d, dtheta_d, ddtheta_d),
added to the PID's torque.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim.dynamics import ArmParams, bias_torques, mass_matrix, one_link_inertia


def inverse_dynamics(model: ArmParams, q: Array, dq: Array, ddq: Array) -> Array:
    """Joint torques [N·m] that give accelerations ``ddq``; one link when q has one entry."""
    q, dq, ddq = jnp.asarray(q), jnp.asarray(dq), jnp.asarray(ddq)
    if q.shape[-1] == 1:
        return one_link_inertia(model) * ddq + model.b2 * dq
    friction = jnp.stack([model.b1 * dq[..., 0], model.b2 * dq[..., 1]], axis=-1)
    inertial = jnp.einsum("...ij,...j->...i", mass_matrix(model, q), ddq)
    return inertial + bias_torques(model, q, dq) + friction


#: The parameters eq. (13) is linear in, for fixed link lengths: link-1 mass, tip mass
#: (m2 + m_load: they enter only as a sum) and the two viscous frictions.
REGRESSOR_PARAMETERS = ("m1", "m_tip", "b1", "b2")


def regressor_parameters(arm: ArmParams) -> Array:
    """The true values of ``REGRESSOR_PARAMETERS`` for ``arm`` [kg, kg, N·m·s/rad, N·m·s/rad]."""
    return jnp.asarray([arm.m1, arm.m2 + arm.m_load, arm.b1, arm.b2])


def regressor(arm: ArmParams, q: Array, dq: Array, ddq: Array) -> Array:
    """Y(q, dq, ddq), shape (..., n_joints, 4), with inverse dynamics tau = Y p and p =
    ``regressor_parameters(arm)``: eqs. (13)-(15) are linear in the point masses and frictions
    (Slotine & Li 1987). Only the lengths of ``arm`` are used."""

    def torque(p):
        model = arm._replace(m1=p[0], m2=p[1], m_load=0.0, b1=p[2], b2=p[3])
        return inverse_dynamics(model, q, dq, ddq)

    return jax.jacfwd(torque)(jnp.zeros(4, jnp.result_type(float)))


class ComputedTorque(NamedTuple):
    model: ArmParams  #: what the controller believes the arm is
    kp: float = 400.0  #: [1/s²] stiffness of the error dynamics (omega_n = 20 rad/s)
    kd: float = 40.0  #: [1/s] damping of the error dynamics (critical: 2 sqrt(kp))


def computed_torque(
    ctrl: ComputedTorque, q: Array, dq: Array, q_d: Array, dq_d: Array, ddq_d: Array
) -> Array:
    """tau = M(q) (ddq_d + kp e + kd de) + V(q, dq) + b dq [N·m] (angles in rad)."""
    command = ddq_d + ctrl.kp * (q_d - q) + ctrl.kd * (dq_d - dq)
    return inverse_dynamics(ctrl.model, q, dq, command)
