"""armrl.sim.trig: the polynomial sin/cos against NumPy's (libm, evaluated in float64)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.sim.trig import SINCOS, sincos, xla_sincos

DTYPE = np.float64 if X64 else np.float32
#: Cephes' sin/cos are within about one unit in the last place; allow two (|sin| <= 1).
TOL = 2 * np.finfo(DTYPE).eps


@pytest.mark.parametrize("limit", [np.pi, 100.0, 1e4])
def test_sincos_matches_libm_to_two_ulp(rng, limit):
    x = rng.uniform(-limit, limit, 100_000).astype(DTYPE)
    s, c = jax.jit(sincos)(jnp.asarray(x))
    assert s.dtype == c.dtype == DTYPE
    wide = x.astype(np.float64)
    assert np.max(np.abs(np.asarray(s, np.float64) - np.sin(wide))) <= TOL
    assert np.max(np.abs(np.asarray(c, np.float64) - np.cos(wide))) <= TOL


def test_sincos_at_quadrant_edges_zero_and_non_finite():
    """Multiples of pi/4 straddle the reduction's quadrant boundaries."""
    x = (np.arange(-40, 41) * np.pi / 4).astype(DTYPE)
    x = np.concatenate([x, np.nextafter(x, np.inf), np.nextafter(x, -np.inf)])
    s, c = sincos(jnp.asarray(x))
    wide = x.astype(np.float64)
    np.testing.assert_allclose(np.asarray(s, np.float64), np.sin(wide), rtol=0, atol=TOL)
    np.testing.assert_allclose(np.asarray(c, np.float64), np.cos(wide), rtol=0, atol=TOL)
    s0, c0 = sincos(jnp.asarray(0.0, DTYPE))
    assert float(s0) == 0.0 and float(c0) == 1.0
    s_bad, c_bad = sincos(jnp.asarray([np.inf, -np.inf, np.nan], DTYPE))
    assert np.all(np.isnan(s_bad)) and np.all(np.isnan(c_bad))


def test_derivative_is_cos_and_minus_sin(rng):
    x = jnp.asarray(rng.uniform(-10.0, 10.0, 64).astype(DTYPE))
    ds = jax.vmap(jax.grad(lambda v: sincos(v)[0]))(x)
    dc = jax.vmap(jax.grad(lambda v: sincos(v)[1]))(x)
    s, c = sincos(x)
    np.testing.assert_array_equal(ds, c)
    np.testing.assert_array_equal(dc, -s)


def test_both_implementations_are_registered_and_agree(rng):
    x = jnp.asarray(rng.uniform(-7.0, 7.0, 1000).astype(DTYPE))
    assert SINCOS["xla"] is xla_sincos and SINCOS["polynomial"] is sincos
    for ours, xla in zip(sincos(x), xla_sincos(x), strict=True):
        np.testing.assert_allclose(ours, xla, rtol=0, atol=2 * TOL)
