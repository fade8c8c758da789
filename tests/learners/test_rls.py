"""Recursive least squares: exact on noiseless data, tracks a change, bounded without excitation."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.learn import rls


def _feed(cfg, state, rows, theta_true):
    def body(s, y_matrix):
        return rls.update(cfg, s, y_matrix, y_matrix @ theta_true), None

    return jax.lax.scan(body, state, rows)[0]


@pytest.mark.precision
def test_rls_recovers_a_linear_model_from_noiseless_data():
    rng = np.random.default_rng(0)
    theta_true = jnp.asarray([1.5, -2.0, 0.3, 4.0])
    rows = jnp.asarray(rng.normal(size=(200, 2, 4)))  # two outputs per sample
    cfg = rls.RLSConfig(forgetting=1.0, initial_covariance=1e2)
    est = _feed(cfg, rls.init(cfg, jnp.zeros(4)), rows, theta_true)
    np.testing.assert_allclose(est.theta, theta_true, rtol=1e-4, atol=1e-4)
    # Without forgetting, P is the inverse of p0^-1 I + sum Y^T Y (the least-squares normal form).
    y = np.asarray(rows).reshape(-1, 4)
    expected = np.linalg.inv(np.eye(4) / 1e2 + y.T @ y)
    # P - K Y P cancels from 1e2 down to ~1e-3: float32 keeps about 3 digits of it.
    tol = {"rtol": 1e-8, "atol": 1e-12} if X64 else {"rtol": 2e-2, "atol": 1e-5}
    np.testing.assert_allclose(est.covariance, expected, **tol)


@pytest.mark.precision
def test_forgetting_tracks_a_parameter_change():
    rng = np.random.default_rng(1)
    cfg = rls.RLSConfig(forgetting=0.95)
    rows = jnp.asarray(rng.normal(size=(300, 1, 2)))
    est = _feed(cfg, rls.init(cfg, jnp.zeros(2)), rows, jnp.asarray([1.0, 1.0]))
    est = _feed(cfg, est, rows, jnp.asarray([3.0, -1.0]))
    np.testing.assert_allclose(est.theta, [3.0, -1.0], rtol=1e-3, atol=1e-3)


def test_no_windup_without_excitation_and_non_finite_steps_are_dropped():
    cfg = rls.RLSConfig(forgetting=0.9, initial_covariance=10.0, max_trace=100.0)
    est = _feed(cfg, rls.init(cfg, jnp.ones(3)), jnp.zeros((500, 1, 3)), jnp.zeros(3))
    assert float(jnp.trace(est.covariance)) <= 100.0
    np.testing.assert_array_equal(est.theta, jnp.ones(3))
    bad = rls.update(cfg, est, jnp.ones((1, 3)), jnp.array([jnp.nan]))
    np.testing.assert_array_equal(bad.theta, est.theta)
