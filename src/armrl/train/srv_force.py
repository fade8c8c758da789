"""The paper's SRV learner (Sec. 3) on the force-tracking task (Sec. 4), vmapped over seeds.

Training is a host loop over compiled chunks of ``chunk_steps`` control periods; one chunk is a
loop over periods of a step vmapped over a group of seeds, compiled as one function
(``armrl.xla``); the groups run concurrently on the CPU's devices (``run_grouped``). The carry
holds only the running sums of the current trial; each finished trial is emitted as an output
and streamed to the host between chunks, so the compiled step does not grow with the number of
trials.
A trial ends on failure (r = 1, contact loss where on, a plant failure) or after
``trial_steps``; the arm then resets to theta0 and the learned weights carry over.

The learner is the SRV agent of ``armrl.agents`` (``srv_stream_agent``). Randomness is
counter-based: the exploration noise (and the null control's sign) of period n of a seed is
drawn from ``fold_in(key, n)``, a whole chunk in one batched operation, and handed to the
agent's ``act`` (and ``update``) in place of a key. To draw the paper's figures without storing
every trace, the weights and the period index at the start of the best trial (longest survival,
ties: earliest) and of the last trial are kept; the trial is then replayed exactly (same
weights, same draws: same numbers) with its trace recorded.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.flatten_util import ravel_pytree

from armrl import agents
from armrl.learn import srv
from armrl.learn.networks import MLPParams
from armrl.tasks import force_tracking as ft
from armrl.train import engine
from armrl.train.engine import SEEDS_PER_GROUP, device_groups, run_grouped, seed_groups


class TrialMetrics(NamedTuple):
    """Sums over one trial, as collected on the host (arrays over trials)."""

    steps: Array  #: [-] control periods survived
    abs_force_error: Array  #: [N·steps] Σ |F - Fd|
    abs_speed_error: Array  #: [cm/s·steps] Σ |V - Vd|
    contact_steps: Array  #: [-] periods with F > 0
    reason: Array  #: int32 ``TrialEnd``


class Snapshot(NamedTuple):
    """What a trial needs to be replayed: the weights and momentum at its start, packed in one
    vector (selecting one array per period is far cheaper than selecting each leaf), and the
    key. The SRV's last-step fields are rewritten by ``act`` before ``update`` reads them."""

    weights: Array
    key: Array  #: the seed's stream key
    step: Array  #: index of the trial's first period in the seed's stream


def _learned(learner: srv.SRVState) -> tuple[MLPParams, MLPParams, MLPParams]:
    return learner.actor, learner.critic, learner.critic_step


def _snapshot(learner: srv.SRVState, key: Array, step: Array) -> Snapshot:
    return Snapshot(ravel_pytree(_learned(learner))[0], key, step)


def draws(config: srv.SRVConfig, key: Array, steps: Array) -> tuple[Array, Array]:
    """``srv.counter_draw`` for the periods ``steps``, in one batched operation."""
    return jax.vmap(lambda n: srv.counter_draw(config, key, n))(steps)


def restore(config: srv.SRVConfig, snap: Snapshot) -> srv.SRVState:
    """The learner state a snapshot was taken from (up to the last-step fields)."""
    template = srv.init(config, jax.random.key(0))
    actor, critic, critic_step = ravel_pytree(_learned(template))[1](snap.weights)
    return srv.from_weights(config, actor, critic, critic_step)


class TrainCarry(NamedTuple):
    task: ft.TaskState
    obs: Array  #: the task's observation of ``task`` (carried: ft.step already computes it)
    learner: srv.SRVState
    key: Array  #: the seed's stream key (constant)
    step: Array  #: uint32 periods run so far (the stream position)
    trial: Array  #: int32 index of the running trial
    step_in_trial: Array  #: int32
    running: Array  #: sums of the running trial: steps, |eF|, |eV|, contact steps
    trial_start: Snapshot  #: learner and key at the start of the running trial
    best: Snapshot
    best_steps: Array
    last: Snapshot  #: start of the most recent finished trial


def _zero_metrics() -> Array:
    """Running sums of a trial, packed (one array per period is cheaper than five)."""
    return jnp.zeros(len(TrialMetrics._fields) - 1)


def init_carry(task: ft.ForceTrackingParams, config: srv.SRVConfig, key: Array) -> TrainCarry:
    k_init, k_run = jax.random.split(key)
    learner = srv.init(config, k_init)
    task_state, obs = ft.reset(task)
    snap = _snapshot(learner, k_run, jnp.uint32(0))
    return TrainCarry(
        task_state,
        obs,
        learner,
        k_run,
        jnp.uint32(0),
        jnp.int32(0),
        jnp.int32(0),
        _zero_metrics(),
        snap,
        snap,
        jnp.int32(-1),
        snap,
    )


def _select(flag: Array, a, b):
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), a, b)


def learning_step(
    task: ft.ForceTrackingParams,
    config: srv.SRVConfig,
    task_state: ft.TaskState,
    obs: Array,
    learner: srv.SRVState,
    noise: Array,
    sign: Array,
) -> tuple[ft.TaskState, Array, srv.SRVState, Array, ft.StepInfo]:
    """One control period of the paper's loop: act on x(k), step the task, learn from r(k+1)
    (the SRV agent, its draws ``noise`` and ``sign`` of the period given)."""
    agent = agents.srv_stream_agent(config)
    action, learner = agent.act(learner, obs, noise, True)
    task_state, obs, cost, failed, info = ft.step(task, task_state, action)
    learner = agent.update(learner, agents.Outcome(cost), sign)
    return task_state, obs, learner, failed, info


#: SRVConfig fields passed to the compiled chunk as values, so changing them does not recompile.
TRACED_FIELDS = ("alpha", "beta", "momentum", "sigma_scale", "sigma_floor")


def traced_values(config: srv.SRVConfig) -> dict[str, Array]:
    return {
        name: jnp.asarray(getattr(config, name), jnp.result_type(float)) for name in TRACED_FIELDS
    }


def make_chunk(
    config: srv.SRVConfig, chunk_steps: int
) -> Callable[..., tuple[TrainCarry, tuple[Array, Array]]]:
    """A jitted ``chunk(carry, task, hyper, n_trials, trial_steps)`` advancing every seed (the
    carry's leading axis) by ``chunk_steps`` periods; returns the new carry and, per seed and
    step, (did a counted trial end here, that trial's sums).

    Two nested loops: the inner one runs periods of a step ``vmap``ped over seeds until some
    seed's trial ends (or the chunk does); the outer one then copies the end-of-trial snapshots
    (three weight vectors per seed) and starts the inner loop again. The copies cost about
    15% of a period when done every period, and a ``lax.cond`` in the period about 10%; here
    they run once per trial end.

    The task, the learning constants ``hyper`` (``traced_values(config)``), the trial count and
    the trial length are arguments, not constants: one compilation serves every stiffness,
    seed and learning rate. Only the network shapes and the null-control switch are static.
    """

    def chunk(carry, task, hyper, n_trials, trial_steps):
        cfg = config._replace(**hyper)
        reset_state, reset_obs = ft.reset(task)
        period = jax.vmap(
            functools.partial(_period, task, cfg, reset_state, reset_obs, n_trials, trial_steps)
        )
        offsets = jnp.arange(chunk_steps, dtype=jnp.uint32)
        noise = jax.vmap(lambda key, step: draws(cfg, key, step + offsets))(carry.key, carry.step)
        n_seeds = carry.trial.shape[0]
        outputs = (
            jnp.zeros((n_seeds, chunk_steps), bool),
            jnp.zeros((n_seeds, chunk_steps, len(TrialMetrics._fields)), carry.running.dtype),
        )
        no_end = (jnp.zeros(n_seeds, bool),) * 3

        def until_a_trial_ends(state):
            t, _, _, flags = state
            return (t < chunk_steps) & ~jnp.any(flags[0])

        def one_period(state):
            t, c, outputs, _ = state
            c, flags, out = period(c, jax.tree.map(lambda x: x[:, t], noise))
            outputs = jax.tree.map(lambda b, o: b.at[:, t].set(o), outputs, out)
            return t + 1, c, outputs, flags

        def to_next_trial_end(state):
            t, c, outputs = state
            t, c, outputs, flags = jax.lax.while_loop(
                until_a_trial_ends, one_period, (t, c, outputs, no_end)
            )
            return t, jax.vmap(_take_snapshots)(c, flags), outputs

        _, carry, outputs = jax.lax.while_loop(
            lambda state: state[0] < chunk_steps, to_next_trial_end, (0, carry, outputs)
        )
        return carry, outputs

    return jax.jit(chunk)


def _period(task, config, reset_state, reset_obs, n_trials, trial_steps, c: TrainCarry, draw):
    """One period of one seed: learn, account the trial, reset on its end. Returns the carry
    (snapshots not yet taken), the flags (trial ended, ended as the best so far, counted) for
    ``_take_snapshots``, and the step's output (counted, the trial's sums)."""
    active = c.trial < n_trials
    task_state, obs, learner, failed, info = learning_step(
        task, config, c.task, c.obs, c.learner, *draw
    )
    step = c.step + jnp.uint32(1)
    step_in_trial = c.step_in_trial + 1
    timeout = step_in_trial >= trial_steps
    end = failed | timeout
    i = c.trial
    reason = jnp.where(failed, info.reason, ft.TrialEnd.TIMEOUT)
    sums = c.running + jnp.stack(
        [
            jnp.ones_like(info.force),
            jnp.abs(info.force - task.desired_force),
            jnp.abs(info.speed - task.desired_speed),
            (info.force > 0).astype(info.force.dtype),
        ]
    )
    finished = jnp.concatenate([sums, reason.astype(sums.dtype)[None]])
    # Seeds past n_trials keep running (cheaper than masking the whole carry every step);
    # their trials are not emitted and do not touch the best/last snapshots.
    counted = end & active
    better = counted & (step_in_trial > c.best_steps)
    new = c._replace(
        task=_select(end, reset_state, task_state),
        obs=jnp.where(end, reset_obs, obs),
        learner=learner,
        step=step,
        trial=jnp.where(end, i + 1, i).astype(jnp.int32),
        step_in_trial=jnp.where(end, 0, step_in_trial).astype(jnp.int32),
        running=jnp.where(end, 0.0, sums),
        best_steps=jnp.where(better, step_in_trial, c.best_steps).astype(jnp.int32),
    )
    return new, (end, better, counted), (counted, finished)


def _take_snapshots(c: TrainCarry, flags: tuple[Array, Array, Array]) -> TrainCarry:
    """The best and last trial take the start snapshot of the trial that just ended; a new
    trial's start snapshot is the learner after this period's update."""
    end, better, counted = flags
    return c._replace(
        trial_start=_select(end, _snapshot(c.learner, c.key, c.step), c.trial_start),
        best=_select(better, c.trial_start, c.best),
        last=_select(counted, c.trial_start, c.last),
    )


class TrialTrace(NamedTuple):
    t: Array  #: [s]
    force: Array  #: [N]
    speed: Array  #: [cm/s]
    q: Array  #: [rad]
    steps: Array  #: [-] periods the trial lasted


def replay_trial(
    task: ft.ForceTrackingParams, config: srv.SRVConfig, snap: Snapshot, trial_steps: int
) -> TrialTrace:
    """Re-run one trial from its start snapshot, recording the trace (exactly the training run:
    the same weights, draws and updates)."""

    def body(c, draw):
        task_state, obs, learner, done, n = c
        new_task, new_obs, new_learner, failed, info = learning_step(
            task, config, task_state, obs, learner, *draw
        )
        keep = ~done
        c = (
            _select(keep, new_task, task_state),
            jnp.where(keep, new_obs, obs),
            _select(keep, new_learner, learner),
            done | failed,
            n + keep.astype(jnp.int32),
        )
        return c, (info.force, info.speed, new_task.plant.q)

    start, start_obs = ft.reset(task)
    learner = restore(config, snap)
    carry = (start, start_obs, learner, jnp.bool_(False), jnp.int32(0))
    stream = draws(config, snap.key, snap.step + jnp.arange(trial_steps, dtype=jnp.uint32))
    (*_, n), (force, speed, q) = jax.lax.scan(body, carry, stream)
    t = (jnp.arange(trial_steps) + 1) * task.plant.dt
    return TrialTrace(t, force, speed, q, n)


def train(
    task: ft.ForceTrackingParams,
    config: srv.SRVConfig,
    seeds: list[int],
    n_trials: int,
    trial_steps: int = 10_000,
    chunk_steps: int = 20_000,
    progress: Callable[[int, str], None] | None = None,
    checkpoint: Path | None = None,
    run_id: str = "",
    group_size: int = SEEDS_PER_GROUP,
) -> tuple[TrainCarry, TrialMetrics]:
    """Train every seed until it has finished ``n_trials`` trials.

    Seeds are trained in ``seed_groups`` of at most ``group_size``, all through one compiled
    chunk (compiled once per device, ``run_grouped``).

    With ``checkpoint``, the state is written there (atomically) after every chunk, and a run
    finding a checkpoint there continues from it: the numbers are exactly those of an
    uninterrupted run, since chunks are cut at fixed period counts and all randomness is
    counter-based. Returns the batched carry and the per-trial metrics as numpy arrays, shape
    (seeds, n_trials).
    """
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    carry = jax.vmap(lambda k: init_carry(task, config, k))(keys)
    chunk = make_chunk(config, chunk_steps)
    # On the CPU narrow groups run fastest; on accelerators one wide group per device.
    index = device_groups(len(seeds))
    if index is None:
        index = seed_groups(len(seeds), group_size)
    hyper = traced_values(config)

    def advance(carry, done):
        carry, outputs = run_grouped(chunk, carry, index, task, hyper, n_trials, trial_steps)
        return carry, outputs, chunk_steps

    def collect(rows_per_seed, outputs):
        ended, sums = (np.asarray(x) for x in outputs)
        rows = sums.astype(np.float64)  # (seeds, chunk_steps, 5)
        return [np.concatenate([r, rows[i][ended[i]]]) for i, r in enumerate(rows_per_seed)]

    def report(carry, rows_per_seed, done):
        if progress is not None:
            recent = [
                r[-50:, 0].mean() * float(task.plant.dt) if r.size else 0.0 for r in rows_per_seed
            ]
            progress(
                min(int(jnp.min(carry.trial)), n_trials),
                f"median survival (last 50 trials) {np.median(recent):.2f} s, "
                f"{done * task.plant.dt:.0f} s simulated per seed",
            )

    carry, collected, _ = engine.run(
        carry,
        advance,
        lambda carry, done: int(jnp.min(carry.trial)) >= n_trials,
        host=[np.zeros((0, len(TrialMetrics._fields)))] * len(seeds),
        collect=collect,
        checkpoint=checkpoint,
        run_id=run_id,
        progress=report,
    )
    table = np.stack([c[:n_trials] for c in collected])
    metrics = TrialMetrics(*(table[..., j] for j in range(4)), table[..., 4].astype(np.int32))
    return carry, metrics


def checkpoint_template(carry: TrainCarry) -> tuple[TrainCarry, list[np.ndarray]]:
    """The structure a training checkpoint holds: the batched carry and the finished trials'
    metric rows per seed."""
    return carry, [np.zeros((0, len(TrialMetrics._fields)))] * int(carry.trial.shape[0])
