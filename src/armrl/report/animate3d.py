"""`armrl animate RUN` for a policy trained on an arm from a file: a 3D GIF (matplotlib's mplot3d)
of the arm, its surface and the normal force, over the policy's deterministic 10 s trial.

Each frame is ``armrl.report.scene3d``'s drawing (the arm through its joint anchors to the
tip, the surface, the tip's path so far and the force on the tip as an arrow, the time and F
in the title). The trial is ``armrl.train.blocks.deterministic_trace``: the
training engine's deterministic trial (the one ``armrl evaluate`` judges), its state read at the
start of each control block.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armrl.report.scene3d import ARROW_PER_FD, arm_points, draw, scene, title
from armrl.runs import atomic_write_bytes
from armrl.sim import arms
from armrl.sim import surfaces3d as s3


def write_gif_3d(
    arm: arms.Arm,
    surface: s3.Surface3D,
    q,
    force,
    desired_force: float,
    frames,
    fps: int,
    dt: float,
    path: Path,
) -> Path:
    """Draw ``frames`` (indices into ``q`` (steps, n) [rad] and ``force`` (steps,) [N], step k at
    t = k dt [s]) and write the GIF atomically (rendered to a temporary file first)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    q, force = np.asarray(q, float), np.asarray(force, float)
    points = arm_points(arm, q)  # (steps, n + 1, 3)
    tips = points[:, -1]
    _, normals, _ = s3.contact_frame(surface, tips)
    normals = np.asarray(normals, float)
    scale = ARROW_PER_FD / max(abs(float(desired_force)), 1e-9)  # [m/N]
    fig = plt.figure(figsize=(6, 6))
    ax, links, path_line = scene(fig, arm, surface, points)
    arrow = None
    writer = PillowWriter(fps=fps)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    with writer.saving(fig, str(tmp), dpi=80):
        for k in frames:
            label = title(k * dt, force[k], desired_force)
            arrow = draw(
                ax, links, path_line, arrow, points[k], tips[: k + 1], normals[k], force[k],
                scale, label,
            )  # fmt: skip
            writer.grab_frame()
    plt.close(fig)
    data = tmp.read_bytes()
    tmp.unlink()
    return atomic_write_bytes(path, data)


def animate_file_arm(
    loaded, run: Path, seed: int, overrides, out: Path | None, fps: int, seconds: float | None
) -> Path:
    """``armrl.report.animate.animate_policy`` for a policy trained on an arm from a file: its
    deterministic trial on the trained task changed by ``overrides`` (``armrl evaluate``'s), a
    frame every 1 / fps s (at most one per control block), up to the trial's end or
    ``seconds``."""
    import jax

    from armrl.train import blocks as bf
    from armrl.train import evaluate as ev

    header = loaded.header
    task_cfg = ev.task_config(header, overrides)
    setup = ev.file_arm_setup(header, task_cfg)
    period = setup.period_steps * float(setup.task.task.plant.dt)  # [s] one block
    blocks = setup.trial_blocks
    if seconds is not None:
        blocks = min(blocks, max(1, round(seconds / period)))
    row, q, force = jax.jit(lambda a: bf.deterministic_trace(setup, a, blocks))(loaded.weights)
    ended = float(row[0]) > 0  # else it lasted the blocks traced
    lasted = max(1, int(np.ceil(float(row[0]) / period - 1e-9))) if ended else blocks
    frames = range(0, lasted, max(1, round(1.0 / (fps * period))))
    plant = setup.task.task.plant
    return write_gif_3d(
        plant.arm,
        plant.surface,
        np.asarray(q)[:lasted],
        np.asarray(force)[:lasted],
        float(task_cfg.desired_force),
        frames,
        fps,
        period,
        out or Path(run) / f"seed{seed}_{ev.evaluation_name(overrides)}.gif",
    )
