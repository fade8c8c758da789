"""ILC: the convergence rate of theory on a linear plant, the filter, the lead."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from armrl.learn import ilc


def test_p_type_ilc_converges_at_one_minus_g_kp_on_a_static_plant():
    """e = r - g u, u_{j+1} = u_j + kp e_j: e_{j+1} = (1 - g kp) e_j exactly."""
    g, kp = 2.0, 0.3
    params = ilc.ILCParams(kp=kp, kd=0.0, lead=0, q_filter=0.0)
    r = jnp.sin(jnp.linspace(0, 3, 50))[:, None]
    u = jnp.zeros_like(r)
    errors = []
    for _ in range(6):
        e = r - g * u
        errors.append(float(jnp.linalg.norm(e)))
        u = ilc.update(params, u, e)
    np.testing.assert_allclose(
        np.array(errors[1:]) / np.array(errors[:-1]), abs(1 - g * kp), rtol=1e-5
    )


def test_lifted_first_order_plant_converges_at_the_markov_parameter_rate():
    """y(k+1) = a y(k) + b u(k): with lead 1 the lifted map from u(0..n-2) to e(1..n-1) is lower
    triangular with diagonal 1 - b kp, so the error dies out when |1 - b kp| < 1 (Arimoto)."""
    a, b, kp, n = 0.5, 0.8, 0.5, 30
    lifted = np.array([[b * a ** (i - j) if i >= j else 0.0 for j in range(n)] for i in range(n)])
    r = np.concatenate([[0.0], np.linspace(0, 1, n)[1:]])[:, None]  # r(0) = y(0) = 0
    params = ilc.ILCParams(kp=kp, kd=0.0, lead=1, q_filter=0.0)
    u = jnp.zeros((n, 1))
    norms = []
    for _ in range(60):
        y = np.concatenate([np.zeros((1, 1)), lifted @ np.asarray(u)])[:n]  # y(0..n-1)
        e = r - y
        norms.append(np.abs(e[1:]).max())
        u = ilc.update(params, u, jnp.asarray(e))
    assert norms[-1] < 1e-4 * norms[0]
    assert abs(1 - b * kp) < 1


def test_zero_phase_filter_has_no_lag_and_keeps_constants():
    t = jnp.linspace(0, 1, 400)
    x = jnp.sin(2 * jnp.pi * 2 * t)[:, None]
    y = ilc.zero_phase_lowpass(x, 0.9)
    # No phase lag: the filtered peak stays where the input's is.
    assert abs(int(jnp.argmax(y[:200])) - int(jnp.argmax(x[:200]))) <= 1
    np.testing.assert_allclose(ilc.zero_phase_lowpass(jnp.ones((50, 2)), 0.9), 1.0, rtol=1e-6)


def test_shifted_reads_ahead_and_holds_the_end():
    e = jnp.arange(5.0)[:, None]
    np.testing.assert_array_equal(ilc.shifted(e, 2)[:, 0], [2, 3, 4, 4, 4])
