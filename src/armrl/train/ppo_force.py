"""PPO on force tracking inside one compiled program: per seed, ``num_envs`` copies of the
gymnax-style force env (``armrl.envs.force_jax``) stepped under ``vmap`` in a ``lax.scan``
rollout of ``rollout_steps`` control blocks, then ``armrl.learn.ppo.update``; a chunk of updates
is one ``jit`` of a ``fori_loop``, ``vmap``ped over seeds, run through the compiled-learner
driver (``armrl.train.compiled``: ``LOOP``; checkpoints between chunks, exact resume).

Per seed it records every finished trial's row (``armrl.train.blocks.trial_row``: survival [s],
mean |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction, end code), in the order the trials
end (the copies' trials interleave), and the env steps taken (all copies) when the first
successful trial ended. The budget is ``simulated_seconds`` of the seed's env time over all its
copies: updates = ceil(seconds / (control period x num_envs x rollout_steps)). It also keeps the
actor after each of the last ``RELAPSE_UPDATES`` updates (a ring), for the relapse check and
the ``final_policy`` rule (``armrl.experiments.compiled_force``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.envs.force_jax import ForceJaxState, ForceTrackingJaxEnv
from armrl.learn import ppo
from armrl.learn.networks import MLPParams
from armrl.tasks import force_blocks as fb
from armrl.train import compiled

N_METRICS = compiled.N_METRICS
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

    block_seconds = property(compiled.block_seconds)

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
    carry = carry._replace(
        env=env, obs=obs, **compiled.record_trials(setup, carry, done, info.trial_row)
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


#: The loop ``armrl.train.compiled.train`` runs: one unit is one update.
LOOP = compiled.CompiledLoop(init_carry, train_chunk, lambda setup, s: setup.updates(s), "updates")


def snapshot_actors(carry: PPOCarry):
    """The actor snapshots of a carry batched over seeds, flattened to one batch (seed-major,
    ``RELAPSE_UPDATES`` slots per seed), and per seed and slot the update the actor was taken
    after (0: an empty slot)."""
    flat = jax.tree.map(lambda s: s.reshape(-1, *s.shape[2:]), carry.snapshots)
    done = np.asarray(carry.learner.updates).reshape(-1, 1)
    slot = np.arange(RELAPSE_UPDATES)[None, :]
    # slot s holds the latest update u <= done with (u - 1) % RELAPSE_UPDATES == s
    taken = done - (done - 1 - slot) % RELAPSE_UPDATES
    return flat, np.where(taken >= 1, taken, 0)
