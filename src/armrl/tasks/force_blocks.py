"""Force tracking at a control period over the 1 ms physics (armrl mode; SPEC.md "What made
learning work").

Description
    The task of ``armrl.tasks.force_tracking`` (same plant, surface, eq. 17 and end rules), but
    the learner acts once per control *block* of ``period_steps`` physics steps and its torque is
    held (zero-order hold). An optional conventional force controller
    (``armrl.control.force``, through J^T) runs inside the block at every 1 ms step, so the
    action is a compensator torque added to it (the hybrid of the paper's own conclusion).

Action
    Joint torque [N·m], shape (2,), held for the block; the caller scales it (``torque_scale``).

Features
    ``armrl.tasks.force_features``: the table of named inputs (8 to 13: SPEC.md's inputs plus
    dF/dt, ∫eF, optionally the time and the set points), its options fields of ``BlockTask``.

Set points
    Fd and Vd are constants or ``armrl.tasks.profile`` profiles of the time in the trial; every
    error above, the cost and the conventional controller use their values at each 1 ms step.

Cost of a block
    The mean of eq. (17)'s r over the block's steps, a step after a failure counting r = 1.

Termination
    As the per-step task (r = 1, contact loss where on, plant failure); the block stops at the
    failing step and the state freezes there.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.control import force as force_control
from armrl.sim import plants
from armrl.sim.dynamics import jacobian
from armrl.sim.surfaces import ContactReading
from armrl.tasks import force_features as ff
from armrl.tasks import force_tracking as ft

N_FEATURES = ff.n_features()  #: the input size with the default options


def n_features(time_feature: float = 0.0, set_point_lookahead: float = 0.0) -> int:
    """The learner's input size (``armrl.tasks.force_features.n_features``)."""
    return ff.n_features(
        ff.FeatureOptions(time_feature=time_feature, set_point_lookahead=set_point_lookahead)
    )


class BlockTask(NamedTuple):
    task: ft.ForceTrackingParams
    base: force_control.ForceControlParams | None = None  #: conventional controller, or none
    force_rate_scale: float = 20.0  #: [N/s] dF/dt feature scaling
    tip_force_action: bool = False  #: the action is a tip force [N] (along n, t) through J^T
    force_rate_asinh: bool = False  #: dF/dt feature asinh(dF/dt / scale): fine near 0, log past it
    time_feature: float = 0.0  #: [s] > 0: a 9th input exp(-t / this), t the time in the trial
    set_point_lookahead: float = 0.0  #: [s] > 0: Fd, Vd and their change over this horizon


class BlockState(NamedTuple):
    task: ft.TaskState
    base: force_control.ForceControlState  #: the conventional controller's integrals
    reading: ContactReading  #: contact at the current state
    force_error_integral: Array  #: [N·s] ∫eF dt since the reset (a learner feature)
    block_start_force: Array  #: [N] F at the start of the last block (for dF/dt)


class BlockInfo(NamedTuple):
    abs_force_error: Array  #: [N] mean |Fd - F| over the block's live steps
    abs_speed_error: Array  #: [cm/s] mean |Vd - V| over the block's live steps
    contact: Array  #: [-] fraction of live steps with F >= the contact threshold
    live_steps: Array  #: [-] physics steps before the failure (the block length if none)
    reason: Array  #: int32 ``TrialEnd`` code (NONE while running)
    force: Array  #: [N] F at the end of the block
    speed: Array  #: [cm/s] V at the end of the block


def _reading(params: ft.ForceTrackingParams, state: plants.PlantState) -> ContactReading:
    return plants.observe(params.plant, state).contact


def reset(bt: BlockTask) -> tuple[BlockState, Array]:
    """The paper's reset (theta = theta0 at rest); integrals and the controller state zeroed."""
    task_state, _ = ft.reset(bt.task)
    reading = _reading(bt.task, task_state.plant)
    zero = jnp.zeros(())
    state = BlockState(
        task_state,
        force_control.ForceControlState(zero, zero),
        reading,
        zero,
        reading.force,
    )
    return state, features(bt, state, 1.0)


def features(bt: BlockTask, state: BlockState, block_seconds: float) -> Array:
    """The normalised learner inputs (``armrl.tasks.force_features``) of a block state."""
    options = ff.options_of(bt)
    t = plants.elapsed(bt.task.plant, state.task.plant)
    p = ft.at_time(bt.task, t)
    r = state.reading
    ahead = p
    if ff.uses_set_points_ahead(options):
        ahead = ft.at_time(bt.task, t + bt.set_point_lookahead)
    m = ff.Measurements(
        desired_force=p.desired_force,
        desired_speed=p.desired_speed,
        force=r.force,
        tangential_velocity=r.tangential_velocity,
        q=state.task.plant.q,
        q0=p.q0,
        dq=state.task.plant.dq,
        force_error_integral=state.force_error_integral,
        force_rate=(r.force - state.block_start_force) / block_seconds,
        time=t,
        desired_force_ahead=ahead.desired_force,
        desired_speed_ahead=ahead.desired_speed,
    )
    return ff.features(jnp, m, options)


def _physics_step(bt: BlockTask, state: BlockState, torque: Array):
    p = bt.task
    profiled = p.force_profile is not None or p.speed_profile is not None
    base = state.base
    jac = None
    if bt.tip_force_action or bt.base is not None:
        jac = jacobian(p.plant.arm, state.task.plant.q)
    if bt.tip_force_action:
        r = state.reading
        tip = torque[..., :1] * r.normal + torque[..., 1:2] * r.tangent
        tau = jnp.einsum("...ji,...j->...i", jac, tip)
    else:
        tau = torque
    if bt.base is not None:
        set_points = bt.base
        if profiled:
            before = ft.at_time(p, plants.elapsed(p.plant, state.task.plant))
            set_points = bt.base._replace(
                desired_force=before.desired_force, desired_speed=before.desired_speed / 100.0
            )
        extra, base = force_control.update(set_points, state.base, state.reading, jac)
        tau = tau + extra
    plant_state = plants.step(p.plant, state.task.plant, tau)
    if profiled:
        p = ft.at_time(p, plants.elapsed(p.plant, plant_state))
    obs = plants.observe(p.plant, plant_state)
    reading = obs.contact
    speed = 100.0 * reading.tangential_velocity
    cost = ft.reinforcement(p, reading.force, speed)
    out = jnp.where(
        reading.force < p.contact_loss_threshold, state.task.out_of_contact + p.plant.dt, 0.0
    )
    reason = ft.end_reason(p, cost, out, obs.failure)
    cost = jnp.where(jnp.isfinite(cost), cost, 1.0)
    new = BlockState(
        ft.TaskState(plant_state, out),
        base,
        reading,
        state.force_error_integral + p.plant.dt * (p.desired_force - reading.force),
        state.block_start_force,
    )
    return new, cost, reason, reading.force, speed, p.desired_force, p.desired_speed


def step(
    bt: BlockTask, state: BlockState, torque: Array, period_steps: int
) -> tuple[BlockState, Array, Array, Array, BlockInfo]:
    """One control block: ``(state, features, block cost, failed, info)``.

    ``period_steps`` (static) physics steps with ``torque`` [N·m] held; the state stops changing
    at the first failing step and the steps after it cost 1.
    """
    p = bt.task
    start_force = state.reading.force

    def body(carry, _):
        s, reason, sums = carry
        new, cost, new_reason, force, speed, fd, vd = _physics_step(bt, s, torque)
        live = reason == ft.TrialEnd.NONE
        s = jax.tree.map(lambda a, b: jnp.where(live, a, b), new, s)
        e_force = jnp.abs(fd - force)
        e_speed = jnp.abs(vd - speed)
        in_contact = (force >= p.contact_loss_threshold).astype(e_force.dtype)
        add = jnp.stack([cost, e_force, e_speed, in_contact, jnp.ones_like(cost)])
        sums = sums + jnp.where(live, add, jnp.array([1.0, 0.0, 0.0, 0.0, 0.0]))
        reason = jnp.where(live, new_reason, reason)
        return (s, reason, sums), None

    init = (state, jnp.asarray(ft.TrialEnd.NONE, jnp.int32), jnp.zeros(5))
    (state, reason, sums), _ = jax.lax.scan(body, init, None, length=period_steps)
    live = jnp.maximum(sums[4], 1.0)
    seconds = period_steps * p.plant.dt
    state = state._replace(block_start_force=start_force)
    info = BlockInfo(
        sums[1] / live,
        sums[2] / live,
        sums[3] / live,
        sums[4],
        reason,
        state.reading.force,
        100.0 * state.reading.tangential_velocity,
    )
    return state, features(bt, state, seconds), sums[0] / period_steps, reason != 0, info
