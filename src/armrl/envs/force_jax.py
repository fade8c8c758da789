"""``armrl/ForceTracking-v0`` as a gymnax-style JAX environment, for learners trained inside one
compiled program (``armrl.train.ppo_force``).

``reset(params, key) -> (obs, state)`` and ``step(params, state, action, key) -> (obs, state,
reward, done, info)`` are pure (jit, vmap, scan). ``params`` is the nominal task (an
``armrl.tasks.force_blocks.BlockTask``). Every rule is the Gymnasium env's: a step is
``ForceTrackingFuncEnv``'s ``transition`` (the action clipped to [-1, 1] and scaled by
``torque_scale``, one control block of ``armrl.tasks.force_blocks``, the trial's length),
``observation`` (the features clipped to ±10), ``reward`` (1 - c, or -c) and ``terminal``;
nothing is computed here that the Gymnasium env computes otherwise.

What this face adds:

* per-trial draws, by the training engine's own rules (``armrl.train.blocks``): a surface
  stiffness log-uniform in ``stiffness_range`` [N/m] and a stepped Fd profile
  (``force_draw``), or the whole task from a ``distribution`` (``armrl.tasks.distribution``:
  surface kind and geometry, set points, contact and sensor models, start angles), drawn
  from the reset's key;
* next-step-free autoreset (gymnax's): a step that ends a trial (terminated or truncated)
  returns the fresh trial's observation and state, the ended trial's last observation in
  ``info.final_obs``;
* the trial's metrics row on the step that ends it (``info.trial_row``: survival [s], mean
  |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction, end code; ``armrl.train.blocks``'s
  ``trial_row``, the TD engine's record).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.envs.base import EnvState
from armrl.envs.force_tracking import ForceTrackingFuncEnv
from armrl.tasks import distribution as dist
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_features as ff
from armrl.tasks.profile import Profile
from armrl.train import blocks as bf


class ForceJaxState(NamedTuple):
    env: EnvState  #: the Gymnasium env's functional state
    stiffness: Array  #: [N/m] this trial's surface stiffness
    profile: Profile | None  #: this trial's drawn Fd profile (none: the task's Fd)
    sums: Array  #: live-step-weighted |eF| [N], |eV| [cm/s], contact, live steps of the trial
    drawn: dist.Draw | None = None  #: this trial's drawn task values (``distribution``)


class ForceJaxInfo(NamedTuple):
    terminated: Array  #: bool: the trial failed at this step
    truncated: Array  #: bool: the trial reached its full length at this step
    final_obs: Array  #: the observation after this step, before any autoreset
    trial_row: Array  #: the trial's metrics row so far (complete where the step ended it)
    cost: Array  #: [-] the block's cost c (eq. 17's block mean)


def _select(cond: Array, a, b):
    return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)


class ForceTrackingJaxEnv:
    """The functional env over ``func_env`` (a ``ForceTrackingFuncEnv``: task, control period,
    torque scale, reward form), with per-trial draws of the stiffness and of Fd, or of the
    whole task from ``distribution``."""

    def __init__(
        self,
        func_env: ForceTrackingFuncEnv,
        stiffness_range: tuple[float, float] | None = None,
        force_draw: tuple[float, float, int, float] | None = None,
        distribution: dist.Distribution | None = None,
    ):
        if distribution is not None and (stiffness_range is not None or force_draw is not None):
            raise ValueError("train_distribution: draws k and Fd itself: one draw")
        self.func_env = func_env
        self.stiffness_range = None if stiffness_range is None else tuple(stiffness_range)
        self.force_draw = None if force_draw is None else tuple(force_draw)
        self.distribution = distribution
        self.n_act = func_env.n_act
        self.period_steps = func_env.period_steps
        self.episode_blocks = func_env.episode_blocks

    @property
    def default_params(self) -> fb.BlockTask:
        return self.func_env.default_params

    def n_obs(self, params: fb.BlockTask | None = None) -> int:
        """The observation's size (the features ``params`` switch on)."""
        params = self.default_params if params is None else params
        return ff.n_features(ff.options_of(params))

    def trial_task(self, params: fb.BlockTask, state: ForceJaxState) -> fb.BlockTask:
        """The task of the trial ``state`` is in (its drawn stiffness and Fd, or its draw from
        the distribution: ``dist.trial_params`` on ``params`` with the models it needs)."""
        if self.distribution is not None:
            base = dist.with_models(params.task, self.distribution)
            return params._replace(task=dist.trial_params(base, state.drawn))
        return bf.trial_task(params, self.stiffness_range, state.stiffness, state.profile)

    def reset(self, params: fb.BlockTask, key: Array) -> tuple[Array, ForceJaxState]:
        """A new trial: the reset of the task (deterministic), its draws (and the plant's
        sensor and actuator noise, where it has them) from ``key``."""
        k_stiffness, k_profile = jax.random.split(key)
        stiffness = bf.draw_stiffness(params, self.stiffness_range, k_stiffness)
        drawn = bf.draw_force_profile(self.force_draw, k_profile)
        values = None
        if self.distribution is not None:
            values = dist.draw(self.distribution, jax.random.fold_in(key, 5))
        state = ForceJaxState(None, stiffness, drawn, None, values)
        task = self.trial_task(params, state)
        fe = self.func_env
        plant = task.task.plant
        noisy = plant.sensor is not None or plant.actuator is not None
        env = fe.initial(jax.random.fold_in(key, 3) if noisy else None, task)
        sums = jnp.zeros(4, env.metrics.dtype)
        return fe.observation(env), state._replace(env=env, sums=sums)

    def step(
        self, params: fb.BlockTask, state: ForceJaxState, action: Array, key: Array
    ) -> tuple[Array, ForceJaxState, Array, Array, ForceJaxInfo]:
        """One control block; where it ends the trial, the next trial's reset (from ``key``)."""
        fe = self.func_env
        task = self.trial_task(params, state)
        env = fe.transition(state.env, action, None, task)
        reward = fe.reward(state.env, action, env)
        terminated = fe.terminal(env)
        done = terminated | env.truncated
        force_error, speed_error, contact, reason, live = (env.metrics[i] for i in range(5))
        sums = state.sums + jnp.stack(
            [force_error * live, speed_error * live, contact * live, live]
        )
        row = bf.trial_row(sums, reason, float(params.task.plant.dt))
        obs = fe.observation(env)
        fresh_obs, fresh = self.reset(params, key)
        new = state._replace(env=env, sums=sums)
        info = ForceJaxInfo(terminated, env.truncated, obs, row, env.cost)
        return (
            jnp.where(done, fresh_obs, obs),
            _select(done, fresh, new),
            reward,
            done,
            info,
        )


def make_env(
    task: Any = None,
    control_period: float = 0.02,
    torque_scale: tuple[float, float] | None = None,
    reward: str = "survival",
    stiffness_range: tuple[float, float] | None = None,
    force_draw: tuple[float, float, int, float] | None = None,
    distribution: dist.Distribution | None = None,
    **task_fields: Any,
) -> ForceTrackingJaxEnv:
    """The env of ``gymnasium.make("armrl/ForceTracking-v0", task=..., control_period=...,
    torque_scale=..., reward=..., **task_fields)`` (no base controller), in functional form
    (``torque_scale`` none: ``armrl.envs.force_tracking.default_torque_scale``)."""
    func_env = ForceTrackingFuncEnv(
        task, control_period, torque_scale, "none", reward, **task_fields
    )
    return ForceTrackingJaxEnv(func_env, stiffness_range, force_draw, distribution)
