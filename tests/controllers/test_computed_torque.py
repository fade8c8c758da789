"""Inverse dynamics is the forward dynamics read backwards; computed torque tracks."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from conftest import RTOL

from armrl.control.computed_torque import ComputedTorque, computed_torque, inverse_dynamics
from armrl.sim.dynamics import ArmParams, forward_dynamics, one_link_forward_dynamics


def test_inverse_then_forward_dynamics_is_the_identity(rng):
    arm = ArmParams(m_load=3.0, b1=2.0, b2=2.0)
    q, dq, ddq = (rng.uniform(-2, 2, (50, 2)) for _ in range(3))
    tau = inverse_dynamics(arm, q, dq, ddq)
    np.testing.assert_allclose(forward_dynamics(arm, q, dq, tau), ddq, rtol=RTOL, atol=1e-4)


def test_one_link_inverse_dynamics(rng):
    arm = ArmParams(m_load=3.0, b2=2.0)
    q, dq, ddq = (rng.uniform(-2, 2, (20, 1)) for _ in range(3))
    tau = inverse_dynamics(arm, q, dq, ddq)
    np.testing.assert_allclose(
        one_link_forward_dynamics(arm, q, dq, tau), ddq, rtol=RTOL, atol=1e-5
    )


def test_computed_torque_with_the_exact_model_gives_the_designed_error_dynamics():
    """ddq = ddq_d + kp e + kd de exactly, so e'' + kd e' + kp e = 0."""
    arm = ArmParams(b1=2.0, b2=2.0)
    ct = ComputedTorque(arm, kp=400.0, kd=40.0)
    q, dq = jnp.array([0.3, -0.5]), jnp.array([0.1, 0.2])
    q_d, dq_d, ddq_d = jnp.array([0.4, -0.4]), jnp.zeros(2), jnp.array([1.0, -1.0])
    tau = computed_torque(ct, q, dq, q_d, dq_d, ddq_d)
    expected = ddq_d + 400.0 * (q_d - q) + 40.0 * (dq_d - dq)
    np.testing.assert_allclose(forward_dynamics(arm, q, dq, tau), expected, rtol=RTOL)


def test_regressor_times_the_true_parameters_is_the_inverse_dynamics(rng):
    """Eqs. (13)-(15) are linear in (m1, m2 + m_load, b1, b2): tau = Y p, two links and one."""
    from armrl.control.computed_torque import regressor, regressor_parameters

    for n in (2, 1):
        arm = ArmParams(m1=rng.uniform(1, 20), m2=2.5, m_load=rng.uniform(0, 5), b1=1.5, b2=0.7)
        q, dq, ddq = (rng.uniform(-2, 2, (30, n)) for _ in range(3))
        y = regressor(ArmParams(), q, dq, ddq)  # only the lengths are used
        assert y.shape == (30, n, 4)
        tau = jnp.einsum("...jp,p->...j", y, regressor_parameters(arm))
        np.testing.assert_allclose(tau, inverse_dynamics(arm, q, dq, ddq), rtol=RTOL, atol=1e-4)
