"""Experiment jobs behind the CLI. Each takes a validated config and an output folder."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from armrl import config as cfg
from armrl.control.closed_loop import ContactTrace, run_force_control
from armrl.control.force import ForceControlParams
from armrl.runs import atomic_write_text, save_figure, write_csv, write_json
from armrl.sim.plants import FAILURE_REASONS, initial_state
from armrl.sim.surfaces import Line


def build_contact_task(config: cfg.SimulateConfig):
    """The ``ForceTrackingParams`` of a simulate config: its ``[task]`` on its ``[plant]``."""
    plant = config.plant
    return config.task.params(
        dt=plant.dt, integrator=plant.integrator, substeps=plant.substeps, trig=plant.trig
    )


def simulate(config: cfg.SimulateConfig, out: Path) -> dict[str, Path]:
    """The demo job: the conventional force controller on the task for its duration (the
    plant's failures end it; the task's eq. 17 and contact-loss rules are not applied); write
    CSV, PNG, summary."""
    task = build_contact_task(config)
    plant = task.plant
    controller = ForceControlParams(dt=config.plant.dt, **config.controller.model_dump())
    steps = max(1, round(config.task.duration / config.plant.dt))
    run = jax.jit(run_force_control, static_argnames="steps")
    trace = run(task, controller, initial_state(plant, task.q0), steps=steps)
    trace = jax.tree.map(np.asarray, trace)

    failed = np.flatnonzero(trace.failure)
    end = int(failed[0]) if failed.size else steps
    settled = slice(min(end, steps // 3), end)
    e_force = np.abs(trace.desired_force[settled] - trace.force[settled])
    e_speed = np.abs(trace.desired_speed[settled] - trace.tangential_velocity[settled])
    summary = {
        "surface": config.task.surface,
        "stiffness_N_per_m": config.task.stiffness,
        "duration_s": end * config.plant.dt,
        "failure": FAILURE_REASONS[int(trace.failure[failed[0]])] if failed.size else None,
        "settled_from_s": settled.start * config.plant.dt,
        "mean_abs_force_error_N": _finite_mean(e_force),
        "mean_abs_velocity_error_cm_s": _finite_mean(100.0 * e_speed),
        "contact_fraction": float(np.mean(trace.force[:end] > 0)) if end else 0.0,
    }
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "config": atomic_write_text(out / "config.toml", cfg.to_toml(config)),
        "trace": write_csv(out / "trace.csv", _trace_columns(trace)),
        "figure": save_figure(_contact_figure(trace, config, plant.surface), out / "contact.png"),
        "summary": write_json(out / "summary.json", summary),
    }
    return files


def _finite_mean(values: np.ndarray) -> float | None:
    return float(np.mean(values)) if values.size and np.all(np.isfinite(values)) else None


def _trace_columns(trace: ContactTrace) -> dict[str, np.ndarray]:
    return {
        "t [s]": trace.t,
        "theta1 [rad]": trace.q[:, 0],
        "theta2 [rad]": trace.q[:, 1],
        "dtheta1 [rad/s]": trace.dq[:, 0],
        "dtheta2 [rad/s]": trace.dq[:, 1],
        "x [m]": trace.tip[:, 0],
        "y [m]": trace.tip[:, 1],
        "F [N]": trace.force,
        "V [m/s]": trace.tangential_velocity,
        "tau1 [N·m]": trace.tau[:, 0],
        "tau2 [N·m]": trace.tau[:, 1],
        "failure [-]": trace.failure,
        "Fd [N]": trace.desired_force,
        "Vd [m/s]": trace.desired_speed,
    }


def _draw_surface(ax, surface) -> None:
    """Draw the undeformed surface [cm] on a tip-path plot."""
    if isinstance(surface, Line):
        along = np.asarray(surface.normal)[::-1] * np.array([1.0, -1.0])
        ends = np.asarray(surface.point) + np.outer([-0.3, 0.3], along)
        ax.plot(100 * ends[:, 0], 100 * ends[:, 1], "k-", lw=2, label="surface")
        return
    angle = np.linspace(0.0, 2.0 * np.pi, 361)
    ring = np.asarray(surface.center) + surface.radius * np.stack([np.cos(angle), np.sin(angle)], 1)
    ax.plot(100 * ring[:, 0], 100 * ring[:, 1], "k-", lw=2, label="surface")


def _contact_figure(trace: ContactTrace, config: cfg.SimulateConfig, surface):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    ax_f, ax_v, ax_q, ax_xy = axes.ravel()
    ax_f.plot(trace.t, trace.force, label="F")
    ax_f.plot(trace.t, trace.desired_force, "k--", lw=1, label="Fd")
    ax_f.set(xlabel="time [s]", ylabel="normal force [N]", title="Contact force")
    ax_v.plot(trace.t, 100.0 * trace.tangential_velocity, label="V")
    ax_v.plot(trace.t, 100.0 * trace.desired_speed, "k--", lw=1, label="Vd")
    ax_v.set(xlabel="time [s]", ylabel="tangential velocity [cm/s]", title="Tip speed")
    ax_q.plot(trace.t, np.degrees(trace.q[:, 0]), label="θ1")
    ax_q.plot(trace.t, np.degrees(trace.q[:, 1]), label="θ2")
    ax_q.set(xlabel="time [s]", ylabel="joint angle [deg]", title="Joint trajectories")
    _draw_surface(ax_xy, surface)
    ax_xy.plot(100 * trace.tip[:, 0], 100 * trace.tip[:, 1], label="tip path")
    ax_xy.set(xlabel="x [cm]", ylabel="y [cm]", title=f"Tip on the {config.task.surface}")
    ax_xy.set_aspect("equal", adjustable="datalim")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
    k = config.task.stiffness
    fig.suptitle(f"Force control on the {config.task.surface}, k = {k:g} N/m")
    return fig
