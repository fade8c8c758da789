"""Tiny multilayer perceptrons with the paper's activations (eqs. 9-11).

Parameters are a tuple of ``(W, b)`` layers (a pytree). ``W`` has shape (n_in, n_out), so
``mlp`` accepts inputs with any leading batch dimensions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

Layer = tuple[Array, Array]
MLPParams = tuple[Layer, ...]
Activation = Callable[[Array], Array]
Affine = Callable[[Array, Array, Array], Array]


def matmul_affine(x: Array, w: Array, b: Array) -> Array:
    """x @ w + b."""
    return x @ w + b


def summed_affine(x: Array, w: Array, b: Array) -> Array:
    """x @ w + b written as a broadcast product and a sum over the inputs.

    The same arithmetic, summed in another order. XLA fuses it with the activations around it,
    where it gives each matrix product its own kernel; for the paper's 6-12-12-2 networks the
    SRV step runs about 1.5x faster (benchmarks/srv_step_anatomy.py).
    """
    return (x[..., :, None] * w).sum(-2) + b


def paper_sigmoid(x: Array) -> Array:
    """Eq. (9): f1(x) = f2(x) = 1 / (1 + e^{-2x}) (hidden units)."""
    return jax.nn.sigmoid(2.0 * x)


def bipolar(x: Array, scale: Array | float = 1.0) -> Array:
    """Eqs. (10)-(11): (1 - 2 / (1 + e^{-x})) · scale, bounded in (-scale, scale).

    Note 1 - 2/(1 + e^{-x}) = -tanh(x/2): the printed form decreases in x. Kept literally; the
    learner's sign conventions are carried by the gradient, so this only mirrors the weights.
    """
    return (1.0 - 2.0 * jax.nn.sigmoid(x)) * scale


def uniform(key: Array, shape: tuple[int, ...], bound: float) -> Array:
    """``jax.random.uniform(key, shape, minval=-bound, maxval=bound)``, the same numbers.

    Outside a traced function each new shape would compile a draw of its own (about 0.3 s on a
    CPU, for every layer size a process meets). With JAX's partitionable threefry (its default
    since 0.5) element i of a draw depends on i alone, so the first entries of a flat draw of
    the next power-of-two size are the same numbers: one compiled draw serves every size in the
    bucket. Traced, or with the older threefry, this is the plain call.
    """
    if isinstance(key, jax.core.Tracer) or not jax.config.jax_threefry_partitionable:
        return jax.random.uniform(key, shape, minval=-bound, maxval=bound)
    n = math.prod(shape)
    draw = jax.random.uniform(key, (1 << max(0, n - 1).bit_length(),), minval=-bound, maxval=bound)
    return jnp.asarray(np.asarray(draw)[:n].reshape(shape))


def init_mlp(key: Array, sizes: Sequence[int], init_range: float = 0.5) -> MLPParams:
    """Weights and biases uniform in ±``init_range`` (default 0.5: docs/paper-readings.md,
    "Section 3 learner"), layer ``sizes``."""
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for k, n_in, n_out in zip(keys, sizes[:-1], sizes[1:], strict=True):
        kw, kb = jax.random.split(k)
        layers.append((uniform(kw, (n_in, n_out), init_range), uniform(kb, (n_out,), init_range)))
    return tuple(layers)


def mlp(
    params: MLPParams,
    x: Array,
    hidden: Activation = paper_sigmoid,
    output: Activation = lambda z: z,
    affine: Affine = matmul_affine,
) -> Array:
    """Forward pass: ``hidden`` on every layer but the last, ``output`` on the last."""
    for w, b in params[:-1]:
        x = hidden(affine(x, w, b))
    w, b = params[-1]
    return output(affine(x, w, b))


def named_arrays(params: MLPParams, prefix: str = "") -> dict[str, np.ndarray]:
    """The layers as a policy file stores them: ``{prefix}layer<i>/w`` and ``.../b``."""
    return {
        f"{prefix}layer{i}/{name}": np.asarray(a)
        for i, layer in enumerate(params)
        for name, a in zip(("w", "b"), layer, strict=True)
    }


def from_named_arrays(arrays, prefix: str = "", convert: Callable = lambda a: a) -> MLPParams:
    """The layers stored under ``prefix`` (``named_arrays``), each array through ``convert``;
    ``()`` where there are none."""
    layers = sum(1 for n in arrays if n.startswith(f"{prefix}layer") and n.endswith("/w"))
    return tuple(
        (convert(arrays[f"{prefix}layer{i}/w"]), convert(arrays[f"{prefix}layer{i}/b"]))
        for i in range(layers)
    )
