"""Held-out evaluation suites: `armrl evaluate RUN --suite NAME`.

A suite (``armrl.config.SuiteConfig``; the named ones in ``armrl/suites/NAME.toml``, or a file)
is a distribution, a seed at or above ``MIN_SUITE_SEED`` (training seeds are below it) and a
number of tasks: task i is ``armrl.tasks.distribution.draw(spec, fold_in(key(seed), i))``, the
draw the training loop uses, with the suite's own keys; then the distribution's corners
(``distribution.corners``). Each task is the policy's trained ``[task]`` with the drawn
fields replaced (``distribution.trial_params``).

Every policy of the run and the conventional controller alone (the damped PID force
controller, ``armrl.control.force``) run one deterministic trial on every task, the whole
suite as one ``vmap`` over tasks (a drawn surface kind is data: ``armrl.sim.surfaces.Switched``).
``--plant mujoco`` runs the same tasks one by one in MuJoCo (its surface, sensor and actuator
models from the same fields).

Written: ``RUN/evaluations/suite-NAME[-plant].json`` and ``.md``: per task its values, per seed
pass, mean |F - Fd| [N], mean |V - Vd| [cm/s] and end reason, and the controller alone's; where
the policies' own conventional controller is not the design (``base_gains``), that controller
alone too (``base_alone``), so that what the learner adds to it is measured.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl import policy as pol
from armrl.errors import ConfigError
from armrl.sim.surfaces import Switched
from armrl.tasks import distribution as dist
from armrl.tasks import profile
from armrl.train import evaluate as ev

SUITES = Path(__file__).parent.parent / "suites"  #: the named suites


def suite_names() -> list[str]:
    return sorted(p.stem for p in SUITES.glob("*.toml"))


def load_suite(name: str):
    """The ``SuiteConfig`` of a named suite or of a suite file; ``ConfigError`` if neither."""
    from armrl import config as cfg

    path = Path(name)
    if not path.is_file():
        path = SUITES / f"{name}.toml"
        if "/" in name or not path.is_file():
            raise ConfigError("--suite", name, f"allowed: {', '.join(suite_names())}, or a file")
    data = cfg.read_toml(path, "--suite")
    try:
        return cfg.load_dict(cfg.SuiteConfig, data)
    except ConfigError as exc:  # a suite file's field, named with the file
        raise ConfigError(f"--suite {name}: {exc.field}", exc.value, exc.allowed) from None


def suite_draws(suite) -> tuple[list[str], dist.Distribution, dist.Draw]:
    """The suite's task names, its distribution and its draws as one batch: the drawn tasks
    (``draw`` on ``fold_in(key(seed), i)``), then the corners."""
    spec = suite.distribution.spec()
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(suite.seed), i))(
        jnp.arange(suite.tasks)
    )
    drawn = jax.jit(jax.vmap(lambda k: dist.draw(spec, k)))(keys)
    names = [f"task{i}" for i in range(suite.tasks)]
    if suite.corners:
        corners = dist.corners(spec)
        names += [f"corner:{n}" for n, _ in corners]
        batch = dist.stack([d for _, d in corners])
        drawn = jax.tree.map(lambda a, b: jnp.concatenate([a, b.astype(a.dtype)]), drawn, batch)
    return names, spec, drawn


def _profile_text(p: profile.Profile) -> str:
    values = [round(float(v), 3) for v in np.atleast_1d(p.values)]
    if float(p.amplitude):
        return f"sine {values[0]:g} ± {float(p.amplitude):.3g} at {float(p.frequency):.2f} Hz"
    if len(set(values)) == 1:
        return f"{values[0]:g}"
    times = [round(float(t), 2) for t in np.atleast_1d(p.times)]
    kind = "ramp" if float(p.linear) else "steps"
    return f"{kind} {values} at {times} s"


def task_values(d: dist.Draw) -> dict[str, Any]:
    """One task's drawn values as plain numbers (a set point: its profile's text and table)."""
    out: dict[str, Any] = {}
    for name in dist.FIELDS:
        value = getattr(d, name)
        if value is None:
            continue
        if isinstance(value, profile.Profile):
            out[name] = _profile_text(value)
            out[f"{name}_profile"] = {k: np.asarray(v).tolist() for k, v in value._asdict().items()}
        elif name == "surface":
            out[name] = dist.SURFACES[int(value)]
        else:
            out[name] = float(value)
    return out


def _on_task(spec: pol.PolicySpec, task) -> pol.PolicySpec:
    """The policy spec reading the task's set points and start angles (traced)."""
    return spec._replace(
        force_profile=task.force_profile, speed_profile=task.speed_profile, q0=task.q0
    )


def own_base_spec(spec: pol.PolicySpec) -> pol.PolicySpec | None:
    """The policies' own conventional controller alone (no learner output), or None where it
    is none or the design's (``evaluate.alone_spec``'s)."""
    alone = ev.alone_spec(spec)
    design = alone.base
    if not isinstance(spec.base, type(design)):
        return None
    set_points = {"desired_force": design.desired_force, "desired_speed": design.desired_speed}
    if spec.base._replace(**set_points) == design:
        return None
    return alone._replace(base=spec.base)


def _suite_program(spec: pol.PolicySpec, steps: int):
    """rows[policy, task] of the policies (stacked weights) on the batch of tasks."""

    def one(weights, base, d):
        task = dist.trial_params(base, d)
        row, _ = ev.force_trial(_on_task(spec, task), weights, task, steps)
        return row

    over_tasks = jax.vmap(one, in_axes=(None, None, 0))
    return jax.jit(jax.vmap(over_tasks, in_axes=(0, None, None)))


def _host_rows(host, policies, base, draws, steps, model) -> tuple[np.ndarray, list[str]]:
    """rows[policy, task] on a host plant (MuJoCo), task by task."""
    n = jax.tree.leaves(draws)[0].shape[0]
    rows = np.zeros((len(policies), n, 5))
    for i in range(n):
        d = jax.tree.map(lambda x, i=i: np.asarray(x[i]), draws)
        task = dist.trial_params(base, d)
        surface = task.plant.surface
        if isinstance(surface, Switched):
            surface = surface.fixed()
        task = task._replace(plant=task.plant.replace(surface=surface))
        on = {
            "desired_force": _host_profile(task.force_profile),
            "desired_speed": _host_profile(task.speed_profile),
            "q0": tuple(float(a) for a in np.asarray(task.q0)),
        }
        for j, p in enumerate(policies):
            rows[j, i] = host.force_trial(p.for_task(**on), task, steps, model)
    return rows


def _host_profile(p: profile.Profile) -> profile.Profile:
    return profile.Profile(
        tuple(float(t) for t in np.atleast_1d(p.times)),
        tuple(float(v) for v in np.atleast_1d(p.values)),
        float(p.linear),
        float(p.amplitude),
        float(p.frequency),
        float(p.phase),
    )


def _stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    force = [r["mean_abs_force_error_N"] for r in rows]
    return {
        "passed": sum(r["pass"] for r in rows),
        "of": len(rows),
        "median_abs_force_error_N": float(np.median(force)),
    }


def evaluate_suite(run: Path, name: str, plant: str = "armrl") -> dict[str, Any]:
    """Every force policy of the run, and the controller alone, on every task of the suite
    ``name`` (see the module docstring); writes the json and markdown tables."""
    from armrl.runs import atomic_write_text, write_json

    suite = load_suite(name)
    host = ev.host_plant(plant)
    model = None
    if host is not None:
        model, _ = host.surface_model([])
    names, spec, draws = suite_draws(suite)
    values = [task_values(jax.tree.map(lambda x, i=i: x[i], draws)) for i in range(len(names))]
    result: dict[str, Any] = {
        "run": str(run),
        "suite": Path(name).stem,
        "plant": plant,
        "seed": suite.seed,
        "drawn_tasks": suite.tasks,
        "corners": suite.corners,
        "distribution": suite.distribution.model_dump(exclude_none=True),
        "groups": {},
    }
    for group, paths in ev.policy_files(run).items():
        policies = [pol.load(p) for p in paths]
        header = policies[0].header
        if header["kind"] == "tracking":
            raise ConfigError(
                "--suite", name, "suites judge force policies; RUN holds tracking ones"
            )
        if "sha256" in header.get("arm", {}):
            raise ConfigError(
                "--suite",
                name,
                f"suites draw the paper arm's tasks; RUN's policies are {header['arm']['model']}'s",
            )
        task_cfg = ev.task_config(header)
        base = dist.as_profiles(dist.with_models(ev.force_task(header, task_cfg), spec))
        steps = max(1, round(task_cfg.duration / float(base.plant.dt)))
        pspec = policies[0].spec
        own = own_base_spec(pspec)
        own_rows = None
        if host is None:
            weights = jax.tree.map(lambda *ws: jnp.stack(ws), *[p.weights for p in policies])
            rows = np.asarray(_suite_program(pspec, steps)(weights, base, draws))
            alone_w = jax.tree.map(lambda w: w[:1], weights)
            alone = np.asarray(_suite_program(ev.alone_spec(pspec), steps)(alone_w, base, draws))[0]
            if own is not None:
                own_rows = np.asarray(_suite_program(own, steps)(alone_w, base, draws))[0]
        else:
            rows = _host_rows(host, policies, base, draws, steps, model)
            zero = [
                pol.ForcePolicy(p.header, p.weights, ev.alone_spec(p.spec)) for p in policies[:1]
            ]
            alone = _host_rows(host, zero, base, draws, steps, model)[0]
            if own is not None:
                mine = [pol.ForcePolicy(p.header, p.weights, own) for p in policies[:1]]
                own_rows = _host_rows(host, mine, base, draws, steps, model)[0]
        seeds = [str(p.header["trained"]["seed"]) for p in policies]
        tasks = []
        for i, task_name in enumerate(names):
            per_seed = {s: ev.row_dict(rows[j, i], task_cfg.duration) for j, s in enumerate(seeds)}
            tasks.append(
                {
                    "task": task_name,
                    "values": values[i],
                    "seeds": per_seed,
                    **_stats(list(per_seed.values())),
                    "controller_alone": ev.row_dict(alone[i], task_cfg.duration),
                    **(
                        {}
                        if own_rows is None
                        else {"base_alone": ev.row_dict(own_rows[i], task_cfg.duration)}
                    ),
                }
            )
        result["groups"][group] = {
            "kind": header["kind"],
            "trained_task": task_cfg.model_dump(),
            "tasks": tasks,
            "summary": summary(tasks, seeds),
        }
    suffix = "" if host is None else f"-{plant}"
    stem = f"suite-{Path(name).stem}{suffix}"
    path = Path(run) / "evaluations" / f"{stem}.json"
    write_json(path, result)
    markdown = Path(run) / "evaluations" / f"{stem}.md"
    atomic_write_text(markdown, to_markdown(result))
    result["file"], result["markdown"] = str(path), str(markdown)
    return result


def median_cut(errors, reference) -> float:
    """The median over tasks of the cut 1 - e / e_ref of the errors ``errors`` against
    ``reference`` [N], task by task (a reference of 0 counted as 1e-12)."""
    errors, reference = np.asarray(errors), np.asarray(reference)
    return float(np.median(1.0 - errors / np.maximum(reference, 1e-12)))


def summary(tasks: list[dict[str, Any]], seeds: list[str]) -> dict[str, Any]:
    """Per seed the fraction of tasks passed; over tasks the median mean |F - Fd| of the
    learner (median over seeds per task) and of the controller alone; the tasks the controller
    alone passes that a seed fails."""
    per_seed = {s: float(np.mean([t["seeds"][s]["pass"] for t in tasks])) for s in seeds}
    learner = [
        float(np.median([t["seeds"][s]["mean_abs_force_error_N"] for s in seeds])) for t in tasks
    ]
    alone = [t["controller_alone"]["mean_abs_force_error_N"] for t in tasks]
    alone_pass = [t["controller_alone"]["pass"] for t in tasks]
    worse = sum(
        any(not t["seeds"][s]["pass"] for s in seeds) and t["controller_alone"]["pass"]
        for t in tasks
    )
    own = {}
    if all("base_alone" in t for t in tasks) and tasks:
        mine = [t["base_alone"]["mean_abs_force_error_N"] for t in tasks]
        own = {
            "base_alone_pass_fraction": float(np.mean([t["base_alone"]["pass"] for t in tasks])),
            "base_alone_median_abs_force_error_N": float(np.median(mine)),
            "base_alone_median_cut_vs_controller_alone": median_cut(mine, alone),
            "median_cut_vs_base_alone": median_cut(learner, mine),
            "tasks_controller_passes_and_base_alone_fails": int(
                sum(t["controller_alone"]["pass"] and not t["base_alone"]["pass"] for t in tasks)
            ),
        }
    return {
        "tasks": len(tasks),
        "pass_fraction_per_seed": per_seed,
        "seeds_passing_90_percent": sum(v >= 0.9 for v in per_seed.values()),
        "median_abs_force_error_N": float(np.median(learner)),
        "controller_alone_median_abs_force_error_N": float(np.median(alone)),
        "controller_alone_pass_fraction": float(np.mean(alone_pass)),
        "median_cut_vs_controller_alone": median_cut(learner, alone),
        "tasks_controller_passes_and_a_seed_fails": int(worse),
        **own,
    }


def _fmt(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.3f}"


def to_markdown(result: dict[str, Any]) -> str:
    """The suite's tables, one row per task (median over seeds of the learner's errors)."""
    lines = [
        f"# Suite `{result['suite']}` on `{result['run']}` ({result['plant']})",
        "",
        f"{result['drawn_tasks']} tasks drawn with seed {result['seed']}"
        + (", then the corners." if result["corners"] else "."),
    ]
    for group, block in result["groups"].items():
        s = block["summary"]
        lines += [
            "",
            f"## {group} ({block['kind']})",
            "",
            f"Seeds passing >= 90% of the tasks: {s['seeds_passing_90_percent']} of "
            f"{len(s['pass_fraction_per_seed'])}; median mean abs(F - Fd) "
            f"{s['median_abs_force_error_N']:.4f} N (controller alone "
            f"{s['controller_alone_median_abs_force_error_N']:.4f} N, passes "
            f"{100 * s['controller_alone_pass_fraction']:.0f}% of the tasks); tasks the "
            "controller alone passes and a seed fails: "
            f"{s['tasks_controller_passes_and_a_seed_fails']}.",
        ]
        if "base_alone_median_abs_force_error_N" in s:
            lines += [
                "",
                "The policies' own conventional controller alone (its `base_gains`): passes "
                f"{100 * s['base_alone_pass_fraction']:.0f}% of the tasks, median mean abs(F - "
                f"Fd) {s['base_alone_median_abs_force_error_N']:.4f} N, median cut "
                f"{100 * s['base_alone_median_cut_vs_controller_alone']:.0f}% against the "
                "controller alone; tasks the controller alone passes and it fails: "
                f"{s['tasks_controller_passes_and_base_alone_fails']}; the learner's median cut "
                f"against it {100 * s['median_cut_vs_base_alone']:.0f}%.",
            ]
        lines += [
            "",
            "| task | values | pass | mean abs(F - Fd) [N] | mean abs(V - Vd) [cm/s] | "
            "controller alone: pass, abs(F - Fd), abs(V - Vd) |",
            "|---|---|---|---|---|---|",
        ]
        for t in block["tasks"]:
            shown = {k: v for k, v in t["values"].items() if not k.endswith("_profile")}
            text = ", ".join(
                f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in shown.items()
            )
            seeds = list(t["seeds"].values())
            ef = float(np.median([r["mean_abs_force_error_N"] for r in seeds]))
            ev_ = float(np.median([r["mean_abs_velocity_error_cm_s"] for r in seeds]))
            a = t["controller_alone"]
            lines.append(
                f"| {t['task']} | {text} | {t['passed']}/{t['of']} | {_fmt(ef)} | {_fmt(ev_)} | "
                f"{'yes' if a['pass'] else 'no'}, {_fmt(a['mean_abs_force_error_N'])}, "
                f"{_fmt(a['mean_abs_velocity_error_cm_s'])} |"
            )
    return "\n".join(lines) + "\n"
