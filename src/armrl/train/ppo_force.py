"""PPO on force tracking inside one compiled program: per seed, ``num_envs`` copies of the
gymnax-style force env (``armrl.envs.force_jax``) stepped under ``vmap`` in a ``lax.scan``
rollout of ``rollout_steps`` control blocks, then ``armrl.learn.ppo.update``; a chunk of updates
is one ``jit`` of a ``fori_loop``, ``vmap``ped over seeds, run through the engine
(``armrl.train.engine``: checkpoints between chunks, exact resume).

Per seed it records every finished trial's row (``armrl.train.blocks.trial_row``: survival [s],
mean |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction, end code), in the order the trials
end (the copies' trials interleave), and the env steps taken (all copies) when the first
successful trial ended. The budget is ``simulated_seconds`` of the seed's env time over all its
copies: updates = ceil(seconds / (control period x num_envs x rollout_steps)). It also keeps the
actor after each of the last ``RELAPSE_UPDATES`` updates (a ring), for the relapse check.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.envs.force_jax import ForceJaxState, ForceTrackingJaxEnv
from armrl.learn import ppo
from armrl.learn.networks import MLPParams
from armrl.tasks import force_blocks as fb
from armrl.train import blocks as bf
from armrl.train import engine, programs

N_METRICS = bf.N_METRICS
#: [updates] the relapse check runs the actor after each of the last this many updates: 20 of
#: force-ppo's 147 (820 of its 6,000 simulated s per seed), the share of the TD learner's run
#: that its window of 500 trials covers (``armrl.experiments.force.RELAPSE_WINDOW``)
RELAPSE_UPDATES = 20


class PPOSetup(NamedTuple):
    """What a run needs besides the seed (static)."""

    env: ForceTrackingJaxEnv
    params: fb.BlockTask  #: the nominal task
    learner: ppo.PPOConfig
    num_envs: int = 8  #: [-] env copies per seed
    rollout_steps: int = 256  #: [-] control blocks per copy per update
    max_trials: int = 3000  #: [-] trials recorded per seed

    @property
    def block_seconds(self) -> float:
        return self.env.period_steps * float(self.params.task.plant.dt)

    def updates(self, seconds: float) -> int:
        """Updates in a budget of ``seconds`` [s] of simulated time per seed."""
        per_update = self.block_seconds * self.num_envs * self.rollout_steps
        return max(1, math.ceil(seconds / per_update - 1e-9))


class PPOCarry(NamedTuple):
    learner: ppo.PPOState
    env: ForceJaxState  #: (num_envs,) batched
    obs: Array  #: (num_envs, n_obs)
    key: Array
    metrics: Array  #: (max_trials, N_METRICS)
    trial: Array  #: int32 trials finished
    steps: Array  #: int32 env steps taken, all copies
    first_success_steps: Array  #: int32 env steps when the first success ended (-1: none)
    first_success_trial: Array  #: int32 its trial index (-1: none)
    snapshots: MLPParams  #: the actor after update u in slot (u - 1) % RELAPSE_UPDATES


def init_carry(setup: PPOSetup, key: Array) -> PPOCarry:
    k_learner, k_env, k_run = jax.random.split(key, 3)
    learner = ppo.init(setup.learner, k_learner)
    keys = jax.random.split(k_env, setup.num_envs)
    obs, env = jax.vmap(lambda k: setup.env.reset(setup.params, k))(keys)
    none = jnp.asarray(-1, jnp.int32)
    actor = learner.params.actor
    snapshots = jax.tree.map(lambda w: jnp.zeros((RELAPSE_UPDATES, *w.shape), w.dtype), actor)
    return PPOCarry(
        learner,
        env,
        obs,
        k_run,
        jnp.zeros((setup.max_trials, N_METRICS), obs.dtype),
        jnp.zeros((), jnp.int32),
        jnp.zeros((), jnp.int32),
        none,
        none,
        snapshots,
    )


def _rollout_step(setup: PPOSetup, carry: PPOCarry, key: Array):
    k_act, k_env = jax.random.split(key)
    state = carry.learner
    acts = jax.vmap(lambda x, k: ppo.act(setup.learner, state, x, k))
    action, log_prob, value = acts(carry.obs, jax.random.split(k_act, setup.num_envs))
    steps = jax.vmap(lambda s, a, k: setup.env.step(setup.params, s, a, k))
    obs, env, reward, done, info = steps(carry.env, action, jax.random.split(k_env, setup.num_envs))
    transition = ppo.Transition(
        carry.obs, action, log_prob, value, reward, info.terminated, done, info.final_obs
    )
    # the trials that ended, in copy order, into the buffer
    index = carry.trial + jnp.cumsum(done, dtype=jnp.int32) - 1
    rows = info.trial_row.astype(carry.metrics.dtype)
    metrics = carry.metrics.at[jnp.where(done, index, setup.max_trials)].set(rows, mode="drop")
    trial = carry.trial + jnp.sum(done).astype(jnp.int32)
    steps_now = carry.steps + setup.num_envs
    passed = done & bf.passes(rows)
    first = jnp.argmax(passed)
    new_first = (carry.first_success_steps < 0) & jnp.any(passed)
    carry = carry._replace(
        env=env,
        obs=obs,
        metrics=metrics,
        trial=trial,
        steps=steps_now,
        first_success_steps=jnp.where(new_first, steps_now, carry.first_success_steps),
        first_success_trial=jnp.where(new_first, index[first], carry.first_success_trial),
    )
    return carry, transition


def train_update(setup: PPOSetup, carry: PPOCarry) -> PPOCarry:
    """One rollout of every copy and one PPO update of one seed (vmap this over seeds)."""
    key, k_roll, k_update = jax.random.split(carry.key, 3)
    carry, rollout = jax.lax.scan(
        lambda c, k: _rollout_step(setup, c, k),
        carry,
        jax.random.split(k_roll, setup.rollout_steps),
    )
    learner, _ = ppo.update(setup.learner, carry.learner, rollout, k_update)
    slot = (learner.updates - 1) % RELAPSE_UPDATES
    snapshots = jax.tree.map(lambda s, w: s.at[slot].set(w), carry.snapshots, learner.params.actor)
    return carry._replace(learner=learner, key=key, snapshots=snapshots)


def train_chunk(setup: PPOSetup, carry: PPOCarry, updates: int) -> PPOCarry:
    """``updates`` updates of one seed."""
    return jax.lax.fori_loop(0, updates, lambda _, c: train_update(setup, c), carry)


def deterministic_trial(setup: PPOSetup, actor, params: fb.BlockTask | None = None) -> Array:
    """One trial of the mean action on ``params`` (default: the nominal task; no draws), no
    learning: its ``N_METRICS`` row, ended or not."""
    env = ForceTrackingJaxEnv(setup.env.func_env)
    params = setup.params if params is None else params
    obs, state = env.reset(params, jax.random.key(0))
    row = jnp.zeros(N_METRICS, obs.dtype)

    def body(_, c):
        obs, state, row, over = c
        action = ppo.policy_mean(actor, obs)
        nxt_obs, nxt, _, done, info = env.step(params, state, action, jax.random.key(0))
        keep = over
        row = jnp.where(keep, row, info.trial_row.astype(row.dtype))
        state = jax.tree.map(lambda a, b: jnp.where(keep | done, b, a), nxt, state)
        obs = jnp.where(keep | done, obs, nxt_obs)
        return obs, state, row, over | done

    _, _, row, _ = jax.lax.fori_loop(
        0, env.episode_blocks, body, (obs, state, row, jnp.zeros((), bool))
    )
    return row


def train(
    setup: PPOSetup,
    seeds: list[int],
    seconds: float,
    label: str,
    progress: bool,
    checkpoint: Path | None = None,
    run_id: str = "",
    chunk_updates: int = 10,
) -> PPOCarry:
    """PPO on every seed for ``seconds`` of simulated time per seed, in chunks of
    ``chunk_updates`` updates (checkpointed after each where ``checkpoint`` is given); returns
    the final carry (batched over seeds)."""
    from armrl.progress import Progress

    total = setup.updates(seconds)
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    init = programs.program(
        setup, "init", lambda: jax.jit(jax.vmap(lambda k: init_carry(setup, k)))
    )
    carry = init(keys)
    bar = Progress(total, "updates", label) if progress else None

    def chunk_of(n: int):
        return programs.program(
            setup, ("chunk", n), lambda: jax.jit(jax.vmap(lambda c: train_chunk(setup, c, n)))
        )

    def report(carry, host, done):
        if bar is not None:
            trials = np.asarray(carry.trial)
            bar(done, f"trials {int(trials.min())}-{int(trials.max())}")

    carry, _, _ = engine.run(
        carry,
        engine.fixed_chunks(chunk_of, total, min(chunk_updates, total)),
        lambda carry, done: done >= total,
        checkpoint=checkpoint,
        run_id=run_id,
        progress=report,
    )
    return carry


def relapse_actors(carry: PPOCarry):
    """The snapshot actors of a carry batched over seeds, flattened to one batch (seed-major,
    ``RELAPSE_UPDATES`` per seed), and how many slots of each seed hold an actor."""
    filled = min(int(np.asarray(carry.learner.updates).min()), RELAPSE_UPDATES)
    flat = jax.tree.map(lambda s: s.reshape(-1, *s.shape[2:]), carry.snapshots)
    return flat, filled


def judge(setup: PPOSetup, actors, params: fb.BlockTask | None = None) -> np.ndarray:
    """Deterministic trials of a batch of actors on ``params`` (default: the nominal task),
    one compiled function per setup, the surface an argument."""

    def build():
        def trial(actor, surface):
            p = setup.params.task
            on = setup.params._replace(task=p._replace(plant=p.plant.replace(surface=surface)))
            return deterministic_trial(setup, actor, on)

        return jax.jit(jax.vmap(trial, in_axes=(0, None)))

    params = setup.params if params is None else params
    return np.asarray(programs.program(setup, "judge", build)(actors, params.task.plant.surface))
