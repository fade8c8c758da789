"""Paper Sec. 4 in paper mode (`armrl force-tracking`): the SRV learner on force tracking.

What makes the family's numbers: the task and the learner from the config
(``build_section4``), the training (``armrl.train.srv_force``), the summary per seed, the best
and last trials replayed for Figs. 4-7, one policy file per seed.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from armrl.errors import ConfigError
from armrl.learn import srv
from armrl.tasks import force_tracking as ft
from armrl.train.srv_force import (
    TrainCarry,
    TrialMetrics,
    checkpoint_template,
    init_carry,
    replay_trial,
    train,
)


def summarise(metrics: TrialMetrics, n_trials: int, dt: float) -> dict[str, object]:
    """Per-seed lists over trials (the summary.json schema)."""
    m = jax.tree.map(lambda x: np.asarray(x)[:n_trials], metrics)
    steps = np.maximum(m.steps, 1.0)
    success = np.flatnonzero(m.reason == ft.TrialEnd.TIMEOUT)
    return {
        "first_success_trial": int(success[0]) if success.size else None,
        "survival_s": (m.steps * dt).tolist(),
        "mean_abs_force_error_N": (m.abs_force_error / steps).tolist(),
        "mean_abs_velocity_error_cm_s": (m.abs_speed_error / steps).tolist(),
        "contact_fraction": (m.contact_steps / steps).tolist(),
        "end_reason": [ft.TRIAL_END_REASONS[r] for r in m.reason.tolist()],
    }


def build_section4(config) -> tuple[ft.ForceTrackingParams, srv.SRVConfig, int]:
    """Task, learner and trial length [periods] from an ``armrl.config.ForceTrackingConfig``."""
    task = config.task.params(dt=config.dt)
    lc = config.learner
    learner = srv.SRVConfig(
        action_scale=tuple(lc.action_scale),
        hidden=tuple(lc.hidden),
        alpha=lc.alpha,
        beta=lc.beta,
        momentum=lc.momentum,
        sigma_scale=lc.sigma_scale,
        init_range=lc.init_range,
        null_control=config.null_control,
    )
    return task, learner, max(1, round(config.task.duration / config.dt))


def run_paper_section4(out, config, progress: bool = True):
    """`armrl force-tracking`: train, summarise, replay best/last trials, draw Figs 4-7."""
    from armrl.config import to_toml
    from armrl.progress import Progress
    from armrl.runs import (
        atomic_write_text,
        checkpoint_meta,
        environment,
        save_traces,
        write_json,
    )

    out = Path(out)
    task, learner, trial_steps = build_section4(config)
    seeds, trials, path = list(range(config.seeds)), config.trials, config.task.surface
    config_text = to_toml(config)
    run_id = hashlib.sha256(config_text.encode()).hexdigest()
    checkpoint = out / "checkpoint.npz"
    if checkpoint.exists() and checkpoint_meta(checkpoint).get("run_id") != run_id:
        raise ConfigError(
            "--out",
            str(out),
            "holds a run with another configuration; choose a "
            "new folder, or `armrl train --resume` that run",
        )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.toml", config_text)
    bar = Progress(trials, "trials", "force-tracking") if progress else None
    started = time.perf_counter()
    carry, metrics = train(
        task,
        learner,
        seeds,
        trials,
        trial_steps=trial_steps,
        progress=bar,
        checkpoint=checkpoint,
        run_id=run_id,
    )
    wall = time.perf_counter() - started
    dt = float(task.plant.dt)
    per_seed = {
        str(seed): summarise(jax.tree.map(lambda x, i=i: x[i], metrics), trials, dt)
        for i, seed in enumerate(seeds)
    }
    summary = {
        "experiment": "paper-section4",
        "path": path,
        "learner": "srv-null-control" if config.null_control else "srv",
        "trials": trials,
        "trial_s": trial_steps * dt,
        "contact_loss_grace_s": config.task.contact_loss_grace,
        "wall_clock_s": wall,
        "seeds": per_seed,
        "environment": environment(),
    }
    # Replay the best and the last trial of the seed with the longest best trial.
    best_seed = int(np.argmax(np.asarray(carry.best_steps)))
    replay = jax.jit(lambda snap: replay_trial(task, learner, snap, trial_steps))
    traces = {}
    for name, snaps in (("best", carry.best), ("last", carry.last)):
        snap = jax.tree.map(lambda x: x[best_seed], snaps)
        traces[name] = {k: np.asarray(v) for k, v in replay(snap)._asdict().items()}
    summary["replayed_seed"] = seeds[best_seed]
    files = {
        "config": out / "config.toml",
        "checkpoint": out / "checkpoint.npz",
        "policies": write_policies(out, config, learner, carry, seeds),
        "summary": write_json(out / "summary.json", summary),
        "traces": save_traces(out / "traces.npz", traces),
    }
    files.update(draw_section4_figures(out, summary, traces, config))
    return files


def draw_section4_figures(out: Path, summary: dict, traces: dict, config) -> dict[str, Path]:
    """Figs. 4-7 and the force error per trial, from a summary and the replayed traces."""
    from armrl.report import figures
    from armrl.runs import save_figure

    path = summary["path"]
    label = f"{path}, seed {summary['replayed_seed']}"
    per_seed = summary["seeds"].values()
    survival = [s["survival_s"] for s in per_seed]
    force_err = [s["mean_abs_force_error_N"] for s in per_seed]
    figs = {
        "fig4_survival": figures.per_trial_band(
            survival, "time before failure [s]", f"Fig. 4: time before failure ({path})"
        ),
        "force_error_per_trial": figures.per_trial_band(
            force_err, "mean |F - Fd| over the trial [N]", f"Force error per trial ({path})"
        ),
        "fig5_force": figures.trial_traces(
            traces,
            "force",
            "normal force F [N]",
            config.task.desired_force,
            f"Fig. 5: force ({label})",
        ),
        "fig6_velocity": figures.trial_traces(
            traces,
            "speed",
            "tangential velocity V [cm/s]",
            config.task.desired_speed,
            f"Fig. 6: velocity ({label})",
        ),
        "fig7_joints": figures.joint_traces(traces, f"Fig. 7: joint trajectories ({label})"),
    }
    return {name: save_figure(fig, Path(out) / f"{name}.png") for name, fig in figs.items()}


def plot_run(run: Path) -> dict[str, Path]:
    """`armrl plot RUN`: redraw a force-tracking run's figures from its files."""
    from armrl import config as cfg
    from armrl.runs import load_traces, read_summary

    run = Path(run)
    config = cfg.load(cfg.ForceTrackingConfig, run / "config.toml")
    summary = read_summary(run)
    return draw_section4_figures(run, summary, load_traces(run / "traces.npz"), config)


def policy_header(config, learner: srv.SRVConfig, seed: int) -> dict[str, object]:
    """The ``armrl.policy`` header of one seed's SRV actor (kind ``srv-force``)."""
    from armrl import __version__
    from armrl.policy import OBSERVATION_FIELDS
    from armrl.policy.header import arm_to_json

    return {
        "kind": "srv-force",
        "armrl": __version__,
        "learner": {
            k: list(v) if isinstance(v, tuple) else v for k, v in learner._asdict().items()
        },
        "period_steps": 1,
        "physics_dt_s": config.dt,
        "control_period_s": config.dt,
        "base": None,
        "arm": arm_to_json(config.task.arm.params()),
        "plant": {"integrator": "semi_implicit_euler", "substeps": 1},
        "task": config.task.model_dump(mode="json"),
        "trained": {"family": config.family, "seed": seed},
        "observation": OBSERVATION_FIELDS,
        "action": "[N·m] joint torques (2,)",
    }


def write_policies(out: Path, config, learner: srv.SRVConfig, carry: TrainCarry, seeds) -> Path:
    """One policy file per seed, ``out/policies/k<stiffness>/seed<N>.policy``."""
    from armrl import policy

    folder = Path(out) / "policies" / f"k{config.task.stiffness:g}"
    for i, seed in enumerate(seeds):
        actor = jax.tree.map(lambda w, i=i: w[i], carry.learner.actor)
        policy.save(folder / f"seed{seed}.policy", policy_header(config, learner, seed), actor)
    return folder.parent


def load_run(run: Path):
    """A force-tracking run's config, learner config and final batched carry (from its
    checkpoint); a missing or damaged file raises ``ConfigError``."""
    from armrl import config as cfg
    from armrl.runs import load_checkpoint

    run = Path(run)
    config = cfg.load(cfg.ForceTrackingConfig, run / "config.toml")
    task, learner_cfg, _ = build_section4(config)
    keys = jax.vmap(jax.random.key)(jnp.arange(config.seeds, dtype=jnp.uint32))
    fresh = jax.vmap(lambda k: init_carry(task, learner_cfg, k))(keys)
    (carry, _), _ = load_checkpoint(run / "checkpoint.npz", checkpoint_template(fresh))
    return config, learner_cfg, carry
