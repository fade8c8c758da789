"""Feedback-error learning (Kawato, Furukawa & Suzuki 1987): a feed-forward network trained with
the feedback controller's output as its error signal.

    u = u_fb + N(z),   dw = lr · (dN/dw)^T u_fb

z describes the desired motion (theta_d, dtheta_d, ddtheta_d, normalised; optionally theta,
dtheta). When N has learned the inverse dynamics the feedback has nothing left to do (u_fb -> 0)
and learning stops by itself. N is 20 tanh units plus a linear skip, both starting at zero
(SPEC.md; it diverged at lr = 1e-3).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learners.networks import MLPParams, init_mlp, mlp


class FELConfig(NamedTuple):
    n_inputs: int
    n_outputs: int
    hidden: int = 20  #: [-] tanh units
    lr: float = 1e-4  #: [-] learning rate (SPEC: 2e-4; with our input scaling 2e-4 oscillated)
    init_range: float = 0.5  #: [-] hidden weights uniform in ±init_range
    weight_clip: float = 1e3  #: [-] guard on every weight


class FELParams(NamedTuple):
    net: MLPParams
    skip: Array  #: (n_inputs, n_outputs) linear path


def init(config: FELConfig, key: Array) -> FELParams:
    net = init_mlp(key, (config.n_inputs, config.hidden, config.n_outputs), config.init_range)
    net = (net[0], jax.tree.map(jnp.zeros_like, net[1]))
    return FELParams(net, jnp.zeros((config.n_inputs, config.n_outputs)))


def output(params: FELParams, z: Array) -> Array:
    """N(z): the feed-forward, in the feedback controller's units."""
    return mlp(params.net, z, hidden=jnp.tanh) + z @ params.skip


def update(config: FELConfig, params: FELParams, z: Array, u_fb: Array) -> FELParams:
    """dw = lr (dN/dw)^T u_fb; a non-finite step is dropped."""
    _, pullback = jax.vjp(lambda p: output(p, z), params)
    (grad,) = pullback(u_fb)
    new = jax.tree.map(
        lambda w, g: jnp.clip(w + config.lr * g, -config.weight_clip, config.weight_clip),
        params,
        grad,
    )
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(w)) for w in jax.tree.leaves(new)]))
    return jax.tree.map(lambda a, b: jnp.where(finite, a, b), new, params)
