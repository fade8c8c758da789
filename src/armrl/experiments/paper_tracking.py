"""Paper Sec. 5 in paper mode (`armrl one-link` / `armrl two-link`): PID/PD plus the on-line
SRV compensator of Fig. 8.

What makes the family's numbers: the learning runs of the compensator and of its null control,
and the deterministic runs after them, over seeds (``armrl.train.srv_tracking``, which also
builds the tasks, the controller and the compensator from the config); the summary per seed,
the figures and one policy per seed.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from armrl.tasks.trajectory_tracking import rms
from armrl.train.srv_tracking import build_section5, fig8_agent, learn, run_alone, run_iteration


def write_policies(out, config, experiment, task, ctrl, comp_cfg, results) -> Path:
    """One policy per seed of the learned compensator with its controller (kind ``tracking``,
    compensator ``srv``), ``out/policies/srv/seed<N>.policy``."""
    from armrl import policy
    from armrl.experiments.tracking import tracking_policy_arrays, tracking_policy_header

    res = results["learner"][0]
    folder = Path(out) / "policies" / "srv"
    for i, seed in enumerate(range(config.seeds)):
        actor = jax.tree.map(lambda w, i=i: w[i], res.final.learner.actor)
        header = tracking_policy_header(
            "srv", experiment, task, ctrl, seed, action_scale=list(comp_cfg.action_scale)
        )
        header["task"]["config"] = config.model_dump(mode="json")
        header["trained"]["family"] = config.family
        policy.save(
            folder / f"seed{seed}.policy", header, tracking_policy_arrays(task, ctrl, actor=actor)
        )
    return folder.parent


def run_section5(out, config, progress: bool = True) -> dict[str, Path]:
    """`armrl one-link` / `armrl two-link`: learner, null control and baselines over seeds."""
    from armrl.config import OneLinkConfig
    from armrl.report import figures
    from armrl.runs import save_figure, write_run

    experiment = 1 if isinstance(config, OneLinkConfig) else 2
    task, clean, ctrl, base_cfg = build_section5(config)
    iterations = config.iterations
    seeds = list(range(config.seeds))
    n = int(task.theta_d.shape[-1])
    seeds = list(seeds)
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    started = time.perf_counter()
    results = {}
    for name, null in (("learner", False), ("null_control", True)):
        agent = fig8_agent(ctrl, task, base_cfg._replace(null_control=null))
        res = jax.jit(jax.vmap(lambda k, agent=agent: learn(task, agent, k, iterations)))(keys)
        evaluate = jax.jit(
            jax.vmap(
                lambda state, agent=agent: run_iteration(
                    task, agent, state, jax.random.key(0), False
                )[1]
            )
        )
        results[name] = (res, evaluate(res.final), evaluate(res.initial))
        if progress:
            print(f"  {name}: {iterations} iterations x {len(seeds)} seeds done", file=sys.stderr)
    base, base_clean = run_alone(task, ctrl), run_alone(clean, ctrl)
    wall = time.perf_counter() - started

    per_seed = {}
    for i, seed in enumerate(seeds):
        res, det, before = results["learner"]
        null_res, null_det, _ = results["null_control"]
        per_seed[str(seed)] = {
            "rms_error_deg": np.asarray(res.rms[i]).tolist(),
            "max_error_deg": np.asarray(res.max[i]).tolist(),
            "baseline_rms_error_deg": np.asarray(rms(base.e)).tolist(),
            "baseline_no_disturbance_rms_error_deg": np.asarray(rms(base_clean.e)).tolist(),
            "null_control_rms_error_deg": np.asarray(rms(null_det.e[i])).tolist(),
            "null_control_online_rms_error_deg": np.asarray(null_res.rms[i]).tolist(),
            "initial_rms_error_deg": np.asarray(rms(before.e[i])).tolist(),
            "final_rms_error_deg": np.asarray(rms(det.e[i])).tolist(),
            "final_max_error_deg": np.asarray(jnp.max(jnp.abs(det.e[i]), axis=0)).tolist(),
        }
    summary = {
        "experiment": f"paper-section5-exp{experiment}",
        "iterations": iterations,
        "controller": ctrl.kind,
        "wall_clock_s": wall,
        "seeds": per_seed,
    }
    out = Path(out)
    files = write_run(out, config, summary)
    files["policies"] = write_policies(out, config, experiment, task, ctrl, base_cfg, results)
    t = np.arange(task.theta_d.shape[0]) * float(task.plant.dt)
    det0 = jax.tree.map(lambda x: np.asarray(x[0]), results["learner"][1])
    base_np = jax.tree.map(np.asarray, base)
    theta_d = np.asarray(task.theta_d)
    if experiment == 1:
        figs = {
            "fig10_response": figures.before_after(
                t,
                theta_d[:, 0],
                {
                    "PID, before learning": base_np.theta[:, 0],
                    "PID + compensator, after learning": det0.theta[:, 0],
                },
                "joint 2 angle [deg]",
                "Fig. 10: one link with 3 kg load, response",
            ),
            "fig11_error": figures.before_after(
                t,
                None,
                {"before learning": base_np.e[:, 0], "after learning": det0.e[:, 0]},
                "position error [deg]",
                "Fig. 11: one link, position error",
            ),
        }
    else:
        figs = {
            "fig12_tracking": figures.before_after(
                t,
                theta_d[:, 0],
                {f"θ{j + 1}, after learning": det0.theta[:, j] for j in range(2)},
                "joint angle [deg]",
                "Fig. 12: two links with noise torques, after learning",
            ),
        }
    online = np.asarray(results["learner"][0].rms)
    null_online = np.asarray(results["null_control"][0].rms)
    for j in range(n):
        figs[f"rms_per_iteration_joint{j + 1}"] = figures.learning_curves(
            {"SRV compensator": online[:, :, j], "null control": null_online[:, :, j]},
            float(rms(base.e)[j]),
            "iteration",
            f"RMS error, joint {j + 1} [deg]",
            f"Experiment {experiment}: online RMS error per iteration",
        )
    for name, fig in figs.items():
        files[name] = save_figure(fig, out / f"{name}.png")
    return files
