"""Closed-loop simulation of the two-link arm pressing on a surface under the force controller.

This is the demo job and the conventional baseline of the force-tracking task: one ``lax.scan``
over control periods, each one ``plants.step`` with the controller's torque held.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.control import force
from armrl.sim.dynamics import jacobian
from armrl.sim.plants import Observation, PlantState, observe, step
from armrl.tasks import force_tracking as ft
from armrl.tasks.force_tracking import ForceTrackingParams


class ContactTrace(NamedTuple):
    """Per-step record of a contact run (leading axis: control period)."""

    t: Array  #: [s] time at the end of the period
    q: Array  #: [rad] joint angles
    dq: Array  #: [rad/s] joint rates
    tip: Array  #: [m] tip position
    force: Array  #: [N] normal contact force F
    tangential_velocity: Array  #: [m/s] tip speed along the surface V
    tau: Array  #: [N·m] motor torque applied during the period
    failure: Array  #: int32 plant failure code
    desired_force: Array  #: [N] Fd during the period
    desired_speed: Array  #: [m/s] Vd during the period


def run_force_control(
    task: ForceTrackingParams,
    controller: force.ForceControlParams,
    state: PlantState,
    steps: int,
) -> ContactTrace:
    """Run ``steps`` control periods of the force controller on the task's plant from
    ``state``, its set points the task's Fd(t), Vd(t) at the start of each period."""
    plant = task.plant
    if plant.surface is None:
        raise ValueError("plant.surface: the force controller needs a contact surface, got None")

    def body(carry: tuple[PlantState, Observation, force.ForceControlState], _: None):
        s, obs, c = carry
        now = ft.at_time(task, s.k * plant.dt)
        fd, vd = now.desired_force, now.desired_speed / 100.0
        gains = controller._replace(desired_force=fd, desired_speed=vd)
        tau, c = force.update(gains, c, obs.contact, jacobian(plant.arm, s.q))
        s = step(plant, s, tau)
        new = observe(plant, s)
        row = ContactTrace(
            s.k * plant.dt,
            s.q,
            s.dq,
            new.tip,
            new.contact.force,
            new.contact.tangential_velocity,
            tau,
            new.failure,
            jnp.asarray(fd, float),
            jnp.asarray(vd, float),
        )
        return (s, new, c), row

    carry = (state, observe(plant, state), force.init(controller, jnp.shape(state.k)))
    _, trace = jax.lax.scan(body, carry, None, length=steps)
    return trace
