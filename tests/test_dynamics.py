"""Eqs. (13)-(16) against an independent sympy Lagrangian derivation, and physical invariants."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import RTOL, X64, random_states
from hypothesis import given, settings
from hypothesis import strategies as st
from lagrangian import evaluate

from armrl.errors import ConfigError
from armrl.sim import dynamics as dyn
from armrl.sim.integrators import integrate
from armrl.sim.trig import SINCOS

ARM = dyn.ArmParams()
N_STATES = 200


def _close(actual, expected, rtol=RTOL):
    """Relative agreement, scaled by the magnitude of the expected array (entries can be ~0)."""
    actual, expected = np.asarray(actual, np.float64), np.asarray(expected, np.float64)
    scale = max(np.max(np.abs(expected)), 1e-300)
    np.testing.assert_array_less(np.max(np.abs(actual - expected)) / scale, rtol)


@pytest.fixture
def states(rng):
    return random_states(rng, N_STATES)


def test_mass_matrix_matches_lagrangian(states):
    q, dq, _ = states
    got = dyn.mass_matrix(ARM, q)
    for i in range(N_STATES):
        _close(got[i], evaluate("mass", q[i], dq[i]))


def test_bias_torques_match_christoffel_terms(states):
    q, dq, _ = states
    got = dyn.bias_torques(ARM, q, dq)
    for i in range(N_STATES):
        _close(got[i], evaluate("bias", q[i], dq[i]).ravel())


@pytest.mark.parametrize("trig", sorted(SINCOS))
def test_forward_dynamics_matches_lagrangian(states, trig):
    q, dq, tau = states
    got = dyn.forward_dynamics(ARM, q, dq, tau, SINCOS[trig])
    for i in range(N_STATES):
        mass = evaluate("mass", q[i], dq[i])
        bias = evaluate("bias", q[i], dq[i]).ravel()
        _close(got[i], np.linalg.solve(mass, tau[i] - bias), rtol=10 * RTOL)


def test_kinematics_match_lagrangian(states):
    q, dq, _ = states
    tip, jac = dyn.tip_position(ARM, q), dyn.jacobian(ARM, q)
    jac_dot = dyn.jacobian_dot(ARM, q, dq)
    for i in range(N_STATES):
        _close(tip[i], evaluate("tip", q[i], dq[i]).ravel())
        _close(jac[i], evaluate("jacobian", q[i], dq[i]))
        _close(jac_dot[i], evaluate("jacobian_dot", q[i], dq[i]))


def test_kinetic_energy_matches_lagrangian(states):
    q, dq, _ = states
    got = dyn.kinetic_energy(ARM, q, dq)
    for i in range(N_STATES):
        _close(got[i], evaluate("kinetic", q[i], dq[i]))


def test_payload_is_a_tip_point_mass(states):
    q, dq, tau = states
    loaded = ARM._replace(m_load=2.5)
    heavier_tip = ARM._replace(m2=ARM.m2 + 2.5)
    _close(dyn.forward_dynamics(loaded, q, dq, tau), dyn.forward_dynamics(heavier_tip, q, dq, tau))


def test_viscous_friction_enters_as_minus_b_dq(states):
    q, dq, tau = states
    arm = ARM._replace(b1=2.0, b2=0.5)
    expected = dyn.forward_dynamics(ARM, q, dq, tau - np.array([2.0, 0.5]) * dq)
    _close(dyn.forward_dynamics(arm, q, dq, tau), expected)


@settings(max_examples=200, deadline=None)
@given(
    q2=st.floats(-10.0, 10.0),
    l1=st.floats(0.05, 2.0),
    l2=st.floats(0.05, 2.0),
    m1=st.floats(0.1, 50.0),
    m2=st.floats(0.1, 50.0),
)
def test_mass_matrix_symmetric_positive_definite(q2, l1, l2, m1, m2):
    arm = dyn.ArmParams(l1=l1, l2=l2, m1=m1, m2=m2)
    mass = np.asarray(dyn.mass_matrix(arm, jnp.array([0.3, q2])), np.float64)
    assert mass[0, 1] == mass[1, 0]
    # Closed form: det M = l1² l2² m2 (m1 + m2 sin² q2) > 0 for a point-mass arm.
    det = l1**2 * l2**2 * m2 * (m1 + m2 * np.sin(q2) ** 2)
    # Forming det by subtraction loses digits relative to M11·M22, so compare on that scale.
    scale = mass[0, 0] * mass[1, 1]
    assert abs(np.linalg.det(mass) - det) <= (1e-12 if X64 else 1e-5) * scale
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def _christoffel_matrix(arm, q, dq):
    """C(q, dq) from the Christoffel symbols of *our* M, by autodiff: C_ij = Σ_k c_ijk dq_k."""
    dm = jax.jacfwd(lambda qq: dyn.mass_matrix(arm, qq))(q)  # dm[i, j, k] = dM_ij/dq_k
    c = 0.5 * (dm + jnp.swapaxes(dm, 1, 2) - jnp.transpose(dm, (2, 0, 1)))
    return jnp.einsum("ijk,k->ij", c, dq)


def test_bias_is_christoffel_of_mass_and_mdot_minus_2c_is_skew(states):
    q, dq, _ = states
    for i in range(20):
        qi, dqi = jnp.asarray(q[i]), jnp.asarray(dq[i])
        c = _christoffel_matrix(ARM, qi, dqi)
        _close(c @ dqi, dyn.bias_torques(ARM, qi, dqi))
        m_dot = jax.jvp(lambda qq: dyn.mass_matrix(ARM, qq), (qi,), (dqi,))[1]
        n = np.asarray(m_dot - 2.0 * c, np.float64)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-12 if X64 else 1e-4)


def test_jacobians_against_finite_differences(states):
    q, dq, _ = states
    h = 1e-6 if X64 else 1e-2
    for i in range(20):
        qi, dqi = q[i], dq[i]
        fd = np.stack(
            [
                (dyn.tip_position(ARM, qi + h * e) - dyn.tip_position(ARM, qi - h * e)) / (2 * h)
                for e in np.eye(2)
            ],
            axis=-1,
        )
        np.testing.assert_allclose(dyn.jacobian(ARM, qi), fd, atol=1e-8 if X64 else 2e-3)
        fd_dot = (dyn.jacobian(ARM, qi + h * dqi) - dyn.jacobian(ARM, qi - h * dqi)) / (2 * h)
        np.testing.assert_allclose(
            dyn.jacobian_dot(ARM, qi, dqi), fd_dot, atol=1e-7 if X64 else 2e-2
        )


def test_cartesian_form_agrees_with_joint_space(states):
    q, dq, tau = states
    q = q.copy()
    q[:, 1] = np.where(np.abs(np.sin(q[:, 1])) < 0.2, 1.0, q[:, 1])  # away from theta2 = 0, pi
    mx, vx = dyn.cartesian_dynamics(ARM, q, dq)
    ddq = dyn.forward_dynamics(ARM, q, dq, tau)
    jac, jac_dot = dyn.jacobian(ARM, q), dyn.jacobian_dot(ARM, q, dq)
    ddx = np.einsum("nij,nj->ni", jac, ddq) + np.einsum("nij,nj->ni", jac_dot, dq)
    force = np.linalg.solve(np.swapaxes(jac, 1, 2), tau[..., None])[..., 0]  # f = J^-T tau
    _close(np.einsum("nij,nj->ni", mx, ddx) + vx, force, rtol=1e3 * RTOL)
    np.testing.assert_allclose(mx, np.swapaxes(mx, 1, 2), rtol=1e-5, atol=1e-9)


def test_energy_conserved_rk4_without_friction_or_torque():
    """RK4, 1 ms, 10 s, free motion: relative kinetic-energy drift below 1e-6 (float64)."""
    q0, dq0 = jnp.array([0.3, 1.1]), jnp.array([1.5, -2.0])

    def body(state, _):
        q, dq = integrate(
            lambda q, dq: dyn.forward_dynamics(ARM, q, dq, jnp.zeros(2)), *state, 1e-3, 1, "rk4"
        )
        return (q, dq), dyn.kinetic_energy(ARM, q, dq)

    _, energy = jax.lax.scan(body, (q0, dq0), None, length=10_000)
    e0 = dyn.kinetic_energy(ARM, q0, dq0)
    drift = float(jnp.max(jnp.abs(energy - e0)) / e0)
    assert drift < (1e-6 if X64 else 1e-4)


def test_friction_dissipates_energy():
    arm = ARM._replace(b1=2.0, b2=2.0)
    q, dq = jnp.array([0.3, 1.1]), jnp.array([1.5, -2.0])
    energy = [float(dyn.kinetic_energy(arm, q, dq))]
    for _ in range(50):
        q, dq = integrate(
            lambda q, dq: dyn.forward_dynamics(arm, q, dq, jnp.zeros(2)), q, dq, 1e-2, 4, "rk4"
        )
        energy.append(float(dyn.kinetic_energy(arm, q, dq)))
    assert np.all(np.diff(energy) < 0)


@pytest.mark.parametrize(
    "fn, args",
    [
        (dyn.mass_matrix, ("q",)),
        (dyn.bias_torques, ("q", "dq")),
        (dyn.forward_dynamics, ("q", "dq", "tau")),
        (dyn.tip_position, ("q",)),
        (dyn.jacobian, ("q",)),
        (dyn.jacobian_dot, ("q", "dq")),
        (dyn.cartesian_dynamics, ("q", "dq")),
    ],
)
def test_batch_vmap_jit_equal_single_calls(states, fn, args):
    q, dq, tau = states
    named = {"q": jnp.asarray(q[:8]), "dq": jnp.asarray(dq[:8]), "tau": jnp.asarray(tau[:8])}
    inputs = [named[a] for a in args]
    batched = fn(ARM, *inputs)
    vmapped = jax.vmap(lambda *xs: fn(ARM, *xs))(*inputs)
    jitted = jax.jit(fn)(ARM, *inputs)
    nested = fn(ARM, *[x.reshape(2, 4, 2) for x in inputs])
    for i in range(8):
        single = fn(ARM, *[x[i] for x in inputs])
        for out in (batched, vmapped, jitted):
            jax.tree.map(
                lambda a, b, i=i: np.testing.assert_allclose(a[i], b, rtol=1e-6, atol=1e-6),
                out,
                single,
            )
    jax.tree.map(
        lambda a, b: np.testing.assert_allclose(a.reshape(b.shape), b, rtol=1e-6),
        nested,
        batched,
    )


def test_vmap_over_arm_parameters(states):
    q, dq, tau = states
    masses = jnp.array([1.0, 3.0, 5.0])
    arms = jax.tree.map(lambda x: jnp.full(3, x), ARM)._replace(m2=masses)
    out = jax.vmap(lambda arm: dyn.forward_dynamics(arm, q[0], dq[0], tau[0]))(arms)
    for i, m in enumerate(masses):
        expected = dyn.forward_dynamics(ARM._replace(m2=float(m)), q[0], dq[0], tau[0])
        np.testing.assert_allclose(out[i], expected, rtol=1e-6)


def test_grad_through_forward_dynamics_matches_finite_difference():
    q, dq, tau = jnp.array([0.2, 0.9]), jnp.array([0.5, -1.0]), jnp.array([1.0, 0.3])

    def acc(m2):
        return dyn.forward_dynamics(ARM._replace(m2=m2), q, dq, tau)[1]

    h = 1e-6 if X64 else 1e-2
    fd = (acc(3.0 + h) - acc(3.0 - h)) / (2 * h)
    np.testing.assert_allclose(jax.grad(acc)(3.0), fd, rtol=1e-6 if X64 else 1e-2)


def test_torque_clipping():
    arm = ARM._replace(tau_max1=150.0, tau_max2=30.0)
    np.testing.assert_allclose(
        dyn.clip_torque(arm, jnp.array([[200.0, -40.0], [10.0, 5.0]])),
        [[150.0, -30.0], [10.0, 5.0]],
    )


def test_one_link_inertia_matches_spec():
    """docs/paper-readings.md, "Experiment 1": the 3 kg tip load doubles link 2's inertia,
    0.27 -> 0.54 kg·m²."""
    assert dyn.one_link_inertia(ARM) == pytest.approx(0.27)
    assert dyn.one_link_inertia(ARM._replace(m_load=3.0)) == pytest.approx(0.54)
    assert float(dyn.one_link_forward_dynamics(ARM, 0.0, 0.0, 0.54)) == pytest.approx(2.0, rel=1e-6)


def test_one_link_is_two_link_with_joint_one_at_rest():
    """With dtheta1 = 0, joint 2's row of eq. (13) reduces to M22 ddtheta2 = tau2 (M12 ddθ1 = 0)."""
    m22 = float(dyn.mass_matrix(ARM, jnp.array([0.0, 0.7]))[1, 1])
    assert float(dyn.one_link_inertia(ARM)) == pytest.approx(m22, rel=1e-6)


@pytest.mark.parametrize(
    "field, value",
    [("m1", -1.0), ("l2", 0.0), ("m_load", -0.5), ("b1", float("nan")), ("m2", float("inf"))],
)
def test_validate_arm_names_the_bad_field(field, value):
    with pytest.raises(ConfigError, match=f"arm.{field}"):
        dyn.validate_arm(ARM._replace(**{field: value}))
