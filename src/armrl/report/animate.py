"""`armrl animate RUN`: a GIF of the arm on its surface, the normal force drawn at the tip (an arm
from a file: in 3D, ``armrl.report.animate3d``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.runs import atomic_write_bytes, load_traces
from armrl.sim.dynamics import tip_position
from armrl.sim.surfaces import Line


def animate_run(
    run: Path,
    trial: str = "best",
    out: Path | None = None,
    fps: int = 25,
    seconds: float | None = None,
) -> Path:
    """Animate the ``trial`` ("best" or "last") of an `armrl force-tracking` run folder."""
    from armrl.experiments.paper_force import build_section4

    config = cfg.load_any(run / "config.toml")
    if not isinstance(config, cfg.ForceTrackingConfig):
        policies = " (leave out --trial to animate its policies)"
        raise ConfigError(
            "RUN",
            str(run),
            f"a {config.family} run has no trials to animate: --trial takes a paper "
            f"force-tracking run{policies if (run / 'policies').is_dir() else ''}",
        )
    traces = load_traces(run / "traces.npz")
    if trial not in traces:
        raise ConfigError("--trial", trial, f"allowed: {', '.join(sorted(traces))}")
    task, _, _ = build_section4(config)
    tr = traces[trial]
    steps = int(tr["steps"])
    if seconds is not None:
        steps = min(steps, max(1, round(seconds / config.dt)))
    stride = max(1, round(1.0 / (fps * config.dt)))
    frames = range(0, max(steps, 1), stride)
    return write_gif(
        task.plant.arm,
        task.plant.surface,
        np.asarray(tr["q"])[:steps],
        np.asarray(tr["force"])[:steps],
        frames,
        fps,
        config.dt,
        out or run / f"{trial}_trial.gif",
    )


def animate_policy(
    run: Path,
    seed: int = 0,
    overrides: list[str] | tuple[str, ...] = (),
    out: Path | None = None,
    fps: int = 25,
    seconds: float | None = None,
    group: str | None = None,
) -> Path:
    """Animate one seed's policy in its deterministic run on the trained task, changed by
    ``overrides`` (``armrl evaluate``'s task fields); ``group``: which ``policies/`` folder
    (default: the first)."""
    import jax

    from armrl import policy as pol
    from armrl.train import evaluate as ev

    groups = ev.policy_files(Path(run))
    name = group or next(iter(groups))
    if name not in groups:
        raise ConfigError("--group", name, f"allowed: {', '.join(groups)}")
    paths = {int(p.stem.removeprefix("seed")): p for p in groups[name]}
    if seed not in paths:
        raise ConfigError("--seed", seed, f"the run has seeds {sorted(paths)}")
    loaded = pol.load(paths[seed])
    if loaded.kind == "tracking":
        return _animate_tracking(loaded, run, name, seed, overrides, out, fps, seconds)
    if "sha256" in loaded.header.get("arm", {}):  # an arm from a file: in 3D
        from armrl.report.animate3d import animate_file_arm

        return animate_file_arm(loaded, run, seed, overrides, out, fps, seconds)
    task_cfg = ev.task_config(loaded.header, overrides)
    task = ev.force_task(loaded.header, task_cfg)
    changed = loaded.for_task(
        desired_force=task_cfg.desired_force,
        desired_speed=task_cfg.desired_speed,
        q0=tuple(np.radians(task_cfg.q0_deg).tolist()),
    )
    dt = float(task.plant.dt)
    steps = max(1, round(task_cfg.duration / dt))
    row, (q, force, _, _) = jax.jit(lambda w: ev.force_trial(changed.spec, w, task, steps))(
        changed.weights
    )
    lasted = max(1, round(float(row[0]) / dt))
    if seconds is not None:
        lasted = min(lasted, max(1, round(seconds / dt)))
    frames = range(0, lasted, max(1, round(1.0 / (fps * dt))))
    suffix = ev.evaluation_name(overrides)
    return write_gif(
        task.plant.arm,
        task.plant.surface,
        np.asarray(q)[:lasted],
        np.asarray(force)[:lasted],
        frames,
        fps,
        dt,
        out or Path(run) / f"seed{seed}_{suffix}.gif",
    )


def _animate_tracking(loaded, run, group, seed, overrides, out, fps, seconds) -> Path:
    """A tracking policy's deterministic run: the arm and, dashed, where it should be."""
    from types import SimpleNamespace

    from armrl.envs.render import draw_tracking, save_gif
    from armrl.policy import tracking as trk
    from armrl.train import evaluate as ev

    name, task, _ = ev.tracking_case(int(loaded.header["task"]["experiment"]), overrides)
    if name != "trained":
        loaded = loaded.with_trajectory(task.theta_d, task.rate_d, task.accel_d)
    e = np.asarray(trk.rollout(loaded, task))
    theta_d = np.asarray(task.theta_d)
    q = np.radians(theta_d - e)  # e(k) = theta_d(k) - theta(k) [deg]
    dt = float(task.plant.dt)
    steps = len(q) if seconds is None else min(len(q), max(1, round(seconds / dt)))
    frames = [
        draw_tracking(task, SimpleNamespace(plant=SimpleNamespace(q=q[k], k=k), k=k))
        for k in range(0, steps, max(1, round(1.0 / (fps * dt))))
    ]
    path = out or Path(run) / f"{group}_seed{seed}_{ev.evaluation_name(overrides)}.gif"
    return save_gif(frames, path, fps)


def write_gif(arm, surface, q, force, frames, fps, dt, path: Path) -> Path:
    """Draw the frames and write the GIF atomically (rendered to a temporary file first)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    tips = np.asarray(tip_position(arm, q))
    elbows = np.stack([arm.l1 * np.cos(q[:, 0]), arm.l1 * np.sin(q[:, 0])], axis=1)
    fig, ax = plt.subplots(figsize=(5, 5))
    if isinstance(surface, Line):
        along = np.array([surface.normal[1], -surface.normal[0]])
        ends = np.asarray(surface.point) + np.outer([-0.4, 0.4], along)
        ax.plot(ends[:, 0], ends[:, 1], "k-", lw=3)
        push = np.tile(np.asarray(surface.normal), (len(q), 1))
    else:
        angle = np.linspace(0.0, 2.0 * np.pi, 361)
        ring = np.asarray(surface.center) + surface.radius * np.stack(
            [np.cos(angle), np.sin(angle)], 1
        )
        ax.plot(ring[:, 0], ring[:, 1], "k-", lw=3)
        radial = tips - np.asarray(surface.center)
        radial /= np.linalg.norm(radial, axis=1, keepdims=True)
        push = radial if type(surface).__name__ == "Bore" else -radial
    (links,) = ax.plot([], [], "o-", color="C0", lw=4, ms=8)
    (path_line,) = ax.plot([], [], "-", color="C1", lw=1)
    arrow = ax.quiver([0], [0], [0], [0], color="C3", angles="xy", scale_units="xy", scale=1)
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes)
    ax.set(xlim=(-0.1, 0.75), ylim=(-0.3, 0.6), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.grid(alpha=0.3)
    writer = PillowWriter(fps=fps)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    with writer.saving(fig, str(tmp), dpi=80):
        for k in frames:
            links.set_data([0, elbows[k, 0], tips[k, 0]], [0, elbows[k, 1], tips[k, 1]])
            path_line.set_data(tips[: k + 1, 0], tips[: k + 1, 1])
            # The force on the tip, -F n, drawn at 5 cm per newton.
            arrow.set_offsets([tips[k]])
            arrow.set_UVC(-0.05 * force[k] * push[k, 0], -0.05 * force[k] * push[k, 1])
            label.set_text(f"t = {k * dt:5.2f} s   F = {force[k]:4.2f} N")
            writer.grab_frame()
    plt.close(fig)
    data = tmp.read_bytes()
    tmp.unlink()
    return atomic_write_bytes(path, data)
