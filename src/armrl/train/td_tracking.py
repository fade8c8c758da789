"""The TD actor-critic (``armrl.learn.td``) as a compensator on trajectory tracking (Sec. 5):
the paper's PID / PD at every 1 ms step, the TD agent (``armrl.agents.td_agent``) adding a
torque held over each block of ``period_steps`` (10 ms by default), learning from the block's
cost of eq. (20) and bootstrapping from the next block's features (``armrl.tasks.tracking_blocks``).
An iteration is one run of the trajectory from rest; the learner carries over.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from armrl.agents import Outcome, td_agent
from armrl.control.joint import Controller, controller_agent
from armrl.learn import td
from armrl.tasks import tracking_blocks as tb
from armrl.tasks import trajectory_tracking as tt
from armrl.train.iterations import over_iterations


def td_config(task: tt.TrackingTask, null_control: bool = False, **changes) -> td.TDConfig:
    """The TD compensator's constants: by default a_max 3 N·m (6, 3 for two links) and alpha
    1e-3. Too small a range to supply the feed-forward; the presets pass the controller's own
    peak torque on the move (``td_torque_scale``) with a smaller step."""
    n = int(task.theta_d.shape[-1])
    scale = (3.0,) if n == 1 else (6.0, 3.0)
    return td.TDConfig(
        n_inputs=tb.n_features(n), action_scale=scale, null_control=null_control, alpha=1e-3
    )._replace(**changes)


def td_iteration(
    task: tt.TrackingTask,
    ctrl: Controller,
    cfg: td.TDConfig,
    state: td.TDState,
    key: Array,
    period_steps: int,
    learn: bool,
) -> tuple[td.TDState, Array]:
    """One run of the trajectory in blocks of ``period_steps``, the controller at every step
    inside the block (``tasks.tracking_blocks``) and the TD agent's torque held over it; with
    ``learn`` it explores and learns from each block's cost, else the mean torque. Returns the
    learner and the RMS error [deg]."""
    agent = controller_agent(ctrl, task)
    learner = td_agent(cfg)
    steps = int(task.theta_d.shape[0])
    blocks = -(-steps // period_steps)
    inner, x = tb.reset(task, agent)

    def body(carry, k):
        inner, x, s, sq = carry
        k_act, k_learn = jax.random.split(k)
        a, s = learner.act(s, x, k_act, learn)
        inner, x_next, cost, info = tb.step(task, agent, inner, a, period_steps)
        if learn:
            failed = info.failure != 0
            s = learner.update(s, Outcome(cost, x_next, failed, info.done | failed), k_learn)
        return (inner, x_next, s, sq + info.squared_error), None

    init = (inner, x, state, jnp.zeros(task.theta_d.shape[-1]))
    (_, _, state, sq), _ = jax.lax.scan(body, init, jax.random.split(key, blocks))
    return state, jnp.sqrt(sq / steps)


def learn_td(task, ctrl, cfg, key, iterations, period_steps=10):
    """``iterations`` learning runs from ``td.init``: the final learner and the RMS per run."""
    k_init, k_run = jax.random.split(key)

    def body(s, k):
        s, r = td_iteration(task, ctrl, cfg, s, k, period_steps, learn=True)
        return s, r

    return over_iterations(
        body, td.init(cfg, k_init), iterations, jax.random.split(k_run, iterations)
    )
