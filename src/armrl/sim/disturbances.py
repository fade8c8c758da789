"""Disturbance torques that act while a joint angle lies inside a window (paper Sec. 5.2).

The paper adds a 20 N·m "noise torque" to motor 1 while 0° < theta1 < 15° and 5 N·m to motor 2
while 0° < theta2 < 15°. ``WindowDisturbance`` is that, per joint; with ``std > 0`` the torque is
redrawn every step as ``torque + std * noise`` (the random variant), the caller passing the
standard-normal ``noise`` it drew from its own key.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array


class WindowDisturbance(NamedTuple):
    """Per-joint torque acting while lower < theta < upper (open window, radians)."""

    lower: Array  #: [rad] window start per joint, shape (n_joints,)
    upper: Array  #: [rad] window end per joint, shape (n_joints,)
    torque: Array  #: [N·m] mean torque per joint while inside the window
    std: Array  #: [N·m] standard deviation of the per-step random part (0: constant)


def paper_noise_torque() -> WindowDisturbance:
    """Sec. 5.2: +20 N·m on motor 1 in 0°<theta1<15°, +5 N·m on motor 2 in 0°<theta2<15°."""
    window = math.radians(15.0)
    return WindowDisturbance(
        lower=jnp.zeros(2),
        upper=jnp.full(2, window),
        torque=jnp.array([20.0, 5.0]),
        std=jnp.zeros(2),
    )


def in_window(dist: WindowDisturbance, q: Array) -> Array:
    """Boolean mask, per joint: is theta strictly inside the window?"""
    return (q > dist.lower) & (q < dist.upper)


def disturbance_torque(
    dist: WindowDisturbance | None, q: Array, noise: Array | None = None
) -> Array:
    """The disturbance torque [N·m] at joint angles ``q``; ``noise`` ~ N(0, 1), shape of ``q``."""
    if dist is None:
        return jnp.zeros_like(q)
    torque = dist.torque if noise is None else dist.torque + dist.std * noise
    return jnp.where(in_window(dist, q), torque, 0.0)


def sample_window_disturbance(
    key: Array,
    base: WindowDisturbance,
    torque_spread: float = 0.5,
    shift: float = math.radians(10.0),
) -> WindowDisturbance:
    """A random variant of ``base``: each joint's torque scaled by U(1 ± spread) and its window
    shifted by U(±shift) radians; one draw per run, from ``key``."""
    k_scale, k_shift = jax.random.split(key)
    n = jnp.shape(base.torque)[-1]
    scale = 1.0 + torque_spread * jax.random.uniform(k_scale, (n,), minval=-1.0, maxval=1.0)
    offset = shift * jax.random.uniform(k_shift, (n,), minval=-1.0, maxval=1.0)
    return WindowDisturbance(
        base.lower + offset, base.upper + offset, base.torque * scale, base.std
    )
