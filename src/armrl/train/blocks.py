"""armrl mode, force tracking: the TD actor-critic alone, and as a compensator on a
conventional force controller (the hybrid), trained over many trials of 10 s.

The whole run of one seed is a ``lax.scan`` over control blocks (``armrl.tasks.force_blocks``)
in compiled chunks, ``vmap``ped over seeds; trials reset inside the scan. Per trial it records
survival [s], mean |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction and the end reason (the
``armrl force-tracking`` schema), and every ``snapshot_every`` trials a copy of the actor, so the
relapse check (deterministic runs every 20 trials over the last 500) runs afterwards.

Two options depart from the one fresh Gaussian action per block of docs/paper-readings.md
("Force tracking, model-free"):

* ``noise_hold``: consecutive blocks share one standard normal draw eps, a = mu(x) + sigma eps,
  so short blocks decide often while the exploration keeps a longer block's spectrum
  (``force-td``: 5 ms blocks, each draw held for two).
* ``actor_substeps``: within one block the actor's mean is recomputed from the current features,
  the block's a - mu held (no preset uses it).

Success: a 10 s trial with mean |F - Fd| <= 0.1 N and mean
|V - Vd| <= 0.5 cm/s, contact-loss failure on; on an arm from a file, 10% of its Fd and Vd
(``ForceSetup.success``, ``armrl.tasks.force_tracking.success_for``).

An arm from a file (``[task.arm] model``) runs the same loop on its ``armrl.sim.arm_plant``
plant (``ForceSetup.plant``): the task-space controller as the base, the action a tip force
along n and t through J^T, the inputs in the contact frame (``armrl.tasks.force_blocks``).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl import agents
from armrl.errors import ConfigError
from armrl.learn import td
from armrl.sim import plants
from armrl.sim.surfaces import Bore, Line, place_bore, place_disc, place_line, start_tip
from armrl.tasks import distribution as dist
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft
from armrl.tasks import profile
from armrl.train import engine, programs

FORCE_OK_N = ft.SUCCESS.force_error  #: [N] success threshold on the trial's mean |F - Fd|
SPEED_OK_CM_S = ft.SUCCESS.speed_error  #: [cm/s] success threshold on the trial's mean |V - Vd|
TRIAL_SECONDS = ft.SUCCESS.duration  #: [s]
N_METRICS = 5  #: survival_s, |eF|, |eV|, contact, reason
CHUNK_BLOCKS = 50_000  #: control blocks per compiled chunk (progress is reported between)


class ForceSetup(NamedTuple):
    """What a run needs besides the seed (static where it shapes the computation)."""

    task: fb.BlockTask
    learner: td.TDConfig
    period_steps: int = 20  #: physics steps per control block (20 ms)
    max_trials: int = 3000  #: size of the per-trial buffer (later trials are not recorded)
    snapshot_every: int = 20  #: trials between actor snapshots
    stiffness_range: tuple[float, float] | None = None  #: [N/m] per-trial k, log-uniform
    anneal_force_error: float = FORCE_OK_N  #: [N] a 10 s trial this precise counts for annealing
    actor_substeps: int = 1  #: actor means per block, the block's exploration noise held
    noise_hold: int = 1  #: blocks that share one exploration draw (from each trial's start)
    force_draw: tuple[float, float, int, float] | None = None  #: per-trial stepped Fd: [N] low,
    #: high, levels, [s] min hold (``profile.random_steps``); none: the task's Fd
    #: each trial's task drawn from this (``armrl.tasks.distribution``); none: the task's
    distribution: dist.Distribution | None = None
    #: the task's plant as armrl simulates it (``fb.plant_interface``)
    plant: plants.PlantInterface = plants.SIMULATED
    #: what a successful trial is (``ft.success_for`` the task's set points on a file arm)
    success: ft.SuccessCriterion = ft.SUCCESS

    @property
    def trial_blocks(self) -> int:
        return round(TRIAL_SECONDS / (self.period_steps * float(self.task.task.plant.dt)))


class RunCarry(NamedTuple):
    block: fb.BlockState
    feats: Array
    learner: td.TDState
    blocks_in_trial: Array  #: int32
    sums: Array  #: live-step-weighted |eF|, |eV|, contact, live steps over the trial
    trial: Array  #: int32 trials finished
    metrics: Array  #: (max_trials, N_METRICS)
    snapshots: td.MLPParams  #: actor copies, leading axis max_trials // snapshot_every + 1
    key: Array
    stiffness: Array  #: [N/m] this trial's surface stiffness (randomised runs)
    profile: profile.Profile | None = None  #: this trial's drawn Fd profile (``force_draw``)
    drawn: dist.Draw | None = None  #: this trial's drawn task values (``distribution``)


def make_setup(
    base: str = "none",
    task: ft.ForceTrackingParams | None = None,
    learner: td.TDConfig | None = None,
    period: float = 0.02,
    max_trials: int = 3000,
    force_rate_scale: float = 20.0,
    stiffness_range: tuple[float, float] | None = None,
    anneal_force_error: float = FORCE_OK_N,
    tip_force_action: bool = False,
    force_rate_asinh: bool = False,
    time_feature: float = 0.0,
    actor_substeps: int = 1,
    noise_hold: int = 1,
    set_point_lookahead: float = 0.0,
    force_draw: tuple[float, float, int, float] | None = None,
    distribution: dist.Distribution | None = None,
    contact_frame: bool = False,
    gain_action: bool = False,
    base_gains: dict[str, float] | None = None,
    speed_integral: bool = False,
) -> ForceSetup:
    """The run of one task (default: ``ft.make_params`` at 100 N/m with contact loss after
    0.1 s; ``armrl.config.ForceTask.params`` builds it from a config's ``[task]``), or of a
    task drawn per trial from ``distribution`` around it (``armrl.tasks.distribution``);
    ``contact_frame``: the learner's inputs in the contact frame (always on an arm from a
    file); ``gain_action``: the action schedules the base's force-loop gains
    (``armrl.control.force.scheduled``); ``base_gains``: the base's gains where not its
    design's."""
    if task is None:
        task = ft.make_params(contact_loss_grace=0.1)
    if distribution is not None:
        if stiffness_range is not None or force_draw is not None:
            raise ConfigError("train_distribution", "set", "draws k and Fd itself: one draw")
        task = dist.with_models(task, distribution)
    file_arm = fb.is_file_arm(task)
    if file_arm:
        _file_arm_options(base, stiffness_range, force_draw, distribution)
    bt = fb.block_task(
        base,
        task,
        force_rate_scale,
        tip_force_action,
        force_rate_asinh,
        time_feature,
        set_point_lookahead,
        contact_frame,
        gain_action,
        base_gains,
        speed_integral,
    )
    steps = max(1, round(period / float(task.plant.dt)))
    if noise_hold < 1:
        raise ConfigError("noise_hold", noise_hold, "must be >= 1")
    if actor_substeps < 1 or steps % actor_substeps:
        raise ConfigError(
            "actor_substeps", actor_substeps, f"must divide the block's {steps} physics steps"
        )
    return ForceSetup(
        bt,
        learner or td.TDConfig(),
        steps,
        max_trials,
        stiffness_range=stiffness_range,
        anneal_force_error=anneal_force_error,
        actor_substeps=actor_substeps,
        noise_hold=noise_hold,
        force_draw=force_draw,
        distribution=distribution,
        plant=fb.plant_interface(task),
        success=ft.success_for(task.desired_force, task.desired_speed) if file_arm else ft.SUCCESS,
    )


def _file_arm_options(base, stiffness_range, force_draw, distribution) -> None:
    """An arm from a file learns on the task-space controller (or, ``base = "none"``, its
    servo layer alone), its actions tip forces and its inputs in the contact frame, at the
    task's own stiffness and set points."""
    if base not in fb.BASES:
        raise ConfigError("base", base, f"allowed: {', '.join(fb.BASES)}")
    for name, value in (
        ("train_stiffness_range", stiffness_range),
        ("train_desired_force", force_draw),
        ("train_distribution", distribution),
    ):
        if value is not None:
            raise ConfigError(name, "set", "an arm from a file trains on its task as given")


def with_stiffness(bt: fb.BlockTask, stiffness: Array) -> fb.BlockTask:
    """The same task with the surface re-placed for another stiffness (tip Fd/k inside)."""
    p = bt.task
    tip = start_tip(p.plant.arm, p.q0)
    s = p.plant.surface
    if isinstance(s, Line):
        new = place_line(tip, s.normal, stiffness, p.desired_force, s.direction)
    elif isinstance(s, Bore):
        new = place_bore(tip, s.radius, stiffness, p.desired_force, s.direction)
    else:
        new = place_disc(tip, s.radius, stiffness, p.desired_force, s.direction)
    return bt._replace(task=p._replace(plant=p.plant.replace(surface=new)))


def draw_stiffness(
    bt: fb.BlockTask, stiffness_range: tuple[float, float] | None, key: Array
) -> Array:
    """A trial's surface stiffness [N/m]: log-uniform in ``stiffness_range``, or the task's
    own where there is none."""
    if stiffness_range is None:
        return jnp.asarray(bt.task.plant.surface.stiffness, float)
    return dist.draw_number(dist.Range(*stiffness_range, log=True), key)


def draw_force_profile(
    force_draw: tuple[float, float, int, float] | None, key: Array
) -> profile.Profile | None:
    """A trial's stepped Fd profile (``ForceSetup.force_draw``), or None where there is none."""
    if force_draw is None:
        return None
    low, high, levels, min_hold = force_draw
    steps = dist.SetPointDraw(low, high, ("steps",), levels, min_hold, duration=TRIAL_SECONDS)
    return dist.draw_set_point(steps, key)


def trial_task(
    bt: fb.BlockTask,
    stiffness_range: tuple[float, float] | None,
    stiffness: Array,
    drawn: profile.Profile | None = None,
) -> fb.BlockTask:
    """A trial's task: its stiffness where drawn (``stiffness_range`` given), and its drawn Fd
    profile (the surface then re-placed so the tip starts Fd(0)/k inside)."""
    if drawn is not None:
        start = profile.start_value(drawn)
        task = bt.task._replace(force_profile=drawn, desired_force=start)
        return with_stiffness(bt._replace(task=task), stiffness)
    if stiffness_range is None:
        return bt
    return with_stiffness(bt, stiffness)


def trial_row(sums: Array, reason: Array, dt: float) -> Array:
    """A trial's ``N_METRICS`` row from its live-step-weighted sums (|eF|, |eV|, contact, live
    steps) and its end code: survival [s], mean |F - Fd| [N], mean |V - Vd| [cm/s], contact
    fraction, reason."""
    steps = jnp.maximum(sums[3], 1.0)
    return jnp.stack(
        [
            sums[3] * dt,
            sums[0] / steps,
            sums[1] / steps,
            sums[2] / steps,
            reason.astype(sums.dtype),
        ]
    )


def _sample_stiffness(setup: ForceSetup, key: Array) -> Array:
    return draw_stiffness(setup.task, setup.stiffness_range, key)


def _sample_profile(setup: ForceSetup, key: Array) -> profile.Profile | None:
    return draw_force_profile(setup.force_draw, key)


def _sample_task(setup: ForceSetup, key: Array, salt: int) -> dist.Draw | None:
    """A trial's task values from ``fold_in(key, salt)`` (none: no distribution, no draw)."""
    if setup.distribution is None:
        return None
    return dist.draw(setup.distribution, jax.random.fold_in(key, salt))


def _task(setup: ForceSetup, stiffness: Array, drawn=None, values=None) -> fb.BlockTask:
    """The trial's task (``trial_task``; with a distribution, ``dist.trial_params``)."""
    if values is not None:
        return setup.task._replace(task=dist.trial_params(setup.task.task, values))
    return trial_task(setup.task, setup.stiffness_range, stiffness, drawn)


def _noise_key(setup: ForceSetup, key: Array, salt: int) -> Array | None:
    """``fold_in(key, salt)`` where the plant has a sensor or actuator model (each trial its
    own noise), else None (no draw: the program without them is unchanged)."""
    plant = setup.task.task.plant
    if getattr(plant, "sensor", None) is None and getattr(plant, "actuator", None) is None:
        return None
    return jax.random.fold_in(key, salt)


def init_carry(setup: ForceSetup, key: Array) -> RunCarry:
    k_learner, k_run = jax.random.split(key)
    learner = td.init(setup.learner, k_learner)
    stiffness = _sample_stiffness(setup, jax.random.fold_in(k_run, 1 << 20))
    drawn = _sample_profile(setup, jax.random.fold_in(k_run, 1 << 21))
    values = _sample_task(setup, k_run, 1 << 23)
    task = _task(setup, stiffness, drawn, values)
    block, feats = fb.reset(task, setup.plant, key=_noise_key(setup, k_run, 1 << 22))
    n_snap = setup.max_trials // setup.snapshot_every + 1
    snapshots = jax.tree.map(lambda w: jnp.zeros((n_snap, *w.shape), w.dtype), learner.actor)
    snapshots = jax.tree.map(lambda s, w: s.at[0].set(w), snapshots, learner.actor)
    return RunCarry(
        block,
        feats,
        learner,
        jnp.zeros((), jnp.int32),
        jnp.zeros(4),
        jnp.zeros((), jnp.int32),
        jnp.zeros((setup.max_trials, N_METRICS)),
        snapshots,
        k_run,
        stiffness,
        drawn,
        values,
    )


def _block(setup: ForceSetup, carry: RunCarry, learn: bool = True) -> RunCarry:
    cfg = setup.learner
    agent = agents.td_agent(cfg)
    key, k_act, k_learn = jax.random.split(carry.key, 3)
    eps = None
    if setup.noise_hold > 1:
        last = carry.learner
        held = (last.action - last.mu) / last.sigma
        fresh = jax.random.normal(k_act, held.shape, held.dtype)
        eps = jnp.where(carry.blocks_in_trial % setup.noise_hold == 0, fresh, held)
    action, learner = agent.act(carry.learner, carry.feats, k_act, True, eps)
    if not learn:
        action, _ = agent.act(carry.learner, carry.feats, k_act, False)
    task = _task(setup, carry.stiffness, carry.profile, carry.drawn)
    if setup.actor_substeps == 1:
        block, feats, cost, failed, info = fb.step(
            task, carry.block, action, setup.period_steps, setup.plant
        )
        score = None
    else:
        block, feats, cost, failed, info, score = _substep_block(
            setup, task, learner, carry.block, action, learn
        )
    blocks = carry.blocks_in_trial + 1
    timeout = (blocks >= setup.trial_blocks) & ~failed
    end = failed | timeout
    if learn:
        learner = agent.update(learner, agents.Outcome(cost, feats, failed, end, score), k_learn)
    else:
        learner = carry.learner
    live = info.live_steps
    sums = carry.sums + jnp.stack(
        [info.abs_force_error * live, info.abs_speed_error * live, info.contact * live, live]
    )
    row = trial_row(sums, info.reason, float(setup.task.task.plant.dt))
    trial = carry.trial
    metrics = _write_row(carry.metrics, trial, row, end)
    precise = timeout & setup.success._replace(force_error=setup.anneal_force_error).within(
        row[1], row[2]
    )
    signal = timeout if cfg.anneal_on == "survival" else precise  # the success test by default
    learner = _select(end, td.end_trial(cfg, learner, signal), learner)
    trial = trial + end.astype(jnp.int32)
    slot = trial // setup.snapshot_every
    take = end & (trial % setup.snapshot_every == 0)
    snapshots = jax.tree.map(
        lambda s, w: _write_row(s, slot, w, take), carry.snapshots, learner.actor
    )
    next_stiffness = jnp.where(
        end, _sample_stiffness(setup, jax.random.fold_in(k_learn, 7)), carry.stiffness
    )
    next_profile = carry.profile
    if carry.profile is not None:
        drawn = _sample_profile(setup, jax.random.fold_in(k_learn, 11))
        next_profile = _select(end, drawn, carry.profile)
    next_values = carry.drawn
    if carry.drawn is not None:
        next_values = _select(end, _sample_task(setup, k_learn, 17), carry.drawn)
    fresh, fresh_feats = fb.reset(
        _task(setup, next_stiffness, next_profile, next_values),
        setup.plant,
        key=_noise_key(setup, k_learn, 13),
    )
    block = _select(end, fresh, block)
    feats = jnp.where(end, fresh_feats, feats)
    return RunCarry(
        block,
        feats,
        learner,
        jnp.where(end, 0, blocks),
        jnp.where(end, 0.0, sums),
        trial,
        metrics,
        snapshots,
        key,
        next_stiffness,
        next_profile,
        next_values,
    )


def _substep_block(
    setup: ForceSetup,
    task: fb.BlockTask,
    learner: td.TDState,
    block: fb.BlockState,
    action: Array,
    learn: bool,
):
    """One control block in which the actor recomputes its mean ``actor_substeps`` times from
    the current features, the block's exploration noise a - mu held: faster feedback, the
    exploration and the critic's block as before. Departs from one action per block.

    Returns ``fb.step``'s tuple and the actor's eligibility increment, the sum over the
    sub-blocks of (dmu/dw)^T (a - mu) / sigma (each sub-block's mean moves toward its action).
    """
    cfg = setup.learner
    sub = setup.period_steps // setup.actor_substeps
    noise = (action - learner.mu) if learn else jnp.zeros_like(action)
    direction = noise / learner.sigma

    def sub_block(carry, action):
        block, x, failed, cost, sums, score, info = carry
        new, new_x, c, f, inf = fb.step(task, block, action, sub, setup.plant)
        live = ~failed
        inc = td.actor_score(cfg, learner.actor, x, jnp.where(live, direction, 0.0))
        score = inc if score is None else jax.tree.map(jnp.add, score, inc)
        block = _select(live, new, block)
        x = jnp.where(live, new_x, x)
        cost = cost + jnp.where(live, c, 1.0) * sub
        steps = jnp.where(live, inf.live_steps, 0.0)
        sums = sums + jnp.stack(
            [inf.abs_force_error * steps, inf.abs_speed_error * steps, inf.contact * steps, steps]
        )
        info = inf if info is None else _select(live, inf, info)
        return block, x, failed | f, cost, sums, score, info

    # The first sub-block takes the block's action; the others, in one scan (an unrolled loop
    # compiles the physics once per sub-block), the mean at their features plus the same noise.
    carry = sub_block(
        (block, learner.x, jnp.zeros((), bool), jnp.zeros(()), jnp.zeros(4), None, None), action
    )

    def later(carry, _):
        return sub_block(carry, td.policy_mean(cfg, learner.actor, carry[1]) + noise), None

    carry, _ = jax.lax.scan(later, carry, None, length=setup.actor_substeps - 1)
    block, x, failed, cost, sums, score, info = carry
    n = jnp.maximum(sums[3], 1.0)
    info = info._replace(
        abs_force_error=sums[0] / n,
        abs_speed_error=sums[1] / n,
        contact=sums[2] / n,
        live_steps=sums[3],
    )
    return block, x, cost / setup.period_steps, failed, info, score


def _select(cond: Array, a, b):
    """The pytree ``a`` where ``cond``, else ``b``."""
    return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)


def _write_row(buffer: Array, index: Array, value: Array, write: Array) -> Array:
    """``buffer[index] = value`` where ``write`` and the index fits; otherwise unchanged.

    Selects one row, not the whole buffer: a select over the buffer made every block cost
    O(max_trials).
    """
    at = jnp.minimum(index, buffer.shape[0] - 1)
    keep = write & (index < buffer.shape[0])
    return buffer.at[at].set(jnp.where(keep, value, buffer[at]))


def train_chunk(setup: ForceSetup, carry: RunCarry, blocks: int) -> RunCarry:
    """``blocks`` learning blocks of one seed (vmap this over seeds)."""
    return jax.lax.fori_loop(0, blocks, lambda _, c: _block(setup, c), carry)


def deterministic_trial(
    setup: ForceSetup, actor: td.MLPParams, task: fb.BlockTask | None = None
) -> Array:
    """One 10 s trial with the mean action, no learning: the ``N_METRICS`` row (ended or not)."""
    s, carry = _deterministic_start(setup, actor, task)

    def body(_, c):
        done = c.trial > 0
        nxt = _block(s, c, learn=False)
        return jax.tree.map(lambda a, b: jnp.where(done, b, a), nxt, c)

    carry = jax.lax.fori_loop(0, s.trial_blocks, body, carry)
    return carry.metrics[0]


def _deterministic_start(
    setup: ForceSetup, actor: td.MLPParams, task: fb.BlockTask | None
) -> tuple[ForceSetup, RunCarry]:
    """The setup and the first carry of ``deterministic_trial``."""
    s = setup._replace(task=task) if task is not None else setup
    # Judged on the given surface only; one trial, so buffers of one row suffice.
    s = s._replace(stiffness_range=None, max_trials=1, force_draw=None, distribution=None)
    learner = td.init(s.learner, jax.random.key(0))._replace(actor=actor)
    return s, init_carry(s, jax.random.key(0))._replace(learner=learner)


def deterministic_trace(
    setup: ForceSetup, actor: td.MLPParams, blocks: int | None = None
) -> tuple[Array, Array, Array]:
    """``deterministic_trial`` over its first ``blocks`` control blocks (default: the whole
    10 s), recording the state at the start of each block: the ``N_METRICS`` row (zeros where
    the trial has not ended within ``blocks``), the joint positions q (blocks, n) [rad] and
    the normal force F (blocks,) [N]. Block k starts at
    t = k * period_steps * dt; after the trial ends the record repeats the reset state."""
    s, carry = _deterministic_start(setup, actor, None)

    def body(c, _):
        done = c.trial > 0
        nxt = _block(s, c, learn=False)
        record = (c.block.task.plant.q, c.block.reading.force)
        return jax.tree.map(lambda a, b: jnp.where(done, b, a), nxt, c), record

    length = s.trial_blocks if blocks is None else blocks
    carry, (q, force) = jax.lax.scan(body, carry, None, length=length)
    return carry.metrics[0], q, force


def full_trial(row):
    """Whether a metrics row (or rows, numpy or JAX) lasted the whole 10 s."""
    return ft.SUCCESS.full(row[..., 0])


def passes(row: Array, success: ft.SuccessCriterion = ft.SUCCESS) -> Array:
    """``success`` (default ``armrl.tasks.force_tracking.SUCCESS``; a setup's own:
    ``ForceSetup.success``) on a metrics row (or rows)."""
    return success.passes(row[..., 0], row[..., 1], row[..., 2])


def first_success(metrics, trials: int, success: ft.SuccessCriterion = ft.SUCCESS):
    """Index of the first successful trial (None if none) from a (trials, N_METRICS) array."""

    return ft.first_success(passes(np.asarray(metrics)[:trials], success))


def train_force(
    setup: ForceSetup,
    seeds: list[int],
    seconds: float,
    label: str,
    progress,
    checkpoint: Path | None = None,
    run_id: str = "",
    chunk_blocks: int = CHUNK_BLOCKS,
    observe=None,
):
    """Learn on every seed for ``seconds`` of simulated time through the engine (chunks of
    ``chunk_blocks`` blocks, checkpointed after each where ``checkpoint`` is given; then
    ``observe(carry, done, blocks)`` where given); returns the final carry (batched)."""
    blocks = max(1, round(seconds / (setup.period_steps * float(setup.task.task.plant.dt))))
    groups = engine.device_groups(len(seeds))  # several accelerators: seeds shard over them

    def chunk_of(n: int):
        compiled = programs.program(
            setup, ("chunk", n), lambda: jax.jit(jax.vmap(lambda c: train_chunk(setup, c, n)))
        )
        if groups is None:
            return compiled
        return lambda carry: engine.run_grouped(compiled, carry, groups)

    return engine.train_seeds(
        setup,
        init_carry,
        chunk_of,
        seeds,
        blocks,
        chunk_blocks,
        unit="blocks",
        label=label,
        progress=progress,
        checkpoint=checkpoint,
        run_id=run_id,
        observe=observe,
    )
