"""Paper Sec. 5: runs of the trajectory by an agent, and the on-line SRV compensator of Fig. 8
learning over them.

Per control period k: e(k) = theta_d(k) - theta(k) [deg]; the PID (exp. 1, eq. 22) or PD
(exp. 2, eq. 25) gives U(k); the compensator, an SRV unit with one hidden layer of 10 and the
inputs e(k), e(k-1), e(k-2), U(k-1), theta, dtheta per joint, adds a torque; the motor torque
is Ka · U(k) + compensator torque, held for T. The compensator learns from r(k+1) of eq. (20),
through the agent interface (``armrl.agents``: the hybrid of the controller and the SRV agent).

An iteration is one run of the trajectory from rest; the plant resets and the weights carry
over. All iterations of all seeds are one compiled computation: ``lax.scan`` over iterations of
``lax.scan`` over periods, ``vmap`` over seeds. "After learning" is a deterministic run: the
compensator's mean torque, no exploration, no learning. ``build_section5`` reads the tasks,
the controller and the compensator of a run from its config (``armrl.train.evaluate`` rebuilds
a saved policy's task with it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl import agents
from armrl.agents import Agent
from armrl.control.joint import Controller, TrackingObs, controller_agent
from armrl.learn import srv
from armrl.sim import plants
from armrl.tasks.trajectory_tracking import TrackingTask, degrees, rms, tracking_cost


def compensator_config(
    n_joints: int, scale: Sequence[float], null_control: bool = False, **changes: float
) -> srv.SRVConfig:
    """The Fig. 8 compensator: 6 inputs per joint, one hidden layer of 10, one output per joint."""
    return srv.SRVConfig(
        n_inputs=6 * n_joints, action_scale=tuple(scale), hidden=(10,), null_control=null_control
    )._replace(**changes)


class RunTrace(NamedTuple):
    e: Array  #: [deg] tracking error per step, shape (steps, n_joints)
    theta: Array  #: [deg] joint angles per step
    tau: Array  #: [N·m] commanded motor torque per step (controller + compensator)


def fig8_agent(ctrl: Controller, task: TrackingTask, comp_cfg: srv.SRVConfig) -> Agent:
    """Fig. 8: the controller plus the SRV compensator, whose inputs per joint are e(k), e(k-1),
    e(k-2) [deg], the controller output U(k-1), theta [rad] and dtheta [rad/s]."""

    def features(obs: TrackingObs, torque_prev: Array) -> Array:
        return jnp.concatenate([obs.e, obs.e1, obs.e2, torque_prev / task.ka, obs.q, obs.dq])

    n = task.theta_d.shape[-1]
    return agents.hybrid(controller_agent(ctrl, task), agents.srv_agent(comp_cfg), features, (n,))


def run_iteration(
    task: TrackingTask, agent: Agent, state: Any, key: Array, learn: bool
) -> tuple[Any, RunTrace]:
    """One run of the trajectory from rest. ``learn=False``: the deterministic evaluation (no
    exploration, no update)."""
    zeros = jnp.zeros(task.theta_d.shape[-1])

    def body(carry, inputs):
        s, agent_state, e1, e2, key = carry
        theta_d, next_theta_d = inputs
        e = theta_d - degrees(s.q)
        key, k_act, k_learn = jax.random.split(key, 3)
        tau, agent_state = agent.act(agent_state, TrackingObs(e, e1, e2, s.q, s.dq), k_act, learn)
        s_next = plants.step(task.plant, s, tau)
        if learn:
            r_next = tracking_cost(next_theta_d - degrees(s_next.q), task.critic_scale)
            agent_state = agent.update(agent_state, agents.Outcome(r_next), k_learn)
        return (s_next, agent_state, e, e1, key), RunTrace(e, degrees(s.q), tau)

    next_d = jnp.concatenate([task.theta_d[1:], task.theta_d[-1:]], axis=0)
    start = plants.initial_state(task.plant, task.q0)
    carry, trace = jax.lax.scan(body, (start, state, zeros, zeros, key), (task.theta_d, next_d))
    return carry[1], trace


def run_alone(task: TrackingTask, ctrl: Controller) -> RunTrace:
    """The controller without a compensator (deterministic)."""
    agent = controller_agent(ctrl, task)
    key = jax.random.key(0)
    return run_iteration(task, agent, agent.init(key), key, learn=False)[1]


class Learning(NamedTuple):
    rms: Array  #: [deg] per iteration and joint (online run, exploring and learning)
    max: Array  #: [deg] per iteration and joint
    initial: Any  #: the agent's state before learning
    final: Any  #: the agent's state after the last iteration


def learn(task: TrackingTask, agent: Agent, key: Array, iterations: int) -> Learning:
    """``iterations`` learning runs from ``agent.init``; one ``lax.scan`` over iterations."""
    k_init, k_run = jax.random.split(key)
    initial = agent.init(k_init)

    def body(state, k):
        state, trace = run_iteration(task, agent, state, k, learn=True)
        return state, (rms(trace.e), jnp.max(jnp.abs(trace.e), axis=0))

    final, (r, m) = jax.lax.scan(body, initial, jax.random.split(k_run, iterations))
    return Learning(r, m, initial, final)


def build_section5(config) -> tuple[TrackingTask, TrackingTask, Controller, srv.SRVConfig]:
    """Disturbed task, undisturbed task, controller and compensator from a validated config
    (``armrl.config.OneLinkConfig`` or ``TwoLinkConfig``)."""
    from armrl.config import OneLinkConfig
    from armrl.tasks import trajectory_tracking as tt

    comp = config.compensator
    steps = max(1, round(config.duration / config.dt))
    common = dict(
        friction=config.friction,
        tau_max=config.tau_max,
        ka=config.ka,
        steps=steps,
        dt=config.dt,
        critic_scale=comp.critic_scale_deg,
    )
    if isinstance(config, OneLinkConfig):
        task, clean = tt.one_link_task(config.load, **common), tt.one_link_task(0.0, **common)
        ctrl = Controller(
            "pid", jnp.array([config.kp]), jnp.array([config.ki]), jnp.array([config.kd])
        )
        scale = comp.scale or (3.0,)
    else:
        common.update(noise_magnitude=config.noise_torque, noise_window_deg=config.noise_window_deg)
        task, clean = tt.two_link_task(True, **common), tt.two_link_task(False, **common)
        ctrl = Controller("pd", jnp.asarray(config.kp), jnp.zeros(2), jnp.asarray(config.kd))
        scale = comp.scale or (6.0, 3.0)
    n = int(task.theta_d.shape[-1])
    if len(scale) != n:
        from armrl.errors import ConfigError

        raise ConfigError("compensator.scale", list(scale), f"needs {n} value(s), one per joint")
    comp_cfg = compensator_config(
        n,
        scale,
        hidden=(comp.hidden,),
        alpha=comp.alpha,
        beta=comp.beta,
        momentum=comp.momentum,
        sigma_scale=comp.sigma_scale,
        init_range=comp.init_range,
    )
    return task, clean, ctrl, comp_cfg
