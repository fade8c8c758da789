"""Feedback-error learning (Kawato, Furukawa & Suzuki 1987): a feed-forward network trained with
the feedback controller's output as its error signal.

    u = u_fb + N(z),   dw = lr · (dN/dw)^T u_fb

z describes the desired motion (theta_d, dtheta_d, ddtheta_d, normalised; optionally theta,
dtheta). When N has learned the inverse dynamics the feedback has nothing left to do (u_fb -> 0)
and learning stops by itself. N is 20 tanh units plus a linear skip, both starting at zero
(docs/paper-readings.md, "Section 5 learners"; it diverged at lr = 1e-3).

The model-structured variant (``model_*``) replaces N by the arm's regressor: tau_ff = Y(theta_d,
dtheta_d, ddtheta_d) w, linear in the weights, with the normalised step dw = lr Y^T tau_fb /
(eps + |Y|²). The structure of the dynamics is known, the parameters are learned: Kawato's
FEL used such nonlinear basis functions of the desired motion. Starts at w = 0 (no model).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learn.networks import MLPParams, init_mlp, mlp


class FELConfig(NamedTuple):
    n_inputs: int
    n_outputs: int
    hidden: int = 20  #: [-] tanh units
    lr: float = 1e-4  #: [-] learning rate (measured: 2e-4; with our input scaling 2e-4 oscillated)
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


class ModelFELConfig(NamedTuple):
    lr: float = 3e-3  #: [-] normalised learning rate
    eps: float = 1.0  #: [-] regulariser of the normalisation |Y|²
    weight_clip: float = 1e3  #: [-] guard on every weight


def model_output(w: Array, y: Array) -> Array:
    """tau_ff = Y w [N·m]; y has shape (..., n_joints, n_parameters)."""
    return jnp.einsum("...jp,p->...j", y, w)


def model_update(config: ModelFELConfig, w: Array, y: Array, tau_fb: Array) -> Array:
    """dw = lr Y^T tau_fb / (eps + |Y|²): the feedback torque is the error; a non-finite step
    is dropped."""
    step = config.lr * jnp.einsum("jp,j->p", y, tau_fb) / (config.eps + jnp.sum(y * y))
    new = jnp.clip(w + step, -config.weight_clip, config.weight_clip)
    return jnp.where(jnp.all(jnp.isfinite(new)), new, w)
