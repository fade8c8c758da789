"""PID controllers as ``init`` / ``update`` pairs, vectorised over joints and batches.

* ``incremental_*``: eq. (22), the paper's velocity form
  U(k) = U(k-1) + Kp (e(k) - e(k-1)) + Ki' e(k) + Kd' (e(k) - 2 e(k-1) + e(k-2)),
  with Ki' = Ki T and Kd' = Kd / T. The output is clamped to ``±u_max``; clamping U(k) itself
  (which feeds the next step) is what keeps the incremental form from winding up.
* ``pd_*``: eq. (25), U(k) = Kp e(k) + Kd' (e(k) - e(k-1)), clamped.
* ``positional_*``: the textbook positional PID users expect from a PID library,
  U = Kp e + Ki ∫e dt + Kd de_f/dt, with a first-order filter on the derivative (time constant
  ``derivative_tau``) and anti-windup by conditional integration (the integrator freezes while
  the output is saturated and the error would drive it further).

Gains are arrays (or scalars) broadcast against the error, so one controller runs any number of
joints; units follow the error (the paper's Section 5 works in degrees;
docs/paper-readings.md, "Units and frames").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array


class IncrementalPID(NamedTuple):
    kp: Array | float = 3.0  #: [U/deg] Kp (paper exp. 1)
    ki: Array | float = 0.005  #: [U/deg] Ki' = Ki T
    kd: Array | float = 1.5  #: [U/deg] Kd' = Kd / T
    u_max: Array | float = math.inf  #: [U] output clamp


class IncrementalPIDState(NamedTuple):
    u: Array  #: U(k-1)
    e1: Array  #: e(k-1)
    e2: Array  #: e(k-2)


def incremental_init(shape: tuple[int, ...]) -> IncrementalPIDState:
    zero = jnp.zeros(shape)
    return IncrementalPIDState(zero, zero, zero)


def incremental_update(
    params: IncrementalPID, state: IncrementalPIDState, e: Array
) -> tuple[Array, IncrementalPIDState]:
    """Eq. (22), clamped to ±u_max."""
    u = (
        state.u
        + params.kp * (e - state.e1)
        + params.ki * e
        + params.kd * (e - 2.0 * state.e1 + state.e2)
    )
    u = jnp.clip(u, -params.u_max, params.u_max)
    return u, IncrementalPIDState(u, e, state.e1)


class PD(NamedTuple):
    kp: Array | float = 3.0  #: [U/deg] Kp
    kd: Array | float = 1.5  #: [U/deg] Kd' (per sample)
    u_max: Array | float = math.inf  #: [U] output clamp


class PDState(NamedTuple):
    e1: Array  #: e(k-1)


def pd_init(shape: tuple[int, ...]) -> PDState:
    return PDState(jnp.zeros(shape))


def pd_update(params: PD, state: PDState, e: Array) -> tuple[Array, PDState]:
    """Eq. (25), clamped to ±u_max."""
    u = params.kp * e + params.kd * (e - state.e1)
    return jnp.clip(u, -params.u_max, params.u_max), PDState(e)


class PositionalPID(NamedTuple):
    kp: Array | float = 1.0  #: [U/err] proportional gain
    ki: Array | float = 0.0  #: [U/(err·s)] integral gain
    kd: Array | float = 0.0  #: [U·s/err] derivative gain
    dt: float = 1e-3  #: [s] sampling period
    derivative_tau: float = 0.0  #: [s] derivative low-pass time constant (0: unfiltered)
    u_max: Array | float = math.inf  #: [U] output clamp


class PositionalPIDState(NamedTuple):
    integral: Array  #: ∫e dt
    e1: Array  #: e(k-1)
    derivative: Array  #: filtered de/dt


def positional_init(shape: tuple[int, ...]) -> PositionalPIDState:
    zero = jnp.zeros(shape)
    return PositionalPIDState(zero, zero, zero)


def positional_update(
    params: PositionalPID, state: PositionalPIDState, e: Array
) -> tuple[Array, PositionalPIDState]:
    """Positional PID with a filtered derivative and conditional-integration anti-windup."""
    raw = (e - state.e1) / params.dt
    blend = params.dt / (params.derivative_tau + params.dt)
    derivative = state.derivative + blend * (raw - state.derivative)
    integral = state.integral + e * params.dt
    u_trial = params.kp * e + params.ki * integral + params.kd * derivative
    winding = (jnp.abs(u_trial) > params.u_max) & (jnp.sign(u_trial) == jnp.sign(e))
    integral = jnp.where(winding, state.integral, integral)
    u = params.kp * e + params.ki * integral + params.kd * derivative
    return jnp.clip(u, -params.u_max, params.u_max), PositionalPIDState(integral, e, derivative)
