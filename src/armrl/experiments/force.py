"""Force tracking in armrl mode (`armrl force`): the TD learner alone and as the
compensator of a PI / PID force controller, judged by the success criterion (10 s, mean
|F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s), with the null control on the same seeds.

Every number in summary.json comes from a deterministic run (mean action, no exploration, no
learning) unless its name says ``online``.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl.errors import ConfigError
from armrl.learn import td
from armrl.stats import summary_ci
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft
from armrl.tasks.force_tracking import TRIAL_END_REASONS, TrialEnd, median_first_success
from armrl.train import blocks as bf
from armrl.train import iterations as bt
from armrl.train import programs

METRIC_KEYS = (
    "survival_s",
    "mean_abs_force_error_N",
    "mean_abs_velocity_error_cm_s",
    "contact_fraction",
)
RELAPSE_WINDOW = 500  #: [trials] the relapse check looks at the last this many trials


def _row(metrics: np.ndarray, setup: bf.ForceSetup | None = None) -> dict[str, Any]:
    """A metrics row as the summary's schema, judged by the setup's criterion (default: the
    paper's set points, ``ft.SUCCESS``, Fd = 1 N)."""
    success, desired_force = ft.SUCCESS, 1.0
    if setup is not None:
        success, desired_force = setup.success, float(setup.task.task.desired_force)
    row = {k: float(metrics[i]) for i, k in enumerate(METRIC_KEYS)}
    row["end_reason"] = TRIAL_END_REASONS[int(_end_codes(metrics[None])[0])]
    row["success"] = bool(bf.passes(jnp.asarray(metrics), success))
    row["mean_abs_force_error_full_trial_N"] = full_trial_force_error(metrics, desired_force)
    return row


def full_trial_force_error(metrics: np.ndarray, desired_force: float = 1.0) -> float:
    """Mean |F - Fd| [N] over the whole 10 s: every step after the trial ended (contact lost,
    r = 1 or a plant failure) counts as |F - Fd| = Fd. A short trial can then not look better
    than a long one for its brevity."""
    lived = min(float(metrics[0]), bf.TRIAL_SECONDS)
    total = float(metrics[1]) * lived + desired_force * (bf.TRIAL_SECONDS - lived)
    return total / bf.TRIAL_SECONDS


def _end_codes(metrics: np.ndarray) -> np.ndarray:
    """Per trial, why it ended: a ``TrialEnd`` code (``TIMEOUT`` for a full 10 s trial)."""
    return np.where(bf.full_trial(metrics), int(TrialEnd.TIMEOUT), metrics[:, 4]).astype(int)


def _deterministic(setup: bf.ForceSetup, actors, task: fb.BlockTask | None = None) -> np.ndarray:
    """Deterministic trials of a batch of actors on ``task`` (default: the setup's), which may
    differ from it in its surface only. The surface is an argument of one compiled function
    per setup, so the final runs and every unseen stiffness share it instead of compiling
    each."""

    def build():
        def trial(actor, surface):
            p = setup.task.task
            on = setup.task._replace(task=p._replace(plant=p.plant.replace(surface=surface)))
            return bf.deterministic_trial(setup, actor, on)

        return jax.jit(jax.vmap(trial, in_axes=(0, None)))

    task = setup.task if task is None else task
    return np.asarray(programs.program(setup, "judge", build)(actors, task.task.plant.surface))


#: A window with no snapshots (``_window``'s value where there are none, or none are run).
NO_WINDOW: tuple[list[int], np.ndarray] = ([], np.zeros((0, bf.N_METRICS)))


def _window(setup: bf.ForceSetup, carry, seed_index: int) -> tuple[list[int], np.ndarray]:
    """The actor snapshots of one seed taken over its last RELAPSE_WINDOW trials: their slots
    (slot s holds the actor after trial s * snapshot_every) and their deterministic runs'
    metrics rows."""
    trials = int(carry.trial[seed_index])
    every = setup.snapshot_every
    n_slots = carry.snapshots[0][0].shape[1]
    first = max(1, -(-(trials - RELAPSE_WINDOW) // every))
    last = min(trials // every, n_slots - 1)
    slots = list(range(first, last + 1))
    if not slots:
        return NO_WINDOW
    # Padded to the window's slot count with the last slot: one compiled batch for every seed.
    padded = slots + [slots[-1]] * (RELAPSE_WINDOW // every + 1 - len(slots))
    actors = jax.tree.map(lambda s: s[seed_index, jnp.asarray(padded)], carry.snapshots)
    return slots, _deterministic(setup, actors)[: len(slots)]


def relapse_check(rows: np.ndarray, success: ft.SuccessCriterion = ft.SUCCESS) -> dict[str, Any]:
    """The relapse check on the deterministic runs of a seed's actor snapshots (``rows``: their
    metrics rows, e.g. ``_window``'s): how many, and the share that pass ``success`` (None
    where there are none)."""
    if len(rows) == 0:
        return {"runs": 0, "pass_rate": None}
    rate = float(np.mean(np.asarray(bf.passes(np.asarray(rows), success))))
    return {"runs": len(rows), "pass_rate": rate}


def best_candidate(rows: np.ndarray, success: ft.SuccessCriterion = ft.SUCCESS) -> int | None:
    """The ``final_policy = "best"`` rule on candidate actors' deterministic runs on the trained
    task (``rows``: metrics rows, latest candidate first): the index of the one that passes with
    the least mean |F - Fd|, the latest of equal errors; None where none passes (or there are
    none). ``success``: the criterion."""
    rows = np.asarray(rows)
    if len(rows) == 0:
        return None
    ok = np.asarray(bf.passes(rows, success))
    passing = [j for j in range(len(rows)) if ok[j]]
    return min(passing, key=lambda j: float(rows[j][1])) if passing else None


def kept_actors(
    setup: bf.ForceSetup, carry, last_rows: np.ndarray, windows: list, rule: str
) -> tuple[Any, list[int]]:
    """The actor each seed keeps (batched over seeds) and the trial count it was taken at.

    ``"last"``: the learner's last actor. ``"best"``: of the last actor and the snapshots of
    the last RELAPSE_WINDOW trials (``windows``: ``_window`` per seed), the one whose
    deterministic run on the trained task (``last_rows``: the last actors' runs) passes with
    the least mean |F - Fd|, the latest on a tie; the last actor where none passes. Both are
    judged on the same deterministic trial, so the choice is made on the trained task alone.
    """
    trials = [int(t) for t in np.asarray(carry.trial)]
    if rule == "last":
        return carry.learner.actor, trials
    every = setup.snapshot_every
    picks: list[int | None] = []  # a snapshot slot per seed, None for the last actor
    for i, (slots, rows) in enumerate(windows):
        candidates = [None, *slots[::-1]]  # latest first
        j = best_candidate(np.concatenate([last_rows[i][None], rows[::-1]]), setup.success)
        picks.append(None if j is None else candidates[j])
    actor = jax.tree.map(
        lambda w, s: jnp.stack(
            [w[i] if slot is None else s[i, slot] for i, slot in enumerate(picks)]
        ),
        carry.learner.actor,
        carry.snapshots,
    )
    kept = [t if slot is None else slot * every for t, slot in zip(trials, picks, strict=True)]
    return actor, kept


#: Fields of a ``ForceConfig`` that ``force_setup`` does not read: a run's length, its
#: seeds and what it does after training. Runs that differ in these only share their setup.
RUN_ONLY_FIELDS = {
    "seeds": True,
    "simulated_seconds": True,
    "chunk_blocks": True,
    "null_control": True,
    "unseen_stiffness": True,
    "final_policy": True,
    "task": {"stiffness"},
}


@programs.memoized(lambda config, stiffness, null_control=False: (
    type(config).__name__, config.model_dump_json(exclude=RUN_ONLY_FIELDS), float(stiffness),
    bool(null_control),
))  # fmt: skip
def force_setup(config, stiffness: float, null_control: bool = False) -> bf.ForceSetup:
    """The run of a ``ForceConfig`` at one stiffness (its learner sized to the inputs).
    Equal configurations get the same setup object, and so the same compiled programs
    (``armrl.train.programs``)."""
    k_range = config.train_stiffness_range
    draw = config.train_desired_force
    file_arm = config.task.arm.model is not None
    contact_frame = file_arm or config.contact_frame
    return bf.make_setup(
        config.base,
        config.task.file_arm_params(stiffness) if file_arm else config.task.params(stiffness),
        config.learner.td_config(
            fb.n_features(
                config.time_feature,
                config.set_point_lookahead,
                contact_frame=contact_frame,
                speed_integral=config.speed_integral,
            ),
            null_control=null_control,
        ),
        config.control_period,
        config.max_trials,
        config.force_rate_scale,
        None if k_range is None else tuple(k_range),
        config.anneal_force_error,
        config.tip_force_action,
        config.force_rate_asinh,
        config.time_feature,
        config.actor_substeps,
        config.noise_hold,
        config.set_point_lookahead,
        None if draw is None else (draw.low, draw.high, draw.segments, draw.min_hold),
        None if config.train_distribution is None else config.train_distribution.spec(),
        contact_frame=contact_frame,
        gain_action=config.gain_action,
        base_gains=config.base_gains.values() or None,
        speed_integral=config.speed_integral,
    )


def task_json(task, stiffness: float | None = None) -> dict[str, Any]:
    """A ``[task]`` table as the policy header holds it (the ``ForceTask`` schema), at one
    ``stiffness`` [N/m] where the table lists several."""
    data = task.model_dump(mode="json")
    if stiffness is not None:
        data["stiffness"] = float(stiffness)
    return data


def force_policy_header(
    config,
    task,
    stiffness: float,
    seed: int,
    kind: str,
    learner: dict[str, Any],
    period_steps: int,
    base: dict[str, Any] | None = None,
    base_name: str = "none",
    noise_hold: int | None = None,
) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's force policy of ``kind`` (every force
    learner's): ``task`` the trained ``BlockTask``, ``learner`` its constants; ``noise_hold``
    where the learner has one (the TD learner)."""
    from armrl import __version__
    from armrl.policy import OBSERVATION_FIELDS

    plant = task.task.plant
    k_range = config.train_stiffness_range
    header: dict[str, Any] = {
        "kind": kind,
        "armrl": __version__,
        "learner": learner,
        "period_steps": period_steps,
    }
    if noise_hold is not None:
        header["noise_hold"] = noise_hold
    return header | {
        "physics_dt_s": float(plant.dt),
        "control_period_s": period_steps * float(plant.dt),
        "features": {
            "force_rate_scale": task.force_rate_scale,
            "force_rate_asinh": task.force_rate_asinh,
            "time_feature": task.time_feature,
            "tip_force_action": task.tip_force_action,
            "set_point_lookahead": task.set_point_lookahead,
            # only where set: the files of runs without it stay as they were
            **({"contact_frame": True} if task.contact_frame else {}),
            **({"gain_action": True} if task.gain_action else {}),
            **({"speed_integral": True} if task.speed_integral else {}),
        },
        "base": base,
        "base_name": base_name,
        **_arm_entries(config.task, plant),
        "task": task_json(config.task, stiffness),
        "train_stiffness_range": None if k_range is None else list(k_range),
        "trained": {
            "family": config.family,
            "seed": seed,
            "desired_force_draw": None
            if config.train_desired_force is None
            else config.train_desired_force.model_dump(),
            **_distribution_entry(config),
        },
        "observation": OBSERVATION_FIELDS,
        "action": "[N] tip force along n, t (2,)"
        if task.tip_force_action
        else "[N·m] joint torques (2,)",
    }


def _arm_entries(task_config, plant) -> dict[str, Any]:
    """The header's ``arm`` and ``plant``: the paper arm's numbers, or an arm file's path,
    sha256, tip and joint count (``armrl.policy.header.file_arm_to_json``)."""
    from armrl.policy.header import arm_to_json, file_arm_to_json

    if task_config.arm.model is None:
        integration = {"integrator": plant.integrator, "substeps": plant.substeps}
        return {"arm": arm_to_json(plant.arm), "plant": integration | {"trig": plant.trig}}
    arm = file_arm_to_json(task_config.arm.model, task_config.arm.tip, plant.arm.dof)
    return {"arm": arm, "plant": {"integrator": plant.integrator, "substeps": plant.substeps}}


def _distribution_entry(config) -> dict[str, Any]:
    """The header's record of a training distribution (nothing where there is none: the
    files of a run without one stay as they were)."""
    drawn = getattr(config, "train_distribution", None)
    return {} if drawn is None else {"distribution": drawn.model_dump(exclude_none=True)}


def _base_entry(base) -> dict[str, Any]:
    """The header's record of the base controller's parameters (a soft start only where set:
    the files of runs without one stay as they were)."""
    entry = base._asdict()
    if entry.get("speed_ramp") == 0.0:
        del entry["speed_ramp"]
    return entry


def policy_header(config, setup: bf.ForceSetup, stiffness: float, seed: int) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's TD force policy."""
    base = setup.task.base
    learner = {
        k: list(v) if isinstance(v, tuple) else v for k, v in setup.learner._asdict().items()
    }
    return force_policy_header(
        config,
        setup.task,
        stiffness,
        seed,
        "td-force",
        learner,
        setup.period_steps,
        base=None if base is None else _base_entry(base),
        base_name=config.base,
        noise_hold=setup.noise_hold,
    )


def write_policies(
    folder: Path, config, setup: bf.ForceSetup, carry, seeds, actor, kept: list[int]
) -> None:
    """One policy file per seed, ``folder/seed<N>.policy`` (``armrl.policy``): the learner's
    last state with the actor it keeps (``kept_actors``: ``actor`` batched over seeds, taken
    after ``kept`` trials, which the header records where the rule is not the last actor)."""
    from armrl import policy

    stiffness = float(setup.task.task.plant.surface.stiffness)
    from armrl.policy import force as force_policy

    for i, seed in enumerate(seeds):
        learner = jax.tree.map(lambda w, i=i: w[i], carry.learner)
        learner = learner._replace(actor=jax.tree.map(lambda w, i=i: w[i], actor))
        arrays = force_policy.named_arrays(learner.actor)
        arrays.update(
            {f"critic/{k}": v for k, v in force_policy.named_arrays(learner.critic).items()}
        )
        arrays["success"] = np.ravel(learner.success)[:1]
        header = policy_header(config, setup, stiffness, seed)
        if config.final_policy != "last":
            header["trained"]["final_policy"] = {"rule": config.final_policy, "trial": kept[i]}
        policy.save(Path(folder) / f"seed{seed}.policy", header, arrays)


def run_force(out, config, progress: bool = True, observe=None) -> dict[str, Path]:
    """Train the TD learner (and its null control) at each stiffness; judge; write the run,
    one policy per seed under ``policies/k<stiffness>/``. Each training checkpoints into
    ``checkpoints/``; a rerun into the same folder continues from them. ``observe(index,
    carry, done, blocks)`` sees the learner's carry after every chunk at the index-th
    stiffness."""
    from armrl.config import to_toml
    from armrl.runs import atomic_write_text, write_run

    seeds = list(range(config.seeds))
    started = time.perf_counter()
    results: dict[str, Any] = {}
    for stiffness in config.task.stiffness:  # a bad option fails here, before anything is written
        force_setup(config, stiffness)
    out = Path(out)
    text = to_toml(config)
    run_id = hashlib.sha256(text.encode()).hexdigest()
    previous = out / "config.toml"
    if (out / "checkpoints").is_dir() and previous.is_file() and previous.read_text() != text:
        raise ConfigError(
            "--out",
            str(out),
            "holds a run with another configuration; choose a new folder, or "
            "`armrl train --resume` that run",
        )
    atomic_write_text(previous, text)
    for index, stiffness in enumerate(config.task.stiffness):
        variants = [("learner", False)] + ([("null_control", True)] if config.null_control else [])
        block: dict[str, Any] = {}
        for name, null in variants:
            setup = force_setup(config, stiffness, null)
            cfg = setup.learner
            label = f"k={stiffness:g} {name}"
            t0 = time.perf_counter()
            carry = bf.train_force(
                setup,
                seeds,
                config.simulated_seconds,
                label,
                progress,
                checkpoint=out / "checkpoints" / f"k{stiffness:g}-{name}.ckpt",
                run_id=f"{run_id}/{label}",
                chunk_blocks=config.chunk_blocks,
                observe=None
                if observe is None or null
                else lambda carry, done, blocks, i=index: observe(i, carry, done, blocks),
            )
            wall = time.perf_counter() - t0
            metrics, trials = np.asarray(carry.metrics), np.asarray(carry.trial)
            last = _deterministic(setup, carry.learner.actor)
            windowed = config.base == "none" or config.final_policy == "best"
            windows = [
                _window(setup, carry, i) if windowed else NO_WINDOW for i in range(len(seeds))
            ]
            actor, kept = kept_actors(setup, carry, last, windows, config.final_policy)
            final = last if config.final_policy == "last" else _deterministic(setup, actor)
            if not null:
                folder = out / "policies" / f"k{stiffness:g}"
                write_policies(folder, config, setup, carry, seeds, actor, kept)
            untrained = td.init(cfg, jax.random.key(0)).actor  # outputs zero: the base alone
            base_row = _deterministic(setup, jax.tree.map(lambda w: w[None], untrained))[0]
            per_seed = {}
            for i, seed in enumerate(seeds):
                n = min(int(trials[i]), setup.max_trials)
                row = {k: metrics[i, :n, j].tolist() for j, k in enumerate(METRIC_KEYS)}
                row["end_reason"] = _end_codes(metrics[i, :n]).tolist()
                row["first_success_trial"] = bf.first_success(metrics[i], n, setup.success)
                row["trials"] = int(trials[i])
                row["final"] = _row(final[i], setup)
                row["final_policy_trial"] = kept[i]
                row["relapse"] = (
                    relapse_check(windows[i][1], setup.success) if config.base == "none" else None
                )
                row["finite_weights"] = bool(
                    bt.finite_weights(jax.tree.map(lambda w, i=i: w[i], carry.learner))
                )
                per_seed[str(seed)] = row
            unseen = {}
            if config.base == "none":
                for k in config.unseen_stiffness:
                    other = force_setup(config, k, null).task
                    rows = _deterministic(setup, actor, other)
                    unseen[f"{k:g}"] = [_row(r, setup) for r in rows]
            block[name] = {
                "seeds": per_seed,
                "base_alone": _row(base_row, setup),
                "unseen_stiffness": unseen,
                "wall_clock_s": wall,
                "blocks_per_s": carry.trial.shape[0]
                * round(config.simulated_seconds / config.control_period)
                / max(wall, 1e-9),
            }
            first = [r["first_success_trial"] for r in per_seed.values()]
            block[name]["criteria"] = _force_criteria(
                config, per_seed, base_row, unseen, float(setup.task.task.desired_force)
            )
            if progress:
                print(
                    f"  {label}: first successes {first}, "
                    f"criteria {block[name]['criteria']['summary']}",
                    file=sys.stderr,
                )
        results[f"{stiffness:g}"] = block
    summary = {
        "experiment": f"force-{config.base}",
        "end_reason_codes": list(TRIAL_END_REASONS),
        "wall_clock_s": time.perf_counter() - started,
        "stiffness": results,
    }
    files = write_run(out, config, summary)
    files["policies"] = out / "policies"
    files.update(draw_force_figures(out, summary))
    return files


def draw_force_figures(out: Path, summary: dict) -> dict[str, Path]:
    """The force error and the survival per trial of every training in a force run's summary,
    a band over seeds per curve (`armrl plot RUN` redraws them from summary.json)."""
    from armrl.report import figures
    from armrl.runs import save_figure

    force_curves, survival_curves = {}, {}
    for stiffness, block in summary["stiffness"].items():
        for name, entry in block.items():
            rows = list(entry["seeds"].values())
            n_min = max(1, min(len(r["survival_s"]) for r in rows))
            label = f"k={stiffness} {name}"
            force_curves[label] = np.stack(
                [np.asarray(r["mean_abs_force_error_N"][:n_min]) for r in rows]
            )
            survival_curves[label] = np.stack([np.asarray(r["survival_s"][:n_min]) for r in rows])
    out = Path(out)
    return {
        "force_error": save_figure(
            figures.learning_curves(
                force_curves, None, "trial", "mean |F - Fd| [N]", "Force error per trial (online)"
            ),
            out / "force_error_per_trial.png",
        ),
        "survival": save_figure(
            figures.learning_curves(
                survival_curves, None, "trial", "time before failure [s]", "Survival per trial"
            ),
            out / "survival_per_trial.png",
        ),
    }


#: The numeric criteria of a force run (``summary.json``: stiffness / k / learner / criteria), by
#: base: what ``_force_criteria`` writes and a sweep may optimise.
CRITERIA = {
    "none": (
        "median_trials_to_first_success",
        "seeds_with_success",
        "final_pass",
        "final_force_error_N",
        "relapse_pass_rate",
    ),
    "hybrid": (
        "force_error_cut",
        "min_cut",
        "force_error_cut_full_trial",
        "min_cut_full_trial",
        "final_force_error_N",
        "final_force_error_full_trial_N",
        "final_pass",
    ),
}


def criteria_names(config) -> tuple[str, ...]:
    """The criteria a ``ForceConfig`` run's summary holds (the registry's ``criteria``)."""
    return CRITERIA["none" if config.base == "none" else "hybrid"]


def _force_criteria(config, per_seed, base_row, unseen, desired_force=1.0) -> dict[str, Any]:
    rows = list(per_seed.values())
    final_force = [r["final"]["mean_abs_force_error_N"] for r in rows]
    crit: dict[str, Any] = {
        "final_force_error_N": summary_ci(final_force),
        "final_pass": sum(r["final"]["success"] for r in rows),
        "seeds": len(rows),
    }
    if config.base == "none":
        firsts = [r["first_success_trial"] for r in rows]
        crit["seeds_with_success"] = sum(f is not None for f in firsts)
        crit["median_trials_to_first_success"] = median_first_success(firsts)
        rates = [r["relapse"]["pass_rate"] for r in rows if r["relapse"]["pass_rate"] is not None]
        crit["relapse_pass_rate"] = summary_ci(rates) if rates else None
        crit["unseen_pass"] = {k: sum(x["success"] for x in v) for k, v in unseen.items()}
        crit["summary"] = (
            f"{crit['seeds_with_success']}/{len(rows)} seeds succeed, median first success "
            f"{crit['median_trials_to_first_success']}, final pass {crit['final_pass']}/"
            f"{len(rows)}, final |eF| {np.mean(final_force):.3f} N"
        )
    else:
        base = float(base_row[1])
        cuts = [1.0 - f / base for f in final_force]
        crit["base_force_error_N"] = base
        crit["force_error_cut"] = summary_ci(cuts)
        crit["min_cut"] = float(min(cuts))
        # The same cut with every row judged on the full 10 s (steps after the end: |eF| = Fd).
        base_full = full_trial_force_error(base_row, desired_force)
        full = [r["final"]["mean_abs_force_error_full_trial_N"] for r in rows]
        cuts_full = [1.0 - f / base_full for f in full]
        crit["base_force_error_full_trial_N"] = base_full
        crit["final_force_error_full_trial_N"] = summary_ci(full)
        crit["force_error_cut_full_trial"] = summary_ci(cuts_full)
        crit["min_cut_full_trial"] = float(min(cuts_full))
        crit["summary"] = (
            f"base |eF| {base:.4f} N, learned {np.mean(final_force):.4f} N, cut "
            f"{100 * np.mean(cuts):.0f}% (min {100 * min(cuts):.0f}%); over the full 10 s: "
            f"base {base_full:.4f} N, cut {100 * np.mean(cuts_full):.0f}% "
            f"(min {100 * min(cuts_full):.0f}%)"
        )
    return crit
