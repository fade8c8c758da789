"""Normal-force / tangential-velocity control through J^T (docs/paper-readings.md,
"Force tracking, conventional").

The controller knows the surface geometry (its normal ``n`` and tangent ``t`` at the tip) but not
its stiffness. It commands a Cartesian tip force and maps it to joint torques with J(theta)^T:

    fn  = Fd + kp_f eF + ki_f ∫eF dt - kd_n v_n         (push along n)
    ft  = kp_v eV + ki_v ∫eV dt                          (drive along t)
    tau = J^T (fn n + ft t)

with eF = Fd - F [N] and eV = Vd - V [m/s]. Defaults are the design measured there, which holds
|eF| near 0.04 N at every stiffness from 50 to 1000 N/m; ``kd_normal = 0`` with ``ki_force = 0.5``
is its PI-only variant.

Started from rest, the speed loop's first ft is kp_v Vd (the design: 17 N at 5.8 cm/s), a kick
that the arm's inertia couples into the normal direction, where a surface with mass reads it
as m d²d/dt². ``speed_ramp`` T > 0 (``ramped``) soft-starts the speed set point the controller
tracks,

    Vd'(t) = Vd min(1, t / T),

t the time since the trial's start; eq. 17 and the task still judge V against Vd. T = 0 (the
design) is a step.

A learner can schedule the force loop's gains (``scheduled``): an action a = (a_p, a_d) sets

    kp_f' = kp_f exp(a_p),   kd_n' = kd_n exp(a_d)

for the period, so a = 0 is the design and the action has no effect where eF = 0 and v_n = 0.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.sim.surfaces import ContactReading


class ForceControlParams(NamedTuple):
    desired_force: float = 1.0  #: [N] Fd (paper Sec. 4)
    desired_speed: float = 0.05  #: [m/s] Vd (paper: 5 cm/s)
    kp_force: float = 3.0  #: [-] proportional gain on the force error
    ki_force: float = 20.0  #: [1/s] integral gain on the force error
    kd_normal: float = 80.0  #: [N·s/m] damping on the normal tip velocity
    kp_speed: float = 300.0  #: [N·s/m] proportional gain on the speed error
    ki_speed: float = 1000.0  #: [N/m] integral gain on the speed error
    dt: float = 1e-3  #: [s] control period
    speed_ramp: float = 0.0  #: [s] the speed set point rises from 0 to Vd over this (0: a step)


class ForceControlState(NamedTuple):
    force_error_integral: Array  #: [N·s] ∫eF dt
    speed_error_integral: Array  #: [m] ∫eV dt


def scheduled(params: ForceControlParams, action: Array, xp=jnp) -> ForceControlParams:
    """The gains of ``params`` scheduled by ``action`` [-] (..., 2): kp_force exp(a_p) and
    kd_normal exp(a_d) (the module docstring); the other fields unchanged."""
    return params._replace(
        kp_force=params.kp_force * xp.exp(action[..., 0]),
        kd_normal=params.kd_normal * xp.exp(action[..., 1]),
    )


def ramped(params: ForceControlParams, elapsed: Array, xp=jnp) -> ForceControlParams:
    """``params`` with the speed set point the controller tracks at ``elapsed`` [s] since the
    start: Vd min(1, t / speed_ramp), Vd itself where speed_ramp = 0 (the module docstring)."""
    ramp = params.speed_ramp
    if isinstance(ramp, int | float) and ramp == 0:  # the design: nothing to compute
        return params
    rise = xp.minimum(1.0, elapsed / xp.maximum(ramp, 1e-12))
    return params._replace(desired_speed=params.desired_speed * xp.where(ramp > 0, rise, 1.0))


def init(params: ForceControlParams, batch_shape: tuple[int, ...] = ()) -> ForceControlState:
    del params
    zero = jnp.zeros(batch_shape)
    return ForceControlState(zero, zero)


def push_and_drive(params, state, force: Array, tangential_velocity: Array, normal_velocity: Array):
    """The tip force's two components, along the push direction n and the travel tangent t,
    from the normal force F [N] and the tip's velocity along t and n [m/s], and the error
    integrals one period on:

        eF = Fd - F,  eV = Vd - v_t
        fn = Fd + kp_f eF + ki_f ∫eF dt - kd_n v_n
        ft = kp_v eV + ki_v ∫eV dt

    ``params``: the gains and set points of ``ForceControlParams`` (or any with its fields:
    ``armrl.control.task_space``); ``state``: a state with its two integrals.
    Returns (fn, ft, the state with the integrals updated)."""
    e_force = params.desired_force - force
    e_speed = params.desired_speed - tangential_velocity
    state = state._replace(
        force_error_integral=state.force_error_integral + params.dt * e_force,
        speed_error_integral=state.speed_error_integral + params.dt * e_speed,
    )
    f_normal = (
        params.desired_force
        + params.kp_force * e_force
        + params.ki_force * state.force_error_integral
        - params.kd_normal * normal_velocity
    )
    f_tangent = params.kp_speed * e_speed + params.ki_speed * state.speed_error_integral
    return f_normal, f_tangent, state


def update(
    params: ForceControlParams,
    state: ForceControlState,
    contact: ContactReading,
    jac: Array,
    xp=jnp,
) -> tuple[Array, ForceControlState]:
    """One control period: joint torques [N·m] from the contact reading and Jacobian J(theta)
    (``xp``: ``jax.numpy``, or ``numpy`` on a host plant)."""
    f_normal, f_tangent, state = push_and_drive(
        params, state, contact.force, contact.tangential_velocity, contact.normal_velocity
    )
    f_tip = f_normal[..., None] * contact.normal + f_tangent[..., None] * contact.tangent
    return xp.einsum("...ji,...j->...i", jac, f_tip), state
