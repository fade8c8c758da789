"""PPO on force tracking (`armrl train --config force-ppo`): trained inside one compiled program
(``armrl.train.ppo_force``) on ``armrl/ForceTracking-v0``'s rules, judged by the success
criterion (10 s, mean |F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s) with the mean action.

Every number in summary.json comes from a deterministic run (mean action, no exploration, no
learning) except the per-trial training records and the first success, which are on line. The
relapse check is a deterministic run of the actor after each of the last ``RELAPSE_UPDATES``
updates (``armrl.train.ppo_force``). The
summary has the force family's shape (``armrl plot`` draws its figures).
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np

from armrl.envs.force_jax import make_env
from armrl.errors import ConfigError
from armrl.experiments.force import METRIC_KEYS, _end_codes, _row, task_json
from armrl.stats import summary_ci
from armrl.tasks import force_blocks as fb
from armrl.tasks.force_tracking import TRIAL_END_REASONS
from armrl.train import blocks as bf
from armrl.train import ppo_force as pf
from armrl.train import programs

KIND = "ppo-force"

#: Fields of a ``PPOForceConfig`` that ``ppo_setup`` does not read.
RUN_ONLY_FIELDS = {
    "seeds": True,
    "simulated_seconds": True,
    "chunk_updates": True,
    "unseen_stiffness": True,
    "task": {"stiffness"},
}


def block_task(config, stiffness: float) -> fb.BlockTask:
    """The task at one stiffness [N/m], with the config's feature options."""
    return fb.BlockTask(
        config.task.params(stiffness), None, set_point_lookahead=config.set_point_lookahead
    )


@programs.memoized(lambda config, stiffness: (
    type(config).__name__, config.model_dump_json(exclude=RUN_ONLY_FIELDS), float(stiffness),
))  # fmt: skip
def ppo_setup(config, stiffness: float) -> pf.PPOSetup:
    """The run of a ``PPOForceConfig`` at one stiffness; equal configurations get the same
    setup object, and so the same compiled programs."""
    k_range = config.train_stiffness_range
    draw = config.train_desired_force
    learner = config.learner
    env = make_env(
        task_json(config.task, stiffness),
        config.control_period,
        tuple(learner.torque_scale),
        "survival",
        None if k_range is None else tuple(k_range),
        None if draw is None else (draw.low, draw.high, draw.segments, draw.min_hold),
    )
    params = block_task(config, stiffness)
    return pf.PPOSetup(
        env,
        params,
        learner.ppo_config(env.n_obs(params)),
        learner.num_envs,
        learner.rollout_steps,
        config.max_trials,
    )


def policy_header(config, setup: pf.PPOSetup, stiffness: float, seed: int) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's PPO force policy."""
    from armrl import __version__
    from armrl.policy import OBSERVATION_FIELDS
    from armrl.policy.header import arm_to_json

    plant = setup.params.task.plant
    learner = {
        k: list(v) if isinstance(v, tuple) else v for k, v in setup.learner._asdict().items()
    }
    learner["action_scale"] = list(config.learner.torque_scale)
    learner["num_envs"], learner["rollout_steps"] = setup.num_envs, setup.rollout_steps
    k_range = config.train_stiffness_range
    return {
        "kind": KIND,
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


def policy_arrays(params) -> dict[str, np.ndarray]:
    """One seed's PPO parameters as a policy file's arrays: the actor ``layer<i>/w``, ``/b``,
    the critic ``critic/layer<i>/...`` and ``log_std``."""
    from armrl.policy import force as force_policy

    arrays = force_policy.named_arrays(params.actor)
    arrays.update({f"critic/{k}": v for k, v in force_policy.named_arrays(params.critic).items()})
    arrays["log_std"] = np.asarray(params.log_std)
    return arrays


def write_policies(folder: Path, config, setup: pf.PPOSetup, carry, seeds, stiffness) -> None:
    """One policy file per seed, ``folder/seed<N>.policy`` (``armrl.policy``)."""
    from armrl import policy

    for i, seed in enumerate(seeds):
        params = jax.tree.map(lambda w, i=i: w[i], carry.learner.params)
        header = policy_header(config, setup, stiffness, seed)
        policy.save(Path(folder) / f"seed{seed}.policy", header, policy_arrays(params))


#: The numeric criteria of a force-ppo run (``summary.json``: stiffness / k / learner /
#: criteria): what ``_criteria`` writes and a sweep may optimise.
CRITERIA = (
    "seeds_with_success",
    "simulated_s_to_first_success",
    "median_simulated_s_to_first_success",
    "final_pass",
    "final_force_error_N",
    "final_speed_error_cm_s",
    "relapse_pass_rate",
)


def criteria_names(config) -> tuple[str, ...]:
    """The criteria a ``PPOForceConfig`` run's summary holds (the registry's ``criteria``)."""
    return CRITERIA


def _relapse(setup: pf.PPOSetup, carry) -> list[dict[str, Any]]:
    """Per seed, deterministic runs of the actor after each of the last ``RELAPSE_UPDATES``
    updates (``armrl.train.ppo_force``): how many, and the share that pass."""
    actors, filled = pf.relapse_actors(carry)
    rows = pf.judge(setup, actors).reshape(-1, pf.RELAPSE_UPDATES, pf.N_METRICS)[:, :filled]
    passed = np.asarray(bf.passes(rows))
    return [{"runs": filled, "pass_rate": float(np.mean(p))} for p in passed]


def _criteria(per_seed: dict, unseen: dict, seconds: float) -> dict[str, Any]:
    """The run's criteria over seeds; ``median_simulated_s_to_first_success`` counts a seed
    without a success as its whole budget ``seconds`` [s] (a lower bound of its first
    success), so that it is a number on every run."""
    rows = list(per_seed.values())
    final_force = [r["final"]["mean_abs_force_error_N"] for r in rows]
    final_speed = [r["final"]["mean_abs_velocity_error_cm_s"] for r in rows]
    to_first = [r["simulated_s_to_first_success"] for r in rows]
    hits = [s for s in to_first if s is not None]
    rates = [r["relapse"]["pass_rate"] for r in rows]
    crit = {
        "seeds": len(rows),
        "seeds_with_success": len(hits),
        "simulated_s_to_first_success": summary_ci(hits) if hits else None,
        "median_simulated_s_to_first_success": float(
            np.median([seconds if s is None else s for s in to_first])
        ),
        "final_pass": sum(r["final"]["success"] for r in rows),
        "final_force_error_N": summary_ci(final_force),
        "final_speed_error_cm_s": summary_ci(final_speed),
        "relapse_pass_rate": summary_ci(rates),
        "unseen_pass": {k: sum(x["success"] for x in v) for k, v in unseen.items()},
    }
    crit["summary"] = (
        f"{len(hits)}/{len(rows)} seeds succeed, final pass {crit['final_pass']}/{len(rows)}, "
        f"final |eF| {np.mean(final_force):.4f} N, |eV| {np.mean(final_speed):.3f} cm/s, "
        f"relapse {np.mean(rates):.3f}"
    )
    return crit


def run_ppo_force(out, config, progress: bool = True) -> dict[str, Path]:
    """Train PPO at each stiffness; judge; write the run, one policy per seed under
    ``policies/k<stiffness>/``. Each training checkpoints into ``checkpoints/``; a rerun into
    the same folder continues from them."""
    from armrl.config import to_toml
    from armrl.experiments.force import draw_force_figures
    from armrl.runs import atomic_write_text, write_run

    seeds = list(range(config.seeds))
    started = time.perf_counter()
    for stiffness in config.task.stiffness:  # a bad option fails here, before anything is written
        ppo_setup(config, stiffness)
    out = Path(out)
    text = to_toml(config)
    run_id = hashlib.sha256(text.encode()).hexdigest()
    previous = out / "config.toml"
    if (out / "checkpoints").is_dir() and previous.is_file() and previous.read_text() != text:
        raise ConfigError("--out", str(out), "holds a run with another configuration")
    atomic_write_text(previous, text)
    results: dict[str, Any] = {}
    for stiffness in config.task.stiffness:
        setup = ppo_setup(config, stiffness)
        label = f"k={stiffness:g} ppo"
        t0 = time.perf_counter()
        carry = pf.train(
            setup,
            seeds,
            config.simulated_seconds,
            label,
            progress,
            checkpoint=out / "checkpoints" / f"k{stiffness:g}-ppo.ckpt",
            run_id=f"{run_id}/{label}",
            chunk_updates=config.chunk_updates,
        )
        jax.block_until_ready(carry)
        wall = time.perf_counter() - t0
        write_policies(out / "policies" / f"k{stiffness:g}", config, setup, carry, seeds, stiffness)
        actors = carry.learner.params.actor
        final = pf.judge(setup, actors)
        relapse = _relapse(setup, carry)
        metrics, trials = np.asarray(carry.metrics), np.asarray(carry.trial)
        first_steps = np.asarray(carry.first_success_steps)
        first_trial = np.asarray(carry.first_success_trial)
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
            row["env_steps"] = int(np.asarray(carry.steps)[i])
            row["final"] = _row(final[i])
            row["relapse"] = relapse[i]
            row["finite_weights"] = bool(
                all(np.isfinite(np.asarray(w[i])).all() for w in jax.tree.leaves(carry.learner))
            )
            per_seed[str(seed)] = row
        unseen = {}
        for k in config.unseen_stiffness:
            rows = pf.judge(setup, actors, block_task(config, k))
            unseen[f"{k:g}"] = [_row(r) for r in rows]
        steps = int(np.asarray(carry.steps).sum())
        entry = {
            "seeds": per_seed,
            "unseen_stiffness": unseen,
            "wall_clock_s": wall,
            "blocks_per_s": steps / max(wall, 1e-9),
        }
        entry["criteria"] = _criteria(per_seed, unseen, config.simulated_seconds)
        if progress:
            print(f"  {label}: {entry['criteria']['summary']}", file=sys.stderr)
        results[f"{stiffness:g}"] = {"learner": entry}
    summary = {
        "experiment": "force-ppo",
        "end_reason_codes": list(TRIAL_END_REASONS),
        "wall_clock_s": time.perf_counter() - started,
        "stiffness": results,
    }
    files = write_run(out, config, summary)
    files["policies"] = out / "policies"
    files.update(draw_force_figures(out, summary))
    return files
