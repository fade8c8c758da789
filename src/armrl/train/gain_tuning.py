"""Tuning the conventional force controller over a task distribution: `armrl tune-gains`.

The damped PID of ``armrl.control.force`` was designed on massless springs. Over a task
distribution (``[train_distribution]``: surfaces with mass, damping, friction, a noisy sensor)
its gains can be chosen again, as a control engineer would before adding a learner:

1. draw ``tasks`` tasks from the distribution with ``seed`` (below ``MIN_SUITE_SEED``: a
   training draw, never a held-out suite's; ``armrl.train.suite``);
2. run the controller alone, one deterministic 10 s trial per task, for every combination of
   the factors on the design's kp_force, ki_force and kd_normal (the force loop) and kp_speed
   and ki_speed (the speed loop), and of the soft starts of its speed set point
   (``speed_ramp`` [s]; ``armrl.control.force.ramped``) (one compiled ``vmap``);
3. per combination: tasks passed (the success test), the median mean |F - Fd| [N], the median
   over tasks of the cut 1 - e / e_design, and the tasks the design passes that it fails;
4. keep the combination with the largest median cut among those that lose no task the design
   holds (``keep``: "pass", the success test; "survival", a trial lasting its 10 s); the
   design itself, cut 0, qualifies.

Written: ``gains.json`` (every combination), ``gains.md`` (its table) and ``base-gains.toml``
(the kept gains as a ``[base_gains]`` table for a force config: ``base_gains``).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl import policy as pol
from armrl.learn.networks import init_mlp
from armrl.tasks import distribution as dist
from armrl.tasks import force_blocks as fb
from armrl.train import evaluate as ev
from armrl.train import suite as su

#: the gains the factors multiply
TUNED = ("kp_force", "ki_force", "kd_normal", "kp_speed", "ki_speed")
#: a combination: the factors on ``TUNED``, then the soft start [s]
AXES = (*TUNED, "speed_ramp")
DESIGN = (1.0,) * len(TUNED) + (0.0,)  #: the design's combination


def combinations(config) -> list[tuple[float, ...]]:
    """Every combination (in ``AXES``' order) of the config's lists, in order."""
    return list(itertools.product(*(getattr(config, name) for name in AXES)))


def _gains(design, combination) -> dict[str, Any]:
    """The controller's fields of a combination: each tuned gain the design's times its
    factor, and the soft start."""
    gains = {n: getattr(design, n) * combination[i] for i, n in enumerate(TUNED)}
    return gains | {"speed_ramp": combination[len(TUNED)]}


def _alone_spec(task, design) -> pol.PolicySpec:
    """The controller alone as a policy (no learner output) on ``task``; its gains traced."""
    return pol.PolicySpec(
        kind="td-force",
        period_steps=1,
        dt=float(task.plant.dt),
        desired_force=float(task.desired_force),
        desired_speed=float(task.desired_speed),
        q0=tuple(float(a) for a in np.asarray(task.q0)),
        action_scale=(0.0, 0.0),
        base=design,
    )


def rows(config) -> tuple[np.ndarray, list[tuple[float, ...]], float]:
    """rows[combination, task] (the ``force_trial`` metrics row) of the controller alone, the
    combinations, and the trial length [s]."""
    spec = config.train_distribution.spec()
    task = config.task.params(config.task.stiffness[0])
    base = dist.as_profiles(dist.with_models(task, spec))
    design = fb.base_controller(config.base, task)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(config.seed), i))(
        jnp.arange(config.tasks)
    )
    draws = jax.jit(jax.vmap(lambda k: dist.draw(spec, k)))(keys)
    steps = max(1, round(config.task.duration / float(task.plant.dt)))
    spec0 = _alone_spec(task, design)
    n_in = fb.n_features()
    weights = jax.tree.map(jnp.zeros_like, init_mlp(jax.random.key(0), (n_in, 1, 2)))
    grid = combinations(config)

    def one(factors, d):
        drawn = dist.trial_params(base, d)
        s = su._on_task(spec0._replace(base=design._replace(**_gains(design, factors))), drawn)
        row, _ = ev.force_trial(s, weights, drawn, steps)
        return row

    program = jax.jit(jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None)))
    out = np.asarray(program(jnp.asarray(grid, dtype=float), draws))
    return out, grid, float(config.task.duration)


def table(config) -> dict[str, Any]:
    """The tuning's result (the module docstring's steps 2-4)."""
    out, grid, duration = rows(config)
    design = fb.base_controller(config.base, config.task.params(config.task.stiffness[0]))
    judged = [[ev.row_dict(r, duration) for r in c] for c in out]
    passes = np.asarray([[r["pass"] for r in c] for c in judged])
    lasts = np.asarray([[r["end_reason"] == "timeout" for r in c] for c in judged])
    held = passes if config.keep == "pass" else lasts
    error = out[..., 1]
    ref = grid.index(DESIGN)
    entries = []
    for i, factors in enumerate(grid):
        entries.append(
            {
                "factors": dict(zip(TUNED, factors[: len(TUNED)], strict=True)),
                # 12 significant digits: 3 x 1.2 is 3.6, not 3.5999999999999996
                "gains": {n: float(f"{v:.12g}") for n, v in _gains(design, factors).items()},
                "passed": int(passes[i].sum()),
                "median_abs_force_error_N": float(np.median(error[i])),
                "median_cut_vs_design": su.median_cut(error[i], error[ref]),
                "design_passes_and_this_fails": int((passes[ref] & ~passes[i]).sum()),
                "lasted": int(lasts[i].sum()),
                "design_lasts_and_this_ends": int((lasts[ref] & ~lasts[i]).sum()),
                "lost": int((held[ref] & ~held[i]).sum()),
            }
        )
    kept = max(
        (e for e in entries if e["lost"] == 0),
        key=lambda e: e["median_cut_vs_design"],
    )
    return {
        "base": config.base,
        "design": {n: float(getattr(design, n)) for n in AXES},
        "tasks": config.tasks,
        "seed": config.seed,
        "keep": config.keep,
        "combinations": entries,
        "kept": kept,
    }


def _markdown(result: dict[str, Any]) -> str:
    lines = [
        f"# Gains of the conventional controller ({result['base']}) over {result['tasks']} "
        f"training draws (seed {result['seed']})",
        "",
        "| " + " | ".join(TUNED) + " | speed_ramp [s] | tasks passed | median mean abs(F - Fd) "
        "[N] | median cut | design passes, this fails | trials lasting 10 s | design lasts, "
        "this ends |",
        "|" + "---|" * (len(AXES) + 6),
    ]
    for e in result["combinations"]:
        g = e["gains"]
        lines.append(
            "| " + " | ".join(f"{g[n]:g}" for n in AXES) + f" | {e['passed']} | "
            f"{e['median_abs_force_error_N']:.4f} | {e['median_cut_vs_design']:.1%} | "
            f"{e['design_passes_and_this_fails']} | {e['lasted']} | "
            f"{e['design_lasts_and_this_ends']} |"
        )
    k = result["kept"]
    lines += [
        "",
        f"Kept (losing no task the design holds by {result['keep']}): {k['gains']} (median "
        f"cut {k['median_cut_vs_design']:.1%})",
        "",
    ]
    return "\n".join(lines)


def _toml(result: dict[str, Any]) -> str:
    kept = result["kept"]["gains"]
    lines = [
        f"# `armrl tune-gains`: {result['tasks']} training draws, seed {result['seed']}, kept "
        f"by {result['keep']}; median cut {result['kept']['median_cut_vs_design']:.1%} "
        "against the design",
        "[base_gains]",
    ]
    # every field, the design's too: the table replaces a config's whole [base_gains]
    lines += [f"{n} = {kept[n]!r}" for n in AXES]
    return "\n".join(lines) + "\n"


def run_tuning(out: Path, config, progress=None) -> dict[str, Path]:
    """The force-gains family's runner: the tuning (module docstring) and its three files."""
    from armrl.runs import atomic_write_text, write_json

    del progress
    out = Path(out)
    result = table(config)
    return {
        "gains": write_json(out / "gains.json", result),
        "table": atomic_write_text(out / "gains.md", _markdown(result)),
        "base_gains": atomic_write_text(out / "base-gains.toml", _toml(result)),
    }
