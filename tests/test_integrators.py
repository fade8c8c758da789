"""Integrators: convergence order on a harmonic oscillator (closed form), sub-steps, errors."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.sim.integrators import integrate, rk4, semi_implicit_euler

OMEGA = 6.0  # [rad/s] about the contact mode of k = 100 N/m on the paper arm


def _oscillator(q, dq):
    return -(OMEGA**2) * q


def _final_error(method, dt, t_end=1.0):
    q, dq = jnp.array([1.0]), jnp.array([0.0])
    for _ in range(round(t_end / dt)):
        q, dq = method(_oscillator, q, dq, dt)
    return abs(float(q[0]) - np.cos(OMEGA * t_end))


@pytest.mark.skipif(not X64, reason="order estimates need float64 round-off")
@pytest.mark.parametrize("method, order", [(semi_implicit_euler, 1), (rk4, 4)])
def test_convergence_order(method, order):
    coarse, fine = _final_error(method, 0.02), _final_error(method, 0.01)
    assert np.log2(coarse / fine) == pytest.approx(order, abs=0.3)


def test_rk4_accurate_at_one_millisecond():
    assert _final_error(rk4, 1e-3) < (1e-10 if X64 else 1e-5)


def test_substeps_equal_repeated_steps():
    q, dq = jnp.array([1.0]), jnp.array([0.5])
    for method in ("semi_implicit_euler", "rk4"):
        many = integrate(_oscillator, q, dq, 0.01, substeps=4, method=method)
        fn = {"semi_implicit_euler": semi_implicit_euler, "rk4": rk4}[method]
        qq, vv = q, dq
        for _ in range(4):
            qq, vv = fn(_oscillator, qq, vv, 0.0025)
        np.testing.assert_allclose(many[0], qq, rtol=1e-6)
        np.testing.assert_allclose(many[1], vv, rtol=1e-6)


def test_many_substeps_use_a_loop_with_the_same_result():
    q, dq = jnp.array([1.0]), jnp.array([0.0])
    looped = integrate(_oscillator, q, dq, 0.02, substeps=20, method="rk4")
    unrolled = (q, dq)
    for _ in range(20):
        unrolled = rk4(_oscillator, *unrolled, 0.001)
    np.testing.assert_allclose(looped[0], unrolled[0], rtol=1e-6)


def test_bad_arguments():
    q, dq = jnp.zeros(1), jnp.zeros(1)
    with pytest.raises(ValueError, match="integrator"):
        integrate(_oscillator, q, dq, 0.001, method="leapfrog")
    with pytest.raises(ValueError, match="substeps"):
        integrate(_oscillator, q, dq, 0.001, substeps=0)
