"""Trajectory tracking of paper Sec. 5 at a control period (armrl mode).

Description
    The PID (eq. 22) or PD (eq. 25) of ``armrl.control.joint`` runs at every 1 ms
    step on e(k) [deg]; a compensator torque [N·m], chosen once per control block of
    ``period_steps`` steps, is added and held (zero-order hold). One episode is one iteration of
    the trajectory from rest.

Features (normalised, per joint, then the time fraction; shape (6 n + 1,))
    ===========  ===============================  ===========
    quantity     meaning                          scaling
    ===========  ===============================  ===========
    e            theta_d - theta                  / 2 deg
    de/dt        rate of the error                / 50 deg/s
    theta_d      desired angle                    / 90 deg
    dtheta_d     desired rate                     / 180 deg/s
    dtheta       joint rate                       / 3 rad/s
    k / steps    time along the trajectory        [0, 1]
    ddtheta_d    desired acceleration             / 360 deg/s²
    ===========  ===============================  ===========

The desired acceleration lets a compensator express the load's torque, J ddtheta_d, which no
other feature carries.

Cost of a block
    The mean of eq. (20) over the block's steps.

Termination
    A plant failure (non-finite state, joint limit). The end of the trajectory is a truncation.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim import plants
from armrl.tasks.trajectory_tracking import TrackingTask, degrees, tracking_cost


class TrackingBlockState(NamedTuple):
    plant: plants.PlantState
    controller: Any  #: the PID/PD state
    e1: Array  #: [deg] e(k-1)
    e2: Array  #: [deg] e(k-2)
    k: Array  #: int32 index into the trajectory


class TrackingBlockInfo(NamedTuple):
    squared_error: Array  #: [deg²] sum over the block's steps of e², per joint
    live_steps: Array  #: [-] steps taken (fewer at the end of the trajectory or on failure)
    failure: Array  #: int32 ``plants.Failure`` code
    done: Array  #: bool: the trajectory is over


def _desired_rate(task: TrackingTask, k: Array) -> Array:
    if task.rate_d is not None:
        return task.rate_d[k]
    n = task.theta_d.shape[0]
    k1 = jnp.minimum(k + 1, n - 1)
    return (task.theta_d[k1] - task.theta_d[k]) / task.plant.dt


def _desired_acceleration(task: TrackingTask, k: Array) -> Array:
    """The trajectory's acceleration at step k [deg/s²]; where it has none, the central second
    difference of theta_d (one-sided at the ends)."""
    if task.accel_d is not None:
        return task.accel_d[k]
    n = task.theta_d.shape[0]
    before, after = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
    dt = task.plant.dt
    return (task.theta_d[after] - 2.0 * task.theta_d[k] + task.theta_d[before]) / (dt * dt)


def n_features(n_joints: int) -> int:
    return 6 * n_joints + 1


def features(task: TrackingTask, state: TrackingBlockState) -> Array:
    return features_at(task, state.plant.q, state.plant.dq, state.e1, state.k)


def features_at(task: TrackingTask, q: Array, dq: Array, e1: Array, step: Array) -> Array:
    """The features of the module docstring at trajectory step ``step`` from the measured
    ``q`` [rad], ``dq`` [rad/s] and the previous step's error ``e1`` [deg]."""
    n = task.theta_d.shape[0]
    k = jnp.minimum(step, n - 1)
    e = task.theta_d[k] - degrees(q)
    de = (e - e1) / task.plant.dt
    return jnp.concatenate(
        [
            e / 2.0,
            jnp.clip(de / 50.0, -10.0, 10.0),
            task.theta_d[k] / 90.0,
            _desired_rate(task, k) / 180.0,
            dq / 3.0,
            jnp.reshape(step / n, (1,)).astype(e.dtype),
            _desired_acceleration(task, k) / 360.0,
        ]
    )


def reset(task: TrackingTask, controller) -> tuple[TrackingBlockState, Array]:
    """Rest at the trajectory's start; ``controller`` is an ``armrl.agents.Agent``."""
    zeros = jnp.zeros(task.theta_d.shape[-1])
    state = TrackingBlockState(
        plants.initial_state(task.plant, task.q0),
        controller.init(jax.random.key(0)),
        zeros,
        zeros,
        jnp.zeros((), jnp.int32),
    )
    return state, features(task, state)


def step(
    task: TrackingTask, controller, state: TrackingBlockState, torque: Array, period_steps: int
) -> tuple[TrackingBlockState, Array, Array, TrackingBlockInfo]:
    """One block: ``(state, features, block cost, info)``; ``torque`` [N·m] held."""
    from armrl.control.joint import TrackingObs

    n = task.theta_d.shape[0]

    def body(carry, _):
        s, sums, failure = carry
        live = (s.k < n) & (failure == 0)
        k = jnp.minimum(s.k, n - 1)
        e = task.theta_d[k] - degrees(s.plant.q)
        obs = TrackingObs(e, s.e1, s.e2, s.plant.q, s.plant.dq)
        tau, c_state = controller.act(s.controller, obs, jax.random.key(0), False)
        nxt = plants.step(task.plant, s.plant, tau + torque)
        e_next = task.theta_d[jnp.minimum(k + 1, n - 1)] - degrees(nxt.q)
        cost = tracking_cost(e_next, task.critic_scale)
        new = TrackingBlockState(nxt, c_state, e, s.e1, s.k + 1)
        s = jax.tree.map(lambda a, b: jnp.where(live, a, b), new, s)
        new_failure = plants.failure(task.plant, nxt)
        failure = jnp.where(live, new_failure, failure)
        add = jnp.concatenate([jnp.reshape(cost, (1,)), e * e, jnp.ones(1)])
        sums = sums + jnp.where(live, add, 0.0)
        return (s, sums, failure), None

    n_joints = task.theta_d.shape[-1]
    init = (state, jnp.zeros(n_joints + 2), jnp.zeros((), jnp.int32))
    (state, sums, failure), _ = jax.lax.scan(body, init, None, length=period_steps)
    live = sums[-1]
    cost = sums[0] / jnp.maximum(live, 1.0)
    info = TrackingBlockInfo(sums[1:-1], live, failure, state.k >= n)
    return state, features(task, state), cost, info
