"""What the force learners trained inside one compiled program share (force-sac's run here;
force-ppo's, ``armrl.experiments.ppo_force``, writes the same rules): the policy header, the
per-seed summary rows, the criteria over seeds and the run itself (train at each stiffness,
judge with the mean action, write summary.json, figures and one policy per seed).

A learner plugs in through a ``CompiledForceLearner``: its setup at one stiffness, its training,
its judge and its policy files. Every number in summary.json comes from a deterministic run
(mean action, no exploration, no learning) except the per-trial training records and the first
success, which are on line. The summary has the force family's shape (``armrl plot`` draws its
figures).
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np

from armrl.errors import ConfigError
from armrl.experiments.force import METRIC_KEYS, _end_codes, _row, task_json
from armrl.stats import summary_ci
from armrl.tasks.force_tracking import TRIAL_END_REASONS


class CompiledForceLearner(NamedTuple):
    """A compiled force learner's parts (``name``: the checkpoint's and the label's tag)."""

    name: str
    setup: Callable  #: (config, stiffness) -> setup (memoized: equal configs, one object)
    train: Callable  #: (setup, seeds, config, label, progress, checkpoint, run_id) -> carry
    judge: Callable  #: (setup, actors, params=None) -> (seeds, N_METRICS) rows
    actors: Callable  #: carry -> the batched deterministic actors
    write_policies: Callable  #: (folder, config, setup, carry, seeds, stiffness) -> None


def policy_header(
    config, setup, stiffness: float, seed: int, kind: str, learner: dict[str, Any]
) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's policy of ``kind`` (``learner``: its
    constants, ``action_scale`` among them)."""
    from armrl import __version__
    from armrl.policy import OBSERVATION_FIELDS
    from armrl.policy.header import arm_to_json

    plant = setup.params.task.plant
    k_range = config.train_stiffness_range
    return {
        "kind": kind,
        "armrl": __version__,
        "learner": learner,
        "period_steps": setup.env.period_steps,
        "physics_dt_s": float(plant.dt),
        "control_period_s": setup.block_seconds,
        "features": {
            "force_rate_scale": setup.params.force_rate_scale,
            "force_rate_asinh": setup.params.force_rate_asinh,
            "time_feature": setup.params.time_feature,
            "tip_force_action": setup.params.tip_force_action,
            "set_point_lookahead": setup.params.set_point_lookahead,
        },
        "base": None,
        "base_name": "none",
        "arm": arm_to_json(plant.arm),
        "plant": {"integrator": plant.integrator, "substeps": plant.substeps, "trig": plant.trig},
        "task": task_json(config.task, stiffness),
        "train_stiffness_range": None if k_range is None else list(k_range),
        "trained": {
            "family": config.family,
            "seed": seed,
            "desired_force_draw": None
            if config.train_desired_force is None
            else config.train_desired_force.model_dump(),
        },
        "observation": OBSERVATION_FIELDS,
        "action": "[N·m] joint torques (2,)",
    }


def seed_rows(setup, carry, final: np.ndarray, seeds: list[int]) -> dict[str, dict[str, Any]]:
    """Per seed: its training trials' records, its first success (trial, simulated seconds),
    its trials and env steps, its final deterministic run and whether its weights are
    finite."""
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
        row["finite_weights"] = bool(
            all(np.isfinite(np.asarray(w[i])).all() for w in jax.tree.leaves(carry.learner))
        )
        per_seed[str(seed)] = row
    return per_seed


def criteria(per_seed: dict, unseen: dict) -> dict[str, Any]:
    """The run's criteria over seeds: seeds with a success on line and the simulated seconds
    to it, the final deterministic pass and errors, the passes at the unseen stiffnesses."""
    rows = list(per_seed.values())
    final_force = [r["final"]["mean_abs_force_error_N"] for r in rows]
    final_speed = [r["final"]["mean_abs_velocity_error_cm_s"] for r in rows]
    to_first = [r["simulated_s_to_first_success"] for r in rows]
    hits = [s for s in to_first if s is not None]
    crit = {
        "seeds": len(rows),
        "seeds_with_success": len(hits),
        "simulated_s_to_first_success": summary_ci(hits) if hits else None,
        "final_pass": sum(r["final"]["success"] for r in rows),
        "final_force_error_N": summary_ci(final_force),
        "final_speed_error_cm_s": summary_ci(final_speed),
        "unseen_pass": {k: sum(x["success"] for x in v) for k, v in unseen.items()},
    }
    crit["summary"] = (
        f"{len(hits)}/{len(rows)} seeds succeed, final pass {crit['final_pass']}/{len(rows)}, "
        f"final |eF| {np.mean(final_force):.4f} N, |eV| {np.mean(final_speed):.3f} cm/s"
    )
    return crit


def run_compiled_force(
    out, config, learner: CompiledForceLearner, block_task: Callable, progress: bool = True
) -> dict[str, Path]:
    """Train ``learner`` at each stiffness; judge; write the run, one policy per seed under
    ``policies/k<stiffness>/``. Each training checkpoints into ``checkpoints/``; a rerun into
    the same folder continues from them. ``block_task(config, k)``: the judged task at k."""
    from armrl.config import to_toml
    from armrl.experiments.force import draw_force_figures
    from armrl.runs import atomic_write_text, write_run

    seeds = list(range(config.seeds))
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
    results: dict[str, Any] = {}
    for stiffness in config.task.stiffness:
        setup = learner.setup(config, stiffness)
        label = f"k={stiffness:g} {learner.name}"
        t0 = time.perf_counter()
        carry = learner.train(
            setup,
            seeds,
            config,
            label,
            progress,
            out / "checkpoints" / f"k{stiffness:g}-{learner.name}.ckpt",
            f"{run_id}/{label}",
        )
        jax.block_until_ready(carry)
        wall = time.perf_counter() - t0
        folder = out / "policies" / f"k{stiffness:g}"
        learner.write_policies(folder, config, setup, carry, seeds, stiffness)
        actors = learner.actors(carry)
        per_seed = seed_rows(setup, carry, learner.judge(setup, actors), seeds)
        unseen = {
            f"{k:g}": [_row(r) for r in learner.judge(setup, actors, block_task(config, k))]
            for k in config.unseen_stiffness
        }
        steps = int(np.asarray(carry.steps).sum())
        entry = {
            "seeds": per_seed,
            "unseen_stiffness": unseen,
            "wall_clock_s": wall,
            "blocks_per_s": steps / max(wall, 1e-9),
        }
        entry["criteria"] = criteria(per_seed, unseen)
        if progress:
            print(f"  {label}: {entry['criteria']['summary']}", file=sys.stderr)
        results[f"{stiffness:g}"] = {"learner": entry}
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
