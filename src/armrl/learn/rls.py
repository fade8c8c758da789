"""Recursive least squares with forgetting: on-line identification of a model linear in its
parameters, y = Y theta (Ljung 1999, ch. 11).

    K = P Y^T (lambda I + Y P Y^T)^-1,   theta += K (y - Y theta),   P = (P - K Y P) / lambda

Y has one row per measured output (a joint torque), so a step takes all joints at once. The
division by lambda (forgetting) is skipped once trace(P) would exceed ``max_trace``: without
excitation (the arm at rest) P would otherwise grow as lambda^-k without bound ("covariance
windup"). A non-finite step is dropped.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array


class RLSConfig(NamedTuple):
    forgetting: float = 0.999  #: [-] lambda; memory of about 1 / (1 - lambda) samples
    initial_covariance: float = 1e3  #: [-] P(0) = p0 I: little trust in theta(0)
    max_trace: float = 1e4  #: [-] no forgetting past this trace of P


class RLSState(NamedTuple):
    theta: Array  #: (n_parameters,) the estimate
    covariance: Array  #: (n_parameters, n_parameters) P


def init(config: RLSConfig, theta: Array) -> RLSState:
    theta = jnp.asarray(theta)
    return RLSState(theta, config.initial_covariance * jnp.eye(theta.shape[0], dtype=theta.dtype))


def update(config: RLSConfig, state: RLSState, y_matrix: Array, y: Array) -> RLSState:
    """One measurement ``y`` = ``y_matrix`` theta + noise; ``y_matrix`` (n_outputs, n_params)."""
    p = state.covariance
    py = p @ y_matrix.T
    innovation = y_matrix @ py + config.forgetting * jnp.eye(y_matrix.shape[0], dtype=p.dtype)
    gain = jnp.linalg.solve(innovation, py.T).T  # (n_params, n_outputs)
    theta = state.theta + gain @ (y - y_matrix @ state.theta)
    p_new = p - gain @ y_matrix @ p
    p_new = 0.5 * (p_new + p_new.T)
    forget = jnp.trace(p_new) / config.forgetting <= config.max_trace
    p_new = jnp.where(forget, p_new / config.forgetting, p_new)
    finite = jnp.all(jnp.isfinite(theta)) & jnp.all(jnp.isfinite(p_new))
    return RLSState(jnp.where(finite, theta, state.theta), jnp.where(finite, p_new, p))
