"""`armrl beyond-force` and `armrl beyond-tracking`: the beyond-the-paper experiments, judged by
the issue's success criteria, with the peers on the same tasks and seeds.

Every number in summary.json comes from a deterministic run (mean action, no exploration, no
learning) unless its name says ``online``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl import beyond_force as bf
from armrl import beyond_tracking as bt
from armrl.controllers.computed_torque import REGRESSOR_PARAMETERS, regressor_parameters
from armrl.errors import ConfigError
from armrl.experiments_tracking import rms, run_alone, scaled
from armrl.learners import fel, ilc, rls, td
from armrl.stats import mean_ci
from armrl.tasks import force_blocks as fb
from armrl.tasks.force_tracking import TRIAL_END_REASONS, TrialEnd

METRIC_KEYS = (
    "survival_s",
    "mean_abs_force_error_N",
    "mean_abs_velocity_error_cm_s",
    "contact_fraction",
)
RELAPSE_WINDOW = 500  #: [trials] the relapse check looks at the last this many trials
CHUNK_BLOCKS = 50_000  #: control blocks per compiled chunk (progress is reported between)


def _row(metrics: np.ndarray) -> dict[str, Any]:
    row = {k: float(metrics[i]) for i, k in enumerate(METRIC_KEYS)}
    row["end_reason"] = TRIAL_END_REASONS[int(_end_codes(metrics[None])[0])]
    row["success"] = bool(bf.passes(jnp.asarray(metrics)))
    return row


def _end_codes(metrics: np.ndarray) -> np.ndarray:
    """Per trial, why it ended: a ``TrialEnd`` code (``TIMEOUT`` for a full 10 s trial)."""
    return np.where(bf.full_trial(metrics), int(TrialEnd.TIMEOUT), metrics[:, 4]).astype(int)


def _ci(values) -> dict[str, float]:
    v = np.asarray(values, float)
    m, h = mean_ci(v)
    return {"mean": float(m), "ci95": float(h) if np.isfinite(h) else None, "n": int(v.size)}


def train_force(setup: bf.ForceSetup, seeds: list[int], seconds: float, label: str, progress):
    """Learn on every seed for ``seconds`` of simulated time; returns the final carry (batched)."""
    from armrl.progress import Progress

    blocks = max(1, round(seconds / (setup.period_steps * float(setup.task.task.plant.dt))))
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    carry = jax.jit(jax.vmap(lambda k: bf.init_carry(setup, k)))(keys)
    chunk = min(CHUNK_BLOCKS, blocks)
    run = jax.jit(jax.vmap(lambda c: bf.train_chunk(setup, c, chunk)))
    bar = Progress(blocks, "blocks", label) if progress else None
    done = 0
    while done < blocks:
        if blocks - done < chunk:  # the tail: one more compile, only at the end
            tail = blocks - done
            carry = jax.jit(jax.vmap(lambda c, n=tail: bf.train_chunk(setup, c, n)))(carry)
            done = blocks
        else:
            carry = run(carry)
            done += chunk
        if bar is not None:
            trials = np.asarray(carry.trial)
            bar(done, f"trials {int(trials.min())}-{int(trials.max())}")
    return carry


def _deterministic(setup: bf.ForceSetup, actors, task: fb.BlockTask | None = None) -> np.ndarray:
    return np.asarray(jax.jit(jax.vmap(lambda a: bf.deterministic_trial(setup, a, task)))(actors))


def _relapse(setup: bf.ForceSetup, carry, seed_index: int) -> dict[str, Any]:
    """Deterministic runs of the actor snapshots taken over the last RELAPSE_WINDOW trials."""
    trials = int(carry.trial[seed_index])
    every = setup.snapshot_every
    n_slots = carry.snapshots[0][0].shape[1]
    first = max(1, -(-(trials - RELAPSE_WINDOW) // every))
    last = min(trials // every, n_slots - 1)
    slots = list(range(first, last + 1))
    if not slots:
        return {"runs": 0, "pass_rate": None}
    actors = jax.tree.map(lambda s: s[seed_index, jnp.asarray(slots)], carry.snapshots)
    rows = _deterministic(setup, actors)
    return {"runs": len(slots), "pass_rate": float(np.mean(np.asarray(bf.passes(rows))))}


def force_setup(config, stiffness: float, null_control: bool = False) -> bf.ForceSetup:
    """The run of a ``BeyondForceConfig`` at one stiffness (its learner sized to the inputs)."""
    k_range = config.train_stiffness_range
    return bf.make_setup(
        config.base,
        stiffness,
        config.path,
        config.contact_loss_grace,
        config.learner.td_config(fb.n_features(config.time_feature), null_control=null_control),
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
    )


def run_beyond_force(out, config, progress: bool = True) -> dict[str, Path]:
    """Train the TD learner (and its null control) at each stiffness; judge; write the run."""
    from armrl import figures
    from armrl.runs import save_figure, write_run

    seeds = list(range(config.seeds))
    started = time.perf_counter()
    results: dict[str, Any] = {}
    curves: dict[str, np.ndarray] = {}
    for stiffness in config.stiffness:
        variants = [("learner", False)] + ([("null_control", True)] if config.null_control else [])
        block: dict[str, Any] = {}
        for name, null in variants:
            setup = force_setup(config, stiffness, null)
            cfg = setup.learner
            label = f"k={stiffness:g} {name}"
            t0 = time.perf_counter()
            carry = train_force(setup, seeds, config.simulated_seconds, label, progress)
            wall = time.perf_counter() - t0
            metrics, trials = np.asarray(carry.metrics), np.asarray(carry.trial)
            final = _deterministic(setup, carry.learner.actor)
            untrained = td.init(cfg, jax.random.key(0)).actor  # outputs zero: the base alone
            base_row = _deterministic(setup, jax.tree.map(lambda w: w[None], untrained))[0]
            per_seed = {}
            for i, seed in enumerate(seeds):
                n = min(int(trials[i]), setup.max_trials)
                row = {k: metrics[i, :n, j].tolist() for j, k in enumerate(METRIC_KEYS)}
                row["end_reason"] = _end_codes(metrics[i, :n]).tolist()
                row["first_success_trial"] = bf.first_success(metrics[i], n)
                row["trials"] = int(trials[i])
                row["final"] = _row(final[i])
                row["relapse"] = _relapse(setup, carry, i) if config.base == "none" else None
                row["finite_weights"] = bool(
                    bt.finite_weights(jax.tree.map(lambda w, i=i: w[i], carry.learner))
                )
                per_seed[str(seed)] = row
            unseen = {}
            if config.base == "none":
                for k in config.unseen_stiffness:
                    other = force_setup(config, k, null).task
                    rows = _deterministic(setup, carry.learner.actor, other)
                    unseen[f"{k:g}"] = [_row(r) for r in rows]
            block[name] = {
                "seeds": per_seed,
                "base_alone": _row(base_row),
                "unseen_stiffness": unseen,
                "wall_clock_s": wall,
                "blocks_per_s": carry.trial.shape[0]
                * round(config.simulated_seconds / config.control_period)
                / max(wall, 1e-9),
            }
            first = [r["first_success_trial"] for r in per_seed.values()]
            block[name]["criteria"] = _force_criteria(config, per_seed, base_row, unseen)
            n_min = max(1, min(len(r["survival_s"]) for r in per_seed.values()))
            curves[f"{label}"] = np.stack(
                [np.asarray(r["mean_abs_force_error_N"][:n_min]) for r in per_seed.values()]
            )
            curves[f"{label} survival"] = np.stack(
                [np.asarray(r["survival_s"][:n_min]) for r in per_seed.values()]
            )
            if progress:
                print(
                    f"  {label}: first successes {first}, "
                    f"criteria {block[name]['criteria']['summary']}",
                    file=sys.stderr,
                )
        results[f"{stiffness:g}"] = block
    summary = {
        "experiment": f"beyond-force-{config.base}",
        "end_reason_codes": list(TRIAL_END_REASONS),
        "wall_clock_s": time.perf_counter() - started,
        "stiffness": results,
    }
    out = Path(out)
    files = write_run(out, config, summary)
    force_curves = {k: v for k, v in curves.items() if not k.endswith("survival")}
    survival_curves = {
        k[: -len(" survival")]: v for k, v in curves.items() if k.endswith("survival")
    }
    files["force_error"] = save_figure(
        figures.learning_curves(
            force_curves, None, "trial", "mean |F - Fd| [N]", "Force error per trial (online)"
        ),
        out / "force_error_per_trial.png",
    )
    files["survival"] = save_figure(
        figures.learning_curves(
            survival_curves, None, "trial", "time before failure [s]", "Survival per trial"
        ),
        out / "survival_per_trial.png",
    )
    return files


def _force_criteria(config, per_seed, base_row, unseen) -> dict[str, Any]:
    rows = list(per_seed.values())
    final_force = [r["final"]["mean_abs_force_error_N"] for r in rows]
    crit: dict[str, Any] = {
        "final_force_error_N": _ci(final_force),
        "final_pass": sum(r["final"]["success"] for r in rows),
        "seeds": len(rows),
    }
    if config.base == "none":
        firsts = [r["first_success_trial"] for r in rows]
        found = sorted(f for f in firsts if f is not None)
        crit["seeds_with_success"] = len(found)
        # Seeds that never succeeded count as later than any that did (median over all seeds).
        padded = sorted(found + [float("inf")] * (len(rows) - len(found)))
        median = (
            padded[len(padded) // 2]
            if len(padded) % 2
            else (0.5 * (padded[len(padded) // 2 - 1] + padded[len(padded) // 2]))
        )
        crit["median_trials_to_first_success"] = None if median == float("inf") else median
        rates = [r["relapse"]["pass_rate"] for r in rows if r["relapse"]["pass_rate"] is not None]
        crit["relapse_pass_rate"] = _ci(rates) if rates else None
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
        crit["force_error_cut"] = _ci(cuts)
        crit["min_cut"] = float(min(cuts))
        crit["summary"] = (
            f"base |eF| {base:.4f} N, learned {np.mean(final_force):.4f} N, cut "
            f"{100 * np.mean(cuts):.0f}% (min {100 * min(cuts):.0f}%)"
        )
    return crit


# ---------------------------------------------------------------- Section 5


def run_beyond_tracking(out, config, progress: bool = True) -> dict[str, Path]:
    """Every configured method on experiment 1 or 2; ratios to the controller alone."""
    from armrl import figures
    from armrl.runs import save_figure, write_run

    exp = config.experiment
    scale = config.td_torque_scale
    if scale is not None and len(scale) != exp:  # experiment 1: one joint; 2: two
        raise ConfigError("td_torque_scale", scale, f"needs one value per joint ({exp})")
    task, ctrl = bt.experiment_task(exp)
    base = rms(run_alone(task, ctrl).e)
    unseen = bt.unseen_cases(exp)
    unseen_base = {name: rms(run_alone(c, ctrl).e) for name, c in unseen.items()}
    seeds = list(range(config.seeds))
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    iters = config.iterations
    with_state = exp == 2
    ilc_params = ilc.ILCParams(config.ilc_kp, config.ilc_kd, config.ilc_lead, config.ilc_q_filter)
    fel_cfg = bt.fel_config(task, with_state, config.fel_lr)
    methods: dict[str, Any] = {}
    curves: dict[str, np.ndarray] = {}

    def record(name, ratios, unseen_ratios=None, curve=None, wall=0.0, extra=None):
        ratios = np.asarray(ratios, float).reshape(-1, base.shape[0])
        entry = {
            "ratio_per_seed": ratios.tolist(),
            "ratio": [_ci(ratios[:, j]) for j in range(ratios.shape[1])],
            "wall_clock_s": wall,
        }
        if unseen_ratios:
            entry["unseen_ratio"] = {
                k: [
                    _ci(np.asarray(v, float).reshape(-1, base.shape[0])[:, j])
                    for j in range(base.shape[0])
                ]
                for k, v in unseen_ratios.items()
            }
        if curve is not None:
            c = np.asarray(curve, float).reshape(-1, iters, base.shape[0]) / np.asarray(base)
            entry["online_ratio_curve_mean"] = c.mean(axis=0).tolist()
            curves[name] = c
        entry.update(extra or {})
        methods[name] = entry
        if progress:
            print(f"  {name}: ratio {np.round(ratios.mean(0), 4).tolist()}", file=sys.stderr)

    def over_unseen(evaluate, as_list=False):
        """``evaluate(case)`` as a ratio to the controller alone, per unseen case."""
        ratios = {k: bt.ratio(evaluate(c), unseen_base[k]) for k, c in unseen.items()}
        return {k: np.asarray(v).tolist() for k, v in ratios.items()} if as_list else ratios

    def identified(w):
        """The regressor weights a method learned, beside the true values."""
        return {
            "weights": np.asarray(w).tolist(),
            "weights_names": list(REGRESSOR_PARAMETERS),
            "true_weights": np.asarray(regressor_parameters(task.plant.arm)).tolist(),
        }

    def timed(fn):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        return out, time.perf_counter() - t0

    for factor, name in ((2.0, "pid_x2"), (3.0, "pid_x3")):
        if name in config.methods:
            stronger = scaled(ctrl, factor)
            record(
                name,
                bt.ratio(rms(run_alone(task, stronger).e), base),
                over_unseen(lambda c, g=stronger: rms(run_alone(c, g).e)),
            )
    arm = task.plant.arm
    models = {"ct_exact": ("ct", arm), "pid_ff": ("ff", arm)}
    if exp == 1:
        models["ct_no_load"] = ("ct", arm._replace(m_load=0.0))
    for name, (mode, model) in models.items():
        if name in config.methods:
            record(
                name,
                bt.ratio(rms(bt.rollout_model(task, ctrl, mode, model)), base),
                over_unseen(lambda c, m=mode, a=model: rms(bt.rollout_model(c, ctrl, m, a))),
            )
    if "ilc" in config.methods:
        (u, curve), wall = timed(
            lambda: jax.jit(lambda: bt.learn_ilc(task, ctrl, ilc_params, iters))()
        )
        record(
            "ilc",
            bt.ratio(rms(bt.rollout(task, ctrl, u).e), base),
            over_unseen(lambda c: rms(bt.rollout(c, ctrl, u).e)),
            curve,
            wall,
            {"note": "time-indexed feed-forward: the unseen cases replay the trained u(k)"},
        )
    evaluate_fel = jax.jit(  # FEL weights per seed, on one task
        jax.vmap(lambda p, c: bt.evaluate_fel(c, ctrl, fel_cfg, p, with_state), (0, None))
    )
    if "fel" in config.methods:
        (params, curve), wall = timed(
            lambda: jax.jit(
                jax.vmap(lambda k: bt.learn_fel(task, ctrl, fel_cfg, k, iters, with_state))
            )(keys)
        )
        record(
            "fel",
            bt.ratio(evaluate_fel(params, task), base),
            over_unseen(lambda c: evaluate_fel(params, c)),
            curve,
            wall,
        )
    if "fel_ilc" in config.methods:
        (p2, u2, curve), wall = timed(
            lambda: jax.jit(
                jax.vmap(
                    lambda k: bt.learn_fel_ilc(
                        task, ctrl, fel_cfg, k, iters, with_state, ilc_params
                    )
                )
            )(keys)
        )
        final = jax.jit(
            jax.vmap(lambda p, u: bt.evaluate_fel(task, ctrl, fel_cfg, p, with_state, u))
        )(p2, u2)
        record(
            "fel_ilc",
            bt.ratio(final, base),
            over_unseen(lambda c: evaluate_fel(p2, c)),
            curve,
            wall,
            {
                "note": "unseen cases: the FEL part alone (the ILC residual belongs to the trained "
                "trajectory)"
            },
        )
    model_cfg = fel.ModelFELConfig(lr=config.fel_model_lr)
    evaluate_model = jax.jit(
        lambda w, c, learn=False: bt.evaluate_fel_model(c, ctrl, model_cfg, w, learn=learn),
        static_argnames="learn",
    )
    if "fel_model" in config.methods:  # deterministic (starts at w = 0): one run serves all seeds
        (w, curve), wall = timed(
            lambda: jax.jit(lambda: bt.learn_fel_model(task, ctrl, model_cfg, iters))()
        )
        record(
            "fel_model",
            bt.ratio(evaluate_model(w, task), base),
            over_unseen(lambda c: evaluate_model(w, c)),
            curve,
            wall,
            {
                **identified(w),
                "unseen_ratio_learning_on": {
                    k: np.reshape(v, -1).tolist()
                    for k, v in over_unseen(lambda c: evaluate_model(w, c, learn=True)).items()
                },
                "note": "deterministic; unseen cases frozen (unseen_ratio_learning_on: the "
                "first run of the case with learning on)",
            },
        )
    if "fel_model_ilc" in config.methods:
        (w2, u2, curve), wall = timed(
            lambda: jax.jit(
                lambda: bt.learn_fel_model_ilc(task, ctrl, model_cfg, iters, ilc_params)
            )()
        )
        final = jax.jit(lambda: bt.evaluate_fel_model(task, ctrl, model_cfg, w2, u2))()
        record(
            "fel_model_ilc",
            bt.ratio(final, base),
            over_unseen(lambda c: evaluate_model(w2, c)),
            curve,
            wall,
            {
                "note": "deterministic; unseen cases: the regressor FEL part alone (the ILC "
                "residual belongs to the trained trajectory)"
            },
        )
    if "adaptive_ff" in config.methods:  # deterministic: one run serves all seeds
        rls_cfg = rls.RLSConfig(forgetting=config.rls_forgetting)
        evaluate_adaptive = jax.jit(
            lambda w, c, learn=False: bt.evaluate_adaptive_ff(c, ctrl, rls_cfg, w, learn),
            static_argnames="learn",
        )
        (w, curve), wall = timed(
            lambda: jax.jit(lambda: bt.learn_adaptive_ff(task, ctrl, rls_cfg, iters))()
        )
        record(
            "adaptive_ff",
            bt.ratio(evaluate_adaptive(w, task, learn=True), base),
            over_unseen(lambda c: evaluate_adaptive(w, c, learn=True)),
            curve,
            wall,
            {
                **identified(w),
                "ratio_frozen": np.asarray(bt.ratio(evaluate_adaptive(w, task), base)).tolist(),
                "unseen_ratio_frozen": over_unseen(lambda c: evaluate_adaptive(w, c), True),
                "note": "deterministic; on-line: every case, seen or not, is one run with "
                "identification on, from the trained estimate (ratio_frozen: identification "
                "off)",
            },
        )
    if "td" in config.methods:
        period = max(1, round(config.td_period / float(task.plant.dt)))
        for name, null in (("td", False), ("td_null_control", True)):
            cfg = bt.td_config(task, null, alpha=config.td_alpha)
            if config.td_torque_scale is not None:
                cfg = cfg._replace(action_scale=tuple(config.td_torque_scale))
            (states, curve), wall = timed(
                lambda cfg=cfg: jax.jit(
                    jax.vmap(lambda key: bt.learn_td(task, ctrl, cfg, key, iters, period))
                )(keys)
            )
            evaluate = jax.jit(
                jax.vmap(
                    lambda s, c, cfg=cfg: bt.td_iteration(
                        c, ctrl, cfg, s, jax.random.key(0), period, False
                    )[1],
                    (0, None),
                )
            )
            extra = {"finite_weights": int(np.sum(np.asarray(jax.vmap(bt.finite_weights)(states))))}
            if config.stability_iterations and not null:
                long_states, _ = jax.jit(
                    jax.vmap(
                        lambda k, cfg=cfg: bt.learn_td(
                            task, ctrl, cfg, k, config.stability_iterations, period
                        )
                    )
                )(keys)
                extra["finite_weights_after_stability_run"] = int(
                    np.sum(np.asarray(jax.vmap(bt.finite_weights)(long_states)))
                )
                extra["stability_iterations"] = config.stability_iterations
                extra["ratio_after_stability_run"] = np.asarray(
                    bt.ratio(evaluate(long_states, task), base)
                ).tolist()
            record(
                name,
                bt.ratio(evaluate(states, task), base),
                over_unseen(lambda c, f=evaluate, s=states: f(s, c)),
                curve,
                wall,
                extra,
            )
    summary = {
        "experiment": f"beyond-section5-exp{exp}",
        "iterations": iters,
        "seeds": len(seeds),
        "baseline_rms_error_deg": np.asarray(base).tolist(),
        "unseen_baseline_rms_error_deg": {
            k: np.asarray(v).tolist() for k, v in unseen_base.items()
        },
        "methods": methods,
    }
    out = Path(out)
    files = write_run(out, config, summary)
    for j in range(base.shape[0]):
        fig = figures.learning_curves(
            {k: v[:, :, j] for k, v in curves.items()},
            1.0,
            "iteration",
            f"RMS error / controller alone, joint {j + 1}",
            f"Experiment {exp}: learning curves (online runs)",
        )
        fig.axes[0].set_yscale("log")
        files[f"curves_joint{j + 1}"] = save_figure(fig, out / f"learning_curves_joint{j + 1}.png")
    return files
