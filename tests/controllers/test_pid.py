"""PID controllers: eq. 22 = positional sum form, clamps, PD closed-loop poles, anti-windup."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64
from hypothesis import given, settings
from hypothesis import strategies as st

from armrl.control import pid


@settings(max_examples=50, deadline=None)
@given(
    errors=st.lists(st.floats(-50, 50), min_size=3, max_size=40),
    kp=st.floats(0, 10),
    ki=st.floats(0, 1),
    kd=st.floats(0, 5),
)
@pytest.mark.precision
def test_incremental_equals_positional_sum_form_when_unclamped(errors, kp, ki, kd):
    """Summing eq. (22) gives U(k) = Kp e(k) + Ki' Σ_{j<=k} e(j) + Kd' (e(k) - e(k-1))."""
    params = pid.IncrementalPID(kp, ki, kd)
    state = pid.incremental_init(())
    e = np.asarray(errors)
    for k in range(e.size):
        u, state = pid.incremental_update(params, state, jnp.asarray(e[k]))
        e_prev = e[k - 1] if k else 0.0
        expected = kp * e[k] + ki * e[: k + 1].sum() + kd * (e[k] - e_prev)
        # Round-off accumulates over the increments, each bounded by (Kp + Ki' + 4 Kd') |e|.
        scale = 1.0 + (kp + ki + 4 * kd) * np.abs(e[: k + 1]).sum()
        assert float(u) == pytest.approx(expected, abs=(1e-9 if X64 else 1e-5) * scale)


def test_clamping_bounds_output_and_prevents_windup():
    params = pid.IncrementalPID(3.0, 0.005, 1.5, u_max=15.0)
    state = pid.incremental_init((2,))
    for _ in range(100):
        u, state = pid.incremental_update(params, state, jnp.array([100.0, -100.0]))
        assert np.all(np.abs(np.asarray(u)) <= 15.0)
    # The stored U(k-1) is the clamped one: one step of opposite error leaves saturation at once.
    u, _ = pid.incremental_update(params, state, jnp.array([-1.0, 1.0]))
    assert float(u[0]) < 15.0 and float(u[1]) > -15.0


@pytest.mark.precision
def test_pd_matches_eq25_and_clamps():
    params = pid.PD(jnp.array([3.0, 1.0]), jnp.array([1.5, 0.5]), u_max=jnp.array([15.0, 10.0]))
    state = pid.pd_init((2,))
    u, state = pid.pd_update(params, state, jnp.array([2.0, -4.0]))
    np.testing.assert_allclose(u, [3 * 2 + 1.5 * 2, 1 * -4 + 0.5 * -4])
    u, _ = pid.pd_update(params, state, jnp.array([10.0, -30.0]))
    np.testing.assert_allclose(u, [15.0, -10.0])


@pytest.mark.precision
def test_pd_on_double_integrator_has_closed_form_poles():
    """x'' = u by semi-implicit Euler with PD on e = -x: x(k+1) = 2x(k) - x(k-1) + T² u(k), so
    the closed loop has poles z² - (2 - T²(Kp + Kd)) z + (1 - T² Kd) = 0."""
    dt, kp, kd = 0.01, 40.0, 300.0
    poles = np.roots([1.0, -(2.0 - dt**2 * (kp + kd)), 1.0 - dt**2 * kd])
    params, state = pid.PD(kp, kd), pid.pd_init(())
    x, v, xs = 1.0, 0.0, []
    for _ in range(200):
        xs.append(x)
        u, state = pid.pd_update(params, state, jnp.asarray(-x))
        v += dt * float(u)
        x += dt * v
    # The response is a combination of the two pole modes: fit it on samples 1, 2, check it all.
    modes = np.stack([poles**k for k in range(1, 200)], axis=0)
    coef = np.linalg.solve(modes[:2], np.asarray(xs[1:3], dtype=complex))
    np.testing.assert_allclose((modes @ coef).real, xs[1:], atol=1e-9 if X64 else 1e-4)
    assert np.all(np.abs(poles) < 1.0)


def test_positional_pid_antiwindup_and_derivative_filter():
    params = pid.PositionalPID(kp=1.0, ki=10.0, kd=0.0, dt=1e-3, u_max=2.0)
    state = pid.positional_init(())
    for _ in range(5000):
        u, state = pid.positional_update(params, state, jnp.asarray(5.0))
    assert float(u) == 2.0
    assert float(state.integral) < 0.1  # froze near the saturation point instead of growing to 25
    free = params._replace(u_max=jnp.inf)
    s2 = pid.positional_init(())
    for _ in range(1000):
        _, s2 = pid.positional_update(free, s2, jnp.asarray(5.0))
    assert float(s2.integral) == pytest.approx(5.0, rel=1e-4)
    filtered = pid.PositionalPID(kp=0.0, kd=1.0, dt=1e-3, derivative_tau=0.01)
    s3 = pid.positional_init(())
    u_step, s3 = pid.positional_update(filtered, s3, jnp.asarray(1.0))
    assert float(u_step) == pytest.approx(1e3 * 1e-3 / (0.01 + 1e-3), rel=1e-5)  # not 1000


def test_vectorised_over_batches():
    params = pid.IncrementalPID(3.0, 0.005, 1.5)
    e = jnp.asarray(np.random.default_rng(0).normal(size=(5, 7, 2)))
    batched, _ = jax.vmap(lambda x: pid.incremental_update(params, pid.incremental_init((2,)), x))(
        e.reshape(35, 2)
    )
    direct, _ = pid.incremental_update(params, pid.incremental_init((5, 7, 2)), e)
    np.testing.assert_allclose(batched.reshape(5, 7, 2), direct, rtol=1e-6)
