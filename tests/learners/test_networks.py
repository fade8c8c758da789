"""armrl.learn.networks: the two forms of a layer's affine map agree; the initial draws."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from conftest import RTOL

from armrl.learn.networks import init_mlp, matmul_affine, mlp, summed_affine


@pytest.mark.precision
@pytest.mark.parametrize("batch", [(), (5,), (3, 4)])
def test_summed_affine_equals_the_matrix_product(rng, batch):
    """Independent reference: NumPy's float64 x @ w + b."""
    x = rng.normal(size=(*batch, 6))
    w = rng.normal(size=(6, 12))
    b = rng.normal(size=12)
    expected = x @ w + b
    for affine in (matmul_affine, summed_affine):
        got = np.asarray(affine(jax.numpy.asarray(x), jax.numpy.asarray(w), jax.numpy.asarray(b)))
        np.testing.assert_allclose(got, expected, rtol=RTOL, atol=RTOL * 10)


@pytest.mark.precision
def test_mlp_and_its_gradient_agree_for_both_affine_forms():
    params = init_mlp(jax.random.key(1), (6, 12, 12, 2))
    x = jax.random.normal(jax.random.key(2), (6,))

    def loss(p, affine):
        return mlp(p, x, affine=affine).sum()

    g_mat = jax.grad(loss)(params, matmul_affine)
    g_sum = jax.grad(loss)(params, summed_affine)
    np.testing.assert_allclose(loss(params, summed_affine), loss(params, matmul_affine), rtol=RTOL)
    for a, b in zip(jax.tree.leaves(g_sum), jax.tree.leaves(g_mat), strict=True):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL)


@pytest.mark.parametrize("partitionable", [True, False])
def test_init_mlp_draws_jax_random_uniform_layer_by_layer(partitionable):
    """Independent reference: the same key splits and ``jax.random.uniform`` draws, one per
    array, called directly; equal bit for bit (whichever threefry JAX runs: ``uniform`` draws
    a power-of-two bucket with the partitionable one), and the same inside ``jit`` and
    ``vmap``."""
    from jax._src import config as jax_config

    sizes, init_range = (3, 8, 2, 5, 1), 0.3  # weights of 24, 16, 10 and 5 entries
    key = jax.random.key(7)
    with jax_config.threefry_partitionable(partitionable):
        expected = []
        for k, n_in, n_out in zip(jax.random.split(key, 4), sizes[:-1], sizes[1:], strict=True):
            kw, kb = jax.random.split(k)
            expected.append(jax.random.uniform(kw, (n_in, n_out), minval=-0.3, maxval=0.3))
            expected.append(jax.random.uniform(kb, (n_out,), minval=-0.3, maxval=0.3))
        got = [a for layer in init_mlp(key, list(sizes), init_range) for a in layer]
    for a, b in zip(got, expected, strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    if not partitionable:
        return
    keys = jax.random.split(key, 3)
    batched = jax.vmap(lambda k: init_mlp(k, sizes, init_range))(keys)
    for i in range(3):
        alone = jax.jit(lambda k: init_mlp(k, sizes, init_range))(keys[i])
        jax.tree.map(lambda b, a, i=i: np.testing.assert_array_equal(b[i], a), batched, alone)
