"""Deterministic runs of saved policies (``armrl.policy``) on the task they were trained on or
a changed one: `armrl evaluate RUN [--set key=value ...]`.

The closed loop here is independent of the training engine: each physics step the policy reads
the measurements (``ForceObservation``), returns a torque, and the plant steps under it; the
task's rules (eq. 17, contact loss, plant failures) end the run. On the trained task it gives the
engine's deterministic trial (tested to 1e-6).

Per seed: pass (the full duration, mean |F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s),
survival [s], mean |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction and the end reason.

A policy trained on an arm from a file (its header's ``arm`` names the file and its sha256) is
judged by the training engine's deterministic 10 s trial on that arm (``file_arm_block``; in
MuJoCo, ``armrl.mujoco.arm.policy_trial`` on the same file), its criterion 10% of Fd and Vd;
another arm file (other sha256 or joint count) is refused.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl import policy as pol
from armrl.errors import ConfigError
from armrl.tasks import force_tracking as ft

#: The plants a run's policies can be judged on besides armrl's own simulator, each a module
#: with the host loop's three functions: ``surface_model(overrides) -> (model, other
#: overrides)`` (its own ``--set`` fields), ``force_trial(policy, task, steps, model) -> row``
#: (the metrics row of ``force_trial`` below) and ``tracking_errors(policy, task, compensate)
#: -> e [deg]``. A plant joins ``armrl evaluate --plant`` here, in one line.
HOST_PLANTS: dict[str, str] = {"mujoco": "armrl.mujoco.evaluate"}


def host_plant(plant: str):
    """The module of ``plant`` (``HOST_PLANTS``); None for armrl's simulator."""
    import importlib

    if plant == "armrl":
        return None
    if plant not in HOST_PLANTS:
        raise ConfigError("--plant", plant, f"allowed: armrl, {', '.join(HOST_PLANTS)}")
    return importlib.import_module(HOST_PLANTS[plant])


def force_task(header: dict[str, Any], task) -> ft.ForceTrackingParams:
    """The ``ForceTrackingParams`` of a ``config.ForceTask`` on the policy's plant (its
    physics period, integrator and sub-steps)."""
    plant = header.get("plant", {})
    return task.params(
        dt=float(header["physics_dt_s"]),
        integrator=plant.get("integrator", "semi_implicit_euler"),
        substeps=int(plant.get("substeps", 1)),
        trig=plant.get("trig", "xla"),
    )


def task_config(header: dict[str, Any], overrides: list[str] | tuple[str, ...] = ()):
    """The trained task from a policy header (a ``config.ForceTask``), changed by overrides of
    its fields (``key=value`` or ``task.key=value`` as in a training config; validated, errors
    naming the field as written: ``armrl.config.reading.load_table``)."""
    from armrl import config as cfg
    from armrl.config.reading import load_table

    data = dict(header["task"])
    if "path" in data:  # the surface field's name in older policy files
        data["surface"] = data.pop("path")
    data.pop("train_stiffness_range", None)
    data.setdefault("arm", header.get("arm", {}))
    return load_table(cfg.ForceTask, data, list(overrides), "task")


def force_trial(
    spec: pol.PolicySpec, weights, task: ft.ForceTrackingParams, steps: int
) -> tuple[Array, Array]:
    """One deterministic run of ``steps`` physics steps: the metrics row (survival [s], mean
    |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction, end code) and the trace (q [rad],
    F [N], V [cm/s], torque [N·m]) per step, frozen after the end."""
    start, _ = ft.reset(task)

    def body(carry, _):
        state, pstate, reason, sums = carry
        obs = pol.ForceObservation.of_task(task, state)
        torque, new_pstate = pol.step(spec, weights, pstate, obs)
        new, _, _, _, info = ft.step(task, state, torque)
        live = reason == ft.TrialEnd.NONE
        add = jnp.stack(
            [
                jnp.ones_like(info.force),
                jnp.abs(info.desired_force - info.force),
                jnp.abs(info.desired_speed - info.speed),
                (info.force >= task.contact_loss_threshold).astype(info.force.dtype),
            ]
        )
        sums = sums + jnp.where(live, add, 0.0)
        keep = jax.tree.map(lambda a, b: jnp.where(live, a, b), (new, new_pstate), (state, pstate))
        reason = jnp.where(live, info.reason, reason)
        trace = (new.plant.q, info.force, info.speed, torque)
        return (*keep, reason, sums), trace

    init = (start, pol.init_state(spec), jnp.asarray(ft.TrialEnd.NONE, jnp.int32), jnp.zeros(4))
    (_, _, reason, sums), trace = jax.lax.scan(body, init, None, length=steps)
    n = jnp.maximum(sums[0], 1.0)
    row = jnp.stack(
        [sums[0] * task.plant.dt, sums[1] / n, sums[2] / n, sums[3] / n, reason.astype(n.dtype)]
    )
    return row, trace


def row_dict(row, duration: float, success: ft.SuccessCriterion = ft.SUCCESS) -> dict[str, Any]:
    """A metrics row as the evaluation schema, judged by ``success``."""
    row = np.asarray(row, float)
    full = bool(success.full(row[0], duration))
    code = int(ft.TrialEnd.TIMEOUT) if full else int(row[4])
    return {
        "pass": bool(success.passes(row[0], row[1], row[2], duration)),
        "survival_s": float(row[0]),
        "mean_abs_force_error_N": float(row[1]),
        "mean_abs_velocity_error_cm_s": float(row[2]),
        "contact_fraction": float(row[3]),
        "end_reason": ft.TRIAL_END_REASONS[code],
    }


SETTLING_BAND_N = 0.05  #: [N] a step has settled once |F - Fd| stays within this


def stepped_profile(task: ft.ForceTrackingParams):
    """The task's Fd profile where it is held steps with more than one level, else None."""
    prof = task.force_profile
    if prof is None or prof.linear or prof.amplitude or len(prof.times) < 2:
        return None
    return prof


def settling(prof, force, task: ft.ForceTrackingParams, duration: float) -> dict[str, list]:
    """Per step of ``prof``, of the force trace (``force[k]`` is F after step k + 1): the time
    [s] until |F - Fd| first comes within ``SETTLING_BAND_N`` (``reach_s``) and until it stays
    there up to the next step (``settling_s``); None where it does not."""
    from armrl.tasks import profile

    dt = float(task.plant.dt)
    t = dt * np.arange(1, len(force) + 1)
    return {
        "reach_s": profile.settling_times(prof, t, force, SETTLING_BAND_N, duration, reach=True),
        "settling_s": profile.settling_times(prof, t, force, SETTLING_BAND_N, duration),
    }


def alone_spec(spec: pol.PolicySpec) -> pol.PolicySpec:
    """The conventional controller alone: the damped PID of ``armrl.control.force`` with its
    design's gains, no learner output."""
    from armrl.control import force as force_control

    base = force_control.ForceControlParams(
        desired_force=spec.desired_force, desired_speed=spec.desired_speed / 100.0
    )
    return spec._replace(
        base=base,
        tip_force_action=False,
        gain_action=False,
        action_scale=(0.0,) * len(spec.action_scale),
    )


def conventional_alone(spec: pol.PolicySpec, weights, task, steps: int, duration: float):
    """The conventional force controller (``armrl.control.force``'s damped design) on
    the same task with no learner: its metrics row and, for stepped Fd, its settling times."""
    alone = alone_spec(spec)
    row, (_, force, _, _) = jax.jit(lambda w: force_trial(alone, w, task, steps))(weights)
    out = row_dict(row, duration)
    prof = stepped_profile(task)
    if prof is not None:
        out.update(settling(prof, np.asarray(force), task, duration))
    return out


def policy_files(run: Path) -> dict[str, list[Path]]:
    """The run's policy files by group (``k100``, ...), seeds in order; none: ``ConfigError``."""
    run = Path(run)
    folder = run / "policies"
    groups: dict[str, list[Path]] = {}
    for path in sorted(folder.glob("**/seed*.policy")):
        groups.setdefault(path.parent.relative_to(folder).as_posix(), []).append(path)
    if not groups:
        raise ConfigError("RUN", str(run), "has no policies/ (train it with `armrl train`)")
    for paths in groups.values():
        paths.sort(key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    return groups


def evaluation_name(overrides: list[str] | tuple[str, ...]) -> str:
    """A file name for an evaluation: ``trained``, or the overrides without their ``task.``
    prefix, e.g. ``surface-line_stiffness-200``."""
    if not overrides:
        return "trained"
    text = "_".join(o.removeprefix("task.").replace("=", "-") for o in overrides)
    return re.sub(r"[^A-Za-z0-9._-]+", "", text)[:120] or "changed"


_TRIALS: dict[Any, Any] = {}


def _batched_trial(spec: pol.PolicySpec, steps: int):
    key = (spec, steps)
    if key not in _TRIALS:
        _TRIALS[key] = jax.jit(
            jax.vmap(lambda w, task: force_trial(spec, w, task, steps), in_axes=(0, None))
        )
    return _TRIALS[key]


def tracking_case(
    experiment: int, overrides: list[str] | tuple[str, ...] = (), setup: dict | None = None
):
    """The case a tracking policy is judged on: ``case=trained`` (default) or one of the
    unseen cases of its run (``setup``: the header's trajectory, load, friction, duration and
    unseen cases; none: experiment's standard ones); returns (name, task, controller)."""
    from armrl import config as cfg
    from armrl.train import iterations as it

    fields = dict(o.partition("=")[::2] for o in overrides)
    unknown = set(fields) - {"case"}
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(key, fields[key], "tracking policies take case=NAME only")
    name = fields.get("case", "trained").strip().strip('"')
    config = cfg.load_dict(cfg.TrackingConfig, {"experiment": experiment, **(setup or {})})
    task, ctrl = it.config_task(config)
    if name == "trained":
        return name, task, ctrl
    cases = it.config_cases(config)
    if name not in cases:
        raise ConfigError("case", name, f"allowed: trained, {', '.join(cases)}")
    return name, cases[name], ctrl


def tracking_policy_case(header: dict[str, Any], overrides: list[str] | tuple[str, ...] = ()):
    """The case a tracking policy is judged on (``tracking_case``; a paper run's trained case
    is its own config's task): (name, task, controller)."""
    task_header = header["task"]
    name, task, ctrl = tracking_case(
        int(task_header["experiment"]), overrides, task_header.get("setup")
    )
    if name == "trained" and "config" in header["task"]:  # a paper run: its own task
        from armrl import config as cfg
        from armrl.train.srv_tracking import build_section5

        data = header["task"]["config"]
        task, _, ctrl, _ = build_section5(cfg.load_dict(cfg.family_model(data["family"]), data))
    return name, task, ctrl


def tracking_block(policies: list, name: str, task, base, rms_error) -> dict[str, Any]:
    """The evaluation of tracking policies on a case: per seed ``rms_error(policy, task)`` [deg]
    per joint and its ratio to the controller alone's ``base``."""
    header = policies[0].header
    base = np.asarray(base, float)
    seeds = {}
    for p in policies:
        if name != "trained":
            p = p.with_trajectory(task.theta_d, task.rate_d, task.accel_d)
        error = np.asarray(rms_error(p, task), float)
        seeds[str(p.header["trained"]["seed"])] = {
            "rms_error_deg": error.tolist(),
            "ratio": (error / np.maximum(base, 1e-12)).tolist(),
        }
    block = {
        "task": {"experiment": header["task"]["experiment"], "case": name},
        "kind": "tracking",
        "compensator": header["compensator"],
        "controller_alone_rms_error_deg": base.tolist(),
        "seeds": seeds,
        "ratio_mean": np.mean([s["ratio"] for s in seeds.values()], axis=0).tolist(),
    }
    if name != "trained" and "valid_for" in header:
        block["note"] = f"valid for {header['valid_for'].removeprefix('the ')}; replayed here"
    return block


def evaluate_tracking(
    policies: list, overrides: list[str] | tuple[str, ...] = (), plant: str = "armrl"
):
    """Each seed's tracking policy on a case: RMS error per joint [deg] and its ratio to the
    controller alone on the same case, both run on armrl's simulator or on a ``HOST_PLANTS``
    plant (``plant="mujoco"``: ``armrl.mujoco.evaluate.tracking_errors``)."""
    from armrl.policy import tracking as trk
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train.srv_tracking import run_alone

    name, task, ctrl = tracking_policy_case(policies[0].header, overrides)
    host = host_plant(plant)
    if host is None:
        base = rms(run_alone(task, ctrl).e)
        return tracking_block(policies, name, task, base, lambda p, t: rms(trk.rollout(p, t)))
    tracking_errors = host.tracking_errors

    def rms_deg(errors: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(errors**2, axis=0))

    first = policies[0]
    if name != "trained":
        first = first.with_trajectory(task.theta_d, task.rate_d, task.accel_d)
    base = rms_deg(tracking_errors(first, task, compensate=False))
    return tracking_block(policies, name, task, base, lambda p, t: rms_deg(tracking_errors(p, t)))


def file_arm_setup(header: dict[str, Any], task_cfg, other_arm: bool = False):
    """The training engine's setup of a policy trained on an arm from a file
    (``armrl.train.blocks.make_setup`` from its header), on the task ``task_cfg``; a
    ``ConfigError`` unless the task's arm file is the trained one (sha256 and joint count),
    or, with ``other_arm``, any arm file (``armrl.policy.header.check_file_arm``)."""
    from armrl.learn import td
    from armrl.policy.header import check_file_arm
    from armrl.train import blocks as bf

    joints = None if task_cfg.arm.model is None else task_cfg.arm.file_arm().dof
    check_file_arm(header["arm"], task_cfg.arm.model, joints, other_arm)
    learner = {k: tuple(v) if isinstance(v, list) else v for k, v in header["learner"].items()}
    feats = header["features"]
    dt = float(header["physics_dt_s"])
    return bf.make_setup(
        header["base_name"],
        task_cfg.file_arm_params(dt=dt),
        td.TDConfig(**learner),
        float(header["control_period_s"]),
        max_trials=1,
        force_rate_scale=float(feats["force_rate_scale"]),
        force_rate_asinh=bool(feats["force_rate_asinh"]),
        time_feature=float(feats["time_feature"]),
        noise_hold=int(header.get("noise_hold", 1)),
        set_point_lookahead=float(feats["set_point_lookahead"]),
    )


def file_arm_block(policies: list, task_cfg, host=None, other_arm: bool = False) -> dict[str, Any]:
    """Every seed's deterministic 10 s trial (``armrl.train.blocks.deterministic_trial``: the
    engine's blocks, the task-space controller as the base; on a host plant its
    ``file_arm_trial``) of policies trained on an arm from a file, and the controller alone
    (the actor's zero output), judged by the task's criterion (``ForceSetup.success``);
    ``other_arm``: on another arm file than the trained one (its ``trained_arm`` recorded)."""
    from armrl.learn import td
    from armrl.train import blocks as bf

    setup = file_arm_setup(policies[0].header, task_cfg, other_arm)
    untrained = td.init(setup.learner, jax.random.key(0)).actor  # outputs zero
    if host is not None:
        each = [p.weights for p in policies] + [untrained]
        rows = np.stack([host.file_arm_trial(setup, a, task_cfg) for a in each])
    else:
        actors = jax.tree.map(lambda *ws: jnp.stack(ws), *[p.weights for p in policies])
        actors = jax.tree.map(lambda a, u: jnp.concatenate([a, u[None]]), actors, untrained)
        rows = np.asarray(jax.jit(jax.vmap(lambda a: bf.deterministic_trial(setup, a)))(actors))
    seeds = {
        str(p.header["trained"]["seed"]): row_dict(r, bf.TRIAL_SECONDS, setup.success)
        for p, r in zip(policies, rows[:-1], strict=True)
    }
    return {
        "task": task_cfg.model_dump(),
        "kind": policies[0].header["kind"],
        "trained_arm": policies[0].header["arm"],
        "seeds": seeds,
        "passed": sum(s["pass"] for s in seeds.values()),
        "mean_abs_force_error_N": float(
            np.mean([s["mean_abs_force_error_N"] for s in seeds.values()])
        ),
        "conventional_controller": row_dict(rows[-1], bf.TRIAL_SECONDS, setup.success),
    }


def evaluate_run(
    run: Path,
    overrides: list[str] | tuple[str, ...] = (),
    name: str | None = None,
    plant: str = "armrl",
    other_arm: bool = False,
) -> dict[str, Any]:
    """Every seed's policy of a run on its trained task changed by ``overrides`` (with
    ``other_arm``, on another arm file: ``file_arm_block``), on armrl's
    simulator or on a ``HOST_PLANTS`` plant (``plant="mujoco"``: ``armrl.mujoco.evaluate``,
    whose ``mujoco.*`` overrides set its surface model); written to
    ``RUN/evaluations/<name>.json`` (default name from the overrides, with ``-<plant>`` for a
    host plant)."""
    from armrl.runs import write_json

    host = host_plant(plant)
    run = Path(run)
    given = list(overrides)
    surface = None
    if host is not None:
        surface, overrides = host.surface_model(given)
    result: dict[str, Any] = {"run": str(run), "overrides": given, "plant": plant, "groups": {}}
    if other_arm:
        result["other_arm"] = True
    for group, paths in policy_files(run).items():
        policies = [pol.load(p) for p in paths]
        header = policies[0].header
        if header["kind"] == "tracking":
            result["groups"][group] = evaluate_tracking(policies, overrides, plant)
            continue
        task_cfg = task_config(header, overrides)
        if "sha256" in header.get("arm", {}):
            refused = [o for o in given if o not in overrides]  # the mujoco.* ones
            if refused:
                key, _, value = refused[0].partition("=")
                raise ConfigError(
                    key.strip(),
                    value.strip(),
                    "an arm from a file presses in MuJoCo on armrl's contact law or, with "
                    "task.contact.surface_mass, a sprung table of MuJoCo's default contact: "
                    "mujoco.* sets the paper arm's surface only",
                )
            result["groups"][group] = file_arm_block(policies, task_cfg, host, other_arm)
            continue
        if other_arm:
            from armrl.policy.header import check_file_arm

            check_file_arm(header.get("arm", {}), task_cfg.arm.model, None, other_arm)
        task = force_task(header, task_cfg)
        changed = {
            "desired_force": task_cfg.desired_force,
            "desired_speed": task_cfg.desired_speed,
            "q0": tuple(math.radians(a) for a in task_cfg.q0_deg),
        }
        steps = max(1, round(task_cfg.duration / float(task.plant.dt)))
        if host is not None:
            rows = [host.force_trial(p.for_task(**changed), task, steps, surface) for p in policies]
            forces = None
        else:
            spec = policies[0].for_task(**changed).spec
            weights = jax.tree.map(lambda *ws: jnp.stack(ws), *[p.weights for p in policies])
            rows, (_, forces, _, _) = _batched_trial(spec, steps)(weights, task)
        seeds = {
            str(p.header["trained"]["seed"]): row_dict(r, task_cfg.duration)
            for p, r in zip(policies, np.asarray(rows), strict=True)
        }
        block = {
            "task": task_cfg.model_dump(),
            "kind": header["kind"],
            "seeds": seeds,
            "passed": sum(s["pass"] for s in seeds.values()),
            "mean_abs_force_error_N": float(
                np.mean([s["mean_abs_force_error_N"] for s in seeds.values()])
            ),
        }
        steps_profile = stepped_profile(task)
        if forces is not None and steps_profile is not None:
            for seed, force in zip(seeds.values(), np.asarray(forces), strict=True):
                seed.update(settling(steps_profile, force, task, task_cfg.duration))
        if forces is not None and header["kind"] == "td-force":
            block["conventional_controller"] = conventional_alone(
                spec, policies[0].weights, task, steps, task_cfg.duration
            )
        result["groups"][group] = block
    suffix = "" if host is None else f"-{plant}"
    path = run / "evaluations" / f"{name or evaluation_name(given) + suffix}.json"
    write_json(path, result)
    result["file"] = str(path)
    return result
