"""What the force learners trained inside one compiled program share (force-ppo's run,
``armrl.experiments.ppo_force``, and force-sac's, ``armrl.experiments.sac_force``): the task and
env at one stiffness, the policy header and files, the per-seed summary rows, the criteria over
seeds and the run itself (train at each stiffness through ``armrl.train.compiled``, judge with
the deterministic action, write summary.json, figures and one policy per seed).

A learner plugs in through a ``CompiledForceLearner``: its setup at one stiffness, its loop, its
deterministic actors, its policy files' header fields and arrays, the criteria its summary
holds, and an optional relapse check (deterministic runs of the actors it kept near the end of
training). With ``null_control`` the run also trains the learner's null control on the same
seeds (its policy's steps with random signs: ``armrl.learn.ppo``, ``armrl.learn.sac``), judged
the same way, its summary entry ``null_control`` beside ``learner``. Every number in
summary.json comes from a deterministic run (mean action, no exploration, no learning) except
the per-trial training records and the first success, which are on line. The summary has the
force family's shape (``armrl plot`` draws its figures).
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armrl.envs.force_jax import ForceTrackingJaxEnv, make_env
from armrl.errors import ConfigError
from armrl.experiments.force import (
    METRIC_KEYS,
    _end_codes,
    _row,
    best_candidate,
    force_policy_header,
    relapse_check,
    task_json,
)
from armrl.stats import summary_ci
from armrl.tasks import force_blocks as fb
from armrl.tasks.force_tracking import TRIAL_END_REASONS
from armrl.train import compiled

#: Every numeric criterion a compiled force run may write (``summary.json``: stiffness / k /
#: learner / criteria), in the order written; a learner's ``criteria`` picks among them.
CRITERIA = (
    "seeds_with_success",
    "simulated_s_to_first_success",
    "median_simulated_s_to_first_success",
    "final_pass",
    "final_force_error_N",
    "final_speed_error_cm_s",
    "relapse_pass_rate",
)


class CompiledForceLearner(NamedTuple):
    """A compiled force learner's parts."""

    name: str  #: the checkpoint's and the label's tag
    kind: str  #: its policies' ``armrl.policy`` kind
    setup: Callable  #: (config, stiffness, null_control) -> setup (memoized: equal configs, one
    #: object)
    loop: compiled.CompiledLoop  #: its loop (``armrl.train.compiled``)
    chunk: Callable  #: config -> units per compiled chunk
    actors: Callable  #: carry -> the batched deterministic actors
    header_fields: tuple[str, ...]  #: setup fields its policy header's ``learner`` adds
    arrays: Callable  #: one seed's learner params -> its policy file's arrays
    criteria: tuple[str, ...]  #: the ``CRITERIA`` its summary holds
    #: carry -> its actor snapshots near the end of training, flattened seed-major, and per
    #: seed and slot the update each was taken after (0: empty): the relapse check's and the
    #: ``final_policy`` rule's candidates (None: the learner keeps none)
    snapshots: Callable | None = None


def block_task(config, stiffness: float) -> fb.BlockTask:
    """The task at one stiffness [N/m], with the config's input and action options."""
    return fb.block_task(
        "none",
        config.task.params(stiffness),
        tip_force_action=config.tip_force_action,
        time_feature=config.time_feature,
        set_point_lookahead=config.set_point_lookahead,
        contact_frame=config.contact_frame,
        speed_integral=config.speed_integral,
    )


def force_env(config, stiffness: float) -> ForceTrackingJaxEnv:
    """The training env of a compiled force config at one stiffness [N/m]: its task, control
    period, torque scale, the survival reward, and its stiffness and Fd draws (or its
    ``train_distribution``)."""
    k_range = config.train_stiffness_range
    draw = config.train_desired_force
    spread = config.train_distribution
    return make_env(
        task_json(config.task, stiffness),
        config.control_period,
        tuple(config.learner.torque_scale),
        "survival",
        None if k_range is None else tuple(k_range),
        None if draw is None else (draw.low, draw.high, draw.segments, draw.min_hold),
        None if spread is None else spread.spec(),
    )


def policy_header(
    config, setup, stiffness: float, seed: int, kind: str, learner: dict[str, Any]
) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's policy of ``kind`` (``learner``: its
    constants, ``action_scale`` among them)."""
    return force_policy_header(
        config, setup.params, stiffness, seed, kind, learner, setup.env.period_steps
    )


def learner_header(config, setup, fields: tuple[str, ...]) -> dict[str, Any]:
    """The ``learner`` of a policy header: the learner's constants (tuples as lists; not
    ``null_control``: only the learner's policies are written; PPO's ``decay_updates`` only
    where set, so the files of runs without it stay as they were), its ``action_scale`` [N·m]
    and the setup's ``fields``."""
    learner = {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in setup.learner._asdict().items()
        if k != "null_control" and not (k == "decay_updates" and v == 0)
    }
    learner["action_scale"] = list(config.learner.torque_scale)
    for name in fields:
        learner[name] = getattr(setup, name)
    return learner


def final_policy(config) -> str:
    """A compiled force config's ``final_policy`` (``"last"`` for a learner without the field)."""
    return getattr(config, "final_policy", "last")


def write_policies(
    folder: Path, config, learner: CompiledForceLearner, setup, carry, seeds, stiffness,
    kept: Kept,
) -> None:  # fmt: skip
    """One policy file per seed, ``folder/seed<N>.policy`` (``armrl.policy``): the learner's
    last parameters with the actor the seed keeps (``kept``), whose update the header records
    where the rule is not the last actor."""
    from armrl import policy

    rule = final_policy(config)
    for i, seed in enumerate(seeds):
        params = jax.tree.map(lambda w, i=i: w[i], carry.learner.params)
        if rule != "last":
            params = params._replace(actor=jax.tree.map(lambda w, i=i: w[i], kept.actors))
        fields = learner_header(config, setup, learner.header_fields)
        header = policy_header(config, setup, stiffness, seed, learner.kind, fields)
        if rule != "last":
            header["trained"]["final_policy"] = {"rule": rule, "update": kept.updates[i]}
        policy.save(Path(folder) / f"seed{seed}.policy", header, learner.arrays(params))


class Kept(NamedTuple):
    """The actors a run's seeds keep (``kept_actors``)."""

    actors: Any  #: batched over seeds
    updates: list[int]  #: per seed, the update its actor was taken after (a learner with
    #: snapshots)
    final: np.ndarray  #: per seed, the kept actor's deterministic run (metrics row)
    relapse: list | None  #: per seed {"runs", "pass_rate"}: the relapse check (None: none)


def kept_actors(config, learner: CompiledForceLearner, setup, carry) -> Kept:
    """The actor each seed keeps under ``config.final_policy`` (``"last"`` where the config has
    none), judged, with the relapse check on the learner's snapshots.

    ``"last"``: the learner's last actor. ``"best"``: of the snapshots (the actor after each of
    the last updates, the last one among them), the one whose deterministic run on the trained
    task passes with the least mean |F - Fd|, the latest on a tie; the last actor where none
    passes (``armrl.experiments.force.best_candidate``, the TD learner's rule). The kept actors
    are then run again in one batch of seeds, the batch ``armrl evaluate`` compares with."""
    rule = final_policy(config)
    last = learner.actors(carry)
    if learner.snapshots is None:
        return Kept(last, [], compiled.judge(setup, last), None)
    flat, taken = learner.snapshots(carry)
    done = [int(u) for u in taken.max(axis=1)]
    rows = compiled.judge(setup, flat).reshape(*taken.shape, -1)
    relapse = []
    picks: list[int | None] = []  # a slot per seed, None for the last actor
    for i in range(len(done)):
        order = [int(s) for s in np.argsort(-taken[i], kind="stable") if taken[i, s] > 0]
        relapse.append(relapse_check(rows[i, order]))
        j = best_candidate(rows[i, order]) if rule == "best" else None
        picks.append(None if j is None else order[j])
    if rule == "last":
        return Kept(last, done, compiled.judge(setup, last), relapse)
    n = taken.shape[1]
    actors = jax.tree.map(
        lambda w, s: jnp.stack(
            [w[i] if slot is None else s[i * n + slot] for i, slot in enumerate(picks)]
        ),
        last,
        flat,
    )
    updates = [
        u if p is None else int(taken[i, p])
        for i, (u, p) in enumerate(zip(done, picks, strict=True))
    ]
    return Kept(actors, updates, compiled.judge(setup, actors), relapse)


def seed_rows(
    setup, carry, final: np.ndarray, seeds: list[int], relapse: list | None = None
) -> dict[str, dict[str, Any]]:
    """Per seed: its training trials' records, its first success (trial, simulated seconds),
    its trials and env steps, its final deterministic run, its relapse check (where
    ``relapse`` is given) and whether its weights are finite."""
    metrics, trials = np.asarray(carry.metrics), np.asarray(carry.trial)
    first_steps = np.asarray(carry.first_success_steps)
    first_trial = np.asarray(carry.first_success_trial)
    steps = np.asarray(carry.steps)
    per_seed = {}
    for i, seed in enumerate(seeds):
        n = min(int(trials[i]), setup.max_trials)
        row: dict[str, Any] = {k: metrics[i, :n, j].tolist() for j, k in enumerate(METRIC_KEYS)}
        row["end_reason"] = _end_codes(metrics[i, :n]).tolist()
        hit = int(first_steps[i]) >= 0
        row["first_success_trial"] = int(first_trial[i]) if hit else None
        row["simulated_s_to_first_success"] = (
            int(first_steps[i]) * setup.block_seconds if hit else None
        )
        row["trials"] = int(trials[i])
        row["env_steps"] = int(steps[i])
        row["final"] = _row(final[i])
        if relapse is not None:
            row["relapse"] = relapse[i]
        row["finite_weights"] = bool(
            all(np.isfinite(np.asarray(w[i])).all() for w in jax.tree.leaves(carry.learner))
        )
        per_seed[str(seed)] = row
    return per_seed


def criteria(per_seed: dict, unseen: dict, seconds: float, names: tuple[str, ...]) -> dict:
    """The run's criteria over seeds, those of ``CRITERIA`` in ``names``: seeds with a success
    on line and the simulated seconds to it (``median_simulated_s_to_first_success`` counts a
    seed without a success as its whole budget ``seconds`` [s], a lower bound of its first
    success, so that it is a number on every run), the final deterministic pass and errors,
    the relapse check's pass rate; and the passes at the unseen stiffnesses."""
    rows = list(per_seed.values())
    final_force = [r["final"]["mean_abs_force_error_N"] for r in rows]
    final_speed = [r["final"]["mean_abs_velocity_error_cm_s"] for r in rows]
    to_first = [r["simulated_s_to_first_success"] for r in rows]
    hits = [s for s in to_first if s is not None]
    relapse = "relapse_pass_rate" in names
    rates = [r["relapse"]["pass_rate"] for r in rows] if relapse else []
    values = {
        "seeds_with_success": lambda: len(hits),
        "simulated_s_to_first_success": lambda: summary_ci(hits) if hits else None,
        "median_simulated_s_to_first_success": lambda: float(
            np.median([seconds if s is None else s for s in to_first])
        ),
        "final_pass": lambda: sum(r["final"]["success"] for r in rows),
        "final_force_error_N": lambda: summary_ci(final_force),
        "final_speed_error_cm_s": lambda: summary_ci(final_speed),
        "relapse_pass_rate": lambda: summary_ci(rates),
    }
    crit: dict[str, Any] = {"seeds": len(rows)}
    crit.update({name: values[name]() for name in CRITERIA if name in names})
    crit["unseen_pass"] = {k: sum(x["success"] for x in v) for k, v in unseen.items()}
    passes = sum(r["final"]["success"] for r in rows)
    crit["summary"] = (
        f"{len(hits)}/{len(rows)} seeds succeed, final pass {passes}/{len(rows)}, "
        f"final |eF| {np.mean(final_force):.4f} N, |eV| {np.mean(final_speed):.3f} cm/s"
    ) + (f", relapse {np.mean(rates):.3f}" if relapse else "")
    return crit


def train_and_judge(
    out: Path, config, learner: CompiledForceLearner, stiffness: float, null: bool, run_id: str,
    progress: bool,
) -> dict[str, Any]:  # fmt: skip
    """Train ``learner`` (its null control where ``null``) at one stiffness, checkpointed into
    ``out/checkpoints/``; write its policies (the learner's only); judge it: its summary
    entry."""
    seeds = list(range(config.seeds))
    setup = learner.setup(config, stiffness, null)
    name = f"{learner.name}-null_control" if null else learner.name
    label = f"k={stiffness:g} {learner.name}" + (" null_control" if null else "")
    t0 = time.perf_counter()
    carry = compiled.train(
        learner.loop,
        setup,
        seeds,
        config.simulated_seconds,
        label,
        progress,
        checkpoint=out / "checkpoints" / f"k{stiffness:g}-{name}.ckpt",
        run_id=f"{run_id}/{label}",
        chunk=learner.chunk(config),
        seeds_per_group=config.seeds_per_group,
    )
    jax.block_until_ready(carry)
    wall = time.perf_counter() - t0
    kept = kept_actors(config, learner, setup, carry)
    if not null:
        folder = out / "policies" / f"k{stiffness:g}"
        write_policies(folder, config, learner, setup, carry, seeds, stiffness, kept)
    actors = kept.actors
    per_seed = seed_rows(setup, carry, kept.final, seeds, kept.relapse)
    if final_policy(config) != "last":
        for i, seed in enumerate(seeds):
            per_seed[str(seed)]["final_policy_update"] = kept.updates[i]
    unseen = {
        f"{k:g}": [_row(r) for r in compiled.judge(setup, actors, block_task(config, k))]
        for k in config.unseen_stiffness
    }
    steps = int(np.asarray(carry.steps).sum())
    entry = {
        "seeds": per_seed,
        "unseen_stiffness": unseen,
        "wall_clock_s": wall,
        "blocks_per_s": steps / max(wall, 1e-9),
    }
    entry["criteria"] = criteria(per_seed, unseen, config.simulated_seconds, learner.criteria)
    if progress:
        print(f"  {label}: {entry['criteria']['summary']}", file=sys.stderr)
    return entry


def run_compiled_force(
    out, config, learner: CompiledForceLearner, progress: bool = True
) -> dict[str, Path]:
    """Train ``learner`` (and, where ``config.null_control``, its null control on the same
    seeds) at each stiffness; judge; write the run, one policy per seed under
    ``policies/k<stiffness>/``, the summary's entries ``learner`` and ``null_control`` per
    stiffness. Each training checkpoints into ``checkpoints/``; a rerun into the same folder
    continues from them."""
    from armrl.config import to_toml
    from armrl.experiments.force import draw_force_figures
    from armrl.runs import atomic_write_text, write_run

    started = time.perf_counter()
    for stiffness in config.task.stiffness:  # a bad option fails here, before anything is written
        learner.setup(config, stiffness)
    out = Path(out)
    text = to_toml(config)
    run_id = hashlib.sha256(text.encode()).hexdigest()
    previous = out / "config.toml"
    if (out / "checkpoints").is_dir() and previous.is_file() and previous.read_text() != text:
        raise ConfigError("--out", str(out), "holds a run with another configuration")
    atomic_write_text(previous, text)
    variants = [("learner", False)] + ([("null_control", True)] if config.null_control else [])
    results: dict[str, Any] = {}
    for stiffness in config.task.stiffness:
        results[f"{stiffness:g}"] = {
            name: train_and_judge(out, config, learner, stiffness, null, run_id, progress)
            for name, null in variants
        }
    summary = {
        "experiment": config.family,
        "end_reason_codes": list(TRIAL_END_REASONS),
        "wall_clock_s": time.perf_counter() - started,
        "stiffness": results,
    }
    files = write_run(out, config, summary)
    files["policies"] = out / "policies"
    files.update(draw_force_figures(out, summary))
    return files
