"""`armrl animate RUN`: a GIF of the arm on its surface, the normal force drawn at the tip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armrl import config as cfg
from armrl.sim.dynamics import tip_position
from armrl.errors import ConfigError
from armrl.runs import atomic_write_bytes, load_traces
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

    config = cfg.load(cfg.ForceTrackingConfig, run / "config.toml")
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
