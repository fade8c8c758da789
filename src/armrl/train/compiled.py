"""The driver every learner trained inside one compiled program runs through (PPO,
``armrl.train.ppo_force``; SAC, ``armrl.train.sac_force``), and what their loops share: the
trial records, the deterministic trial and the judge.

A learner plugs in with a ``CompiledLoop``: ``init_carry(setup, key)`` the carry of one seed,
``train_chunk(setup, carry, n)`` n units (PPO: updates; SAC: iterations) of one seed, and
``units(setup, seconds)`` the units in a budget of simulated seconds per seed. ``train`` runs the
loop on every seed: ``init_carry`` and chunks of ``train_chunk`` are each one ``jit`` of a
``vmap`` over seeds, run through the engine (``armrl.train.engine``: checkpoints between
chunks, exact resume); with ``seeds_per_group`` the seeds run in equal groups, concurrently on
JAX's devices (one per CPU core).

The setup (static) meets ``CompiledSetup``: the env (``armrl.envs.force_jax``), the nominal task,
the env copies per seed and the trials recorded per seed. The carry holds the trial records
``metrics``, ``trial``, ``steps``, ``first_success_steps`` and ``first_success_trial``
(``record_trials`` writes them).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.envs.force_jax import ForceTrackingJaxEnv
from armrl.learn import ppo
from armrl.tasks import force_blocks as fb
from armrl.train import blocks as bf
from armrl.train import engine, programs

N_METRICS = bf.N_METRICS


class CompiledSetup(Protocol):
    """What the driver and the judge read of a learner's setup."""

    env: ForceTrackingJaxEnv
    params: fb.BlockTask  #: the nominal task
    num_envs: int  #: [-] env copies per seed
    max_trials: int  #: [-] trials recorded per seed

    @property
    def block_seconds(self) -> float: ...


class CompiledLoop(NamedTuple):
    """A learner's loop (see the module docstring); ``unit``: the name of its unit."""

    init_carry: Callable[[Any, Array], Any]
    train_chunk: Callable[[Any, Any, int], Any]
    units: Callable[[Any, float], int]
    unit: str


def block_seconds(setup: CompiledSetup) -> float:
    """[s] one control block of the setup's env."""
    return setup.env.period_steps * float(setup.params.task.plant.dt)


def record_trials(setup: CompiledSetup, carry, done: Array, trial_row: Array) -> dict[str, Array]:
    """The carry's trial records after one step of every copy: the rows of the trials that
    ended (``done``, ``trial_row`` per copy) appended in copy order, the steps counted, and the
    env steps (all copies) and trial index of the first successful trial kept once it ends.
    Returns the fields to ``_replace``."""
    index = carry.trial + jnp.cumsum(done, dtype=jnp.int32) - 1
    rows = trial_row.astype(carry.metrics.dtype)
    metrics = carry.metrics.at[jnp.where(done, index, setup.max_trials)].set(rows, mode="drop")
    trial = carry.trial + jnp.sum(done).astype(jnp.int32)
    steps_now = carry.steps + setup.num_envs
    passed = done & bf.passes(rows)
    first = jnp.argmax(passed)
    new_first = (carry.first_success_steps < 0) & jnp.any(passed)
    return {
        "metrics": metrics,
        "trial": trial,
        "steps": steps_now,
        "first_success_steps": jnp.where(new_first, steps_now, carry.first_success_steps),
        "first_success_trial": jnp.where(new_first, index[first], carry.first_success_trial),
    }


def train(
    loop: CompiledLoop,
    setup: CompiledSetup,
    seeds: list[int],
    seconds: float,
    label: str,
    progress: bool,
    checkpoint: Path | None = None,
    run_id: str = "",
    chunk: int = 10,
    seeds_per_group: int = 0,
):
    """``loop`` on every seed for ``seconds`` of simulated time per seed, in chunks of
    ``chunk`` units (checkpointed after each where ``checkpoint`` is given); returns the final
    carry (batched over seeds). The numbers do not depend on ``chunk``.

    ``seeds_per_group`` > 0 cuts the seeds into equal groups of at most that many
    (``engine.seed_groups``), each chunk run group by group, concurrently on JAX's devices
    (``engine.run_grouped``; ``armrl.xla`` gives the CPU one per core); 0 runs them as one
    group. A seed's numbers depend on its group's size, never on the machine."""
    total = loop.units(setup, seconds)
    index = seed_index(len(seeds), seeds_per_group)

    def chunk_of(n: int):
        program = chunk_program(loop, setup, n)
        return lambda carry: engine.run_grouped(program, carry, index)

    return engine.train_seeds(
        setup,
        loop.init_carry,
        chunk_of,
        seeds,
        total,
        chunk,
        unit=loop.unit,
        label=label,
        progress=progress,
        checkpoint=checkpoint,
        run_id=run_id,
    )


def seed_index(n_seeds: int, seeds_per_group: int = 0) -> np.ndarray:
    """The seed positions of each group (``engine.seed_groups``) for ``seeds_per_group`` > 0,
    one group of all ``n_seeds`` for 0."""
    return engine.seed_groups(n_seeds, seeds_per_group or n_seeds)


def chunk_program(loop: CompiledLoop, setup: CompiledSetup, n: int):
    """The compiled n-unit chunk of ``loop``, vmapped over a batch of seeds (one per setup and
    length)."""
    return programs.program(
        setup, ("chunk", n), lambda: jax.jit(jax.vmap(lambda c: loop.train_chunk(setup, c, n)))
    )


def deterministic_trial(setup: CompiledSetup, actor, params: fb.BlockTask | None = None) -> Array:
    """One trial of the deterministic action mu(x) = tanh(N_mu(x)) (``armrl.learn.ppo.
    policy_mean``, which is SAC's tanh(m(x)) too) on ``params`` (default: the nominal task; no
    draws), no learning: its ``N_METRICS`` row, ended or not."""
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


def judge(setup: CompiledSetup, actors, params: fb.BlockTask | None = None) -> np.ndarray:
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
