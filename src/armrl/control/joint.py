"""The joint-space controllers of paper Sec. 5 as agents on the tracking error e(k) [deg]:
the incremental PID (eq. 22, experiment 1) and the PD (eq. 25, experiment 2)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl import agents
from armrl.agents import Agent
from armrl.control import pid


class Controller(NamedTuple):
    """The conventional controller: incremental PID (eq. 22) or PD (eq. 25), per joint."""

    kind: str  #: "pid" or "pd" (static)
    kp: Array
    ki: Array
    kd: Array


def paper_pid() -> Controller:
    """Sec. 5.1: Kp = 3.0, Ki' = 0.005, Kd' = 1.5."""
    return Controller("pid", jnp.array([3.0]), jnp.array([0.005]), jnp.array([1.5]))


def paper_pd() -> Controller:
    """Sec. 5.2: Kp = (3, 1), Kd' = (1.5, 0.5)."""
    return Controller("pd", jnp.array([3.0, 1.0]), jnp.zeros(2), jnp.array([1.5, 0.5]))


def scaled(ctrl: Controller, factor: float) -> Controller:
    """The same controller with every gain multiplied by ``factor``."""
    return ctrl._replace(kp=ctrl.kp * factor, ki=ctrl.ki * factor, kd=ctrl.kd * factor)


class TrackingObs(NamedTuple):
    """What the agents see at period k."""

    e: Array  #: [deg] e(k) = theta_d(k) - theta(k)
    e1: Array  #: [deg] e(k-1)
    e2: Array  #: [deg] e(k-2)
    q: Array  #: [rad] theta(k)
    dq: Array  #: [rad/s] dtheta(k)


def controller_agent(ctrl: Controller, task) -> Agent:
    """The PID (eq. 22) or PD (eq. 25) on e(k) [deg] as an agent whose action is Ka · U [N·m];
    ``task`` gives the joints' Ka, U clamp and trajectory (a ``TrackingTask``)."""
    n = task.theta_d.shape[-1]
    if ctrl.kind == "pid":
        params = pid.IncrementalPID(ctrl.kp, ctrl.ki, ctrl.kd, task.u_max)
        init, update = (lambda: pid.incremental_init((n,))), pid.incremental_update
    else:
        params = pid.PD(ctrl.kp, ctrl.kd, task.u_max)
        init, update = (lambda: pid.pd_init((n,))), pid.pd_update

    def act(state, obs: TrackingObs):
        u, state = update(params, state, obs.e)
        return task.ka * u, state

    return agents.controller(init, act)
