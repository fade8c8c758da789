"""Sec. 5 compensators and peers on trajectory tracking (`armrl tracking`): ILC, FEL,
FEL + ILC, regressor FEL, adaptive feed-forward, the TD compensator, computed torque and
doubled / tripled gains, each judged as its RMS error over the controller alone's.

Every number in summary.json comes from a deterministic run unless its name says ``online``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl.control.computed_torque import REGRESSOR_PARAMETERS, regressor_parameters
from armrl.control.joint import scaled
from armrl.errors import ConfigError
from armrl.learn import fel, ilc, networks, rls
from armrl.stats import summary_ci
from armrl.tasks.trajectory_tracking import rms
from armrl.train import iterations as bt
from armrl.train import td_tracking as tdt
from armrl.train.srv_tracking import run_alone


def tracking_policy_header(
    compensator: str, exp: int, task, ctrl, seed: int, **extra: Any
) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's Sec. 5 compensator (kind ``tracking``)."""
    from armrl import __version__
    from armrl.policy.tracking import OBSERVATION_FIELDS, TIME_INDEXED, plant_header

    header = {
        "kind": "tracking",
        "armrl": __version__,
        "compensator": compensator,
        "controller": {"kind": ctrl.kind},
        "plant": plant_header(task.plant),
        "physics_dt_s": float(task.plant.dt),
        "task": {"experiment": exp, "case": "trained"},
        "trained": {"family": "tracking", "seed": seed},
        "observation": OBSERVATION_FIELDS,
        "action": f"[N·m] motor torques ({int(task.theta_d.shape[-1])},)",
        **extra,
    }
    if compensator in TIME_INDEXED:
        header["valid_for"] = "the trained trajectory only: u_ff(k) is indexed by time"
    return header


def task_setup(config) -> dict[str, Any]:
    """What a policy header keeps of a ``TrackingConfig`` to rebuild its trained task and
    unseen cases (``armrl evaluate RUN --set case=NAME``)."""
    from armrl.train import iterations as it

    data = config.model_dump(include={"trajectory", "duration", "load", "friction", "unseen"})
    if config.unseen is None:
        data["unseen"] = [c.model_dump() for c in it.standard_cases(config.experiment)]
    return data


def tracking_policy_arrays(task, ctrl, **learned) -> dict[str, np.ndarray]:
    """The arrays of a tracking policy: the trajectory, the controller, what was learned."""
    arrays = {
        "theta_d": task.theta_d,
        "ka": task.ka,
        "u_max": task.u_max,
        "kp": ctrl.kp,
        "ki": ctrl.ki,
        "kd": ctrl.kd,
    }
    if task.rate_d is not None:
        arrays["rate_d"], arrays["accel_d"] = task.rate_d, task.accel_d
    if learned.get("u_ff") is not None:
        arrays["u_ff"] = learned["u_ff"]
    if learned.get("fel") is not None:
        p = learned["fel"]
        arrays.update(networks.named_arrays(p.net, "fel/"))
        arrays["fel/skip"] = p.skip
    if learned.get("w") is not None:
        arrays["w"] = learned["w"]
    if learned.get("actor") is not None:
        arrays.update(networks.named_arrays(learned["actor"], "actor/"))
    return {k: np.asarray(v) for k, v in arrays.items()}


def _seed(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def run_tracking(out, config, progress: bool = True) -> dict[str, Path]:
    """Every configured method on experiment 1 or 2; ratios to the controller alone."""
    from armrl.report import figures
    from armrl.runs import save_figure, write_run

    exp = config.experiment
    scale = config.td_torque_scale
    if scale is not None and len(scale) != exp:  # experiment 1: one joint; 2: two
        raise ConfigError("td_torque_scale", scale, f"needs one value per joint ({exp})")
    task, ctrl = bt.config_task(config)
    base = rms(run_alone(task, ctrl).e)
    unseen = bt.config_cases(config)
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
            "ratio": [summary_ci(ratios[:, j]) for j in range(ratios.shape[1])],
            "wall_clock_s": wall,
        }
        if unseen_ratios:
            entry["unseen_ratio"] = {
                k: [
                    summary_ci(np.asarray(v, float).reshape(-1, base.shape[0])[:, j])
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

    out = Path(out)

    def keep(name, per_seed, **extra):
        """One policy per seed, ``policies/<name>/seed<N>.policy``; ``per_seed(i)`` gives
        the learned arrays of seed position i."""
        from armrl import policy

        for i, seed in enumerate(seeds):
            header = tracking_policy_header(name, exp, task, ctrl, seed, **extra)
            header["task"]["setup"] = task_setup(config)
            arrays = tracking_policy_arrays(task, ctrl, **per_seed(i))
            policy.save(out / "policies" / name / f"seed{seed}.policy", header, arrays)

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
        keep("ilc", lambda i: {"u_ff": u})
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
        keep("fel", lambda i: {"fel": _seed(params, i)}, fel_with_state=with_state)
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
        keep(
            "fel_ilc",
            lambda i: {"fel": _seed(p2, i), "u_ff": u2[i]},
            fel_with_state=with_state,
        )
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
        keep("fel_model", lambda i: {"w": w})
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
        keep("fel_model_ilc", lambda i: {"w": w2, "u_ff": u2})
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
        keep("adaptive_ff", lambda i: {"w": w}, identification="off in the file (frozen)")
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
            cfg = tdt.td_config(task, null, alpha=config.td_alpha)
            if config.td_torque_scale is not None:
                cfg = cfg._replace(action_scale=tuple(config.td_torque_scale))
            (states, curve), wall = timed(
                lambda cfg=cfg: jax.jit(
                    jax.vmap(lambda key: tdt.learn_td(task, ctrl, cfg, key, iters, period))
                )(keys)
            )
            evaluate = jax.jit(
                jax.vmap(
                    lambda s, c, cfg=cfg: tdt.td_iteration(
                        c, ctrl, cfg, s, jax.random.key(0), period, False
                    )[1],
                    (0, None),
                )
            )
            extra = {"finite_weights": int(np.sum(np.asarray(jax.vmap(bt.finite_weights)(states))))}
            if not null:
                keep(
                    "td",
                    lambda i, s=states: {"actor": _seed(s.actor, i)},
                    period_steps=period,
                    action_scale=list(cfg.action_scale),
                )
            if config.stability_iterations and not null:
                long_states, _ = jax.jit(
                    jax.vmap(
                        lambda k, cfg=cfg: tdt.learn_td(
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
        "experiment": f"tracking-exp{exp}",
        "iterations": iters,
        "seeds": len(seeds),
        "baseline_rms_error_deg": np.asarray(base).tolist(),
        "unseen_baseline_rms_error_deg": {
            k: np.asarray(v).tolist() for k, v in unseen_base.items()
        },
        "methods": methods,
    }
    files = write_run(out, config, summary)
    if (out / "policies").is_dir():
        files["policies"] = out / "policies"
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
