"""`armrl animate RUN` for a policy trained on an arm from a file: a 3D GIF (matplotlib's mplot3d)
of the arm, its surface and the normal force, over the policy's deterministic 10 s trial.

Each frame draws

* the arm as a polyline through its joint anchors to the tip (``arm_points``: the anchors
  ``armrl.sim.arms.joint_positions``, MuJoCo's ``xanchor``, then ``armrl.sim.arms.tip_position``),
* the surface (``armrl.sim.surfaces3d``): a plane as a square patch about its point, a cylinder
  or a sphere as a wireframe,
* the tip's path so far, and
* the surface's force on the tip, -F n, as an arrow at the tip, ``ARROW_PER_FD`` long at F = Fd,

with the time and F in the title. The trial is ``armrl.train.blocks.deterministic_trace``: the
training engine's deterministic trial (the one ``armrl evaluate`` judges), its state read at the
start of each control block.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armrl.runs import atomic_write_bytes
from armrl.sim import arms
from armrl.sim import surfaces3d as s3

ARROW_PER_FD = 0.1  #: [m] length of the force arrow at F = Fd
PATCH_HALF = 0.15  #: [m] half side of the plane's drawn patch
WIRE_HALF = 0.1  #: [m] half length of the cylinder's drawn wireframe along its axis


def arm_points(arm: arms.Arm, q) -> np.ndarray:
    """The drawn arm at joint positions ``q`` (..., n) [rad]: the joint anchors o_1 .. o_n and
    the tip, shape (..., n + 1, 3) [m]."""
    anchors = np.asarray(arms.joint_positions(arm, q))
    tip = np.asarray(arms.tip_position(arm, q))
    return np.concatenate([anchors, tip[..., None, :]], axis=-2)


def surface_lines(surface: s3.Surface3D) -> list[np.ndarray]:
    """Polylines (each (k, 3) [m]) that draw a cylinder's or a sphere's wireframe; a plane's
    patch outline (its corners, closed)."""
    ring = np.linspace(0.0, 2.0 * np.pi, 73)
    if isinstance(surface, s3.Plane):
        n, t = np.asarray(surface.normal, float), np.asarray(surface.tangent, float)
        b = np.cross(n, t)
        corners = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
        point = np.asarray(surface.point, float)
        return [np.array([point + PATCH_HALF * (i * t + j * b) for i, j in corners])]
    axis = np.asarray(surface.axis, float)
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    c, r = np.asarray(surface.center, float), float(surface.radius)
    circle = np.cos(ring)[:, None] * e1 + np.sin(ring)[:, None] * e2  # (k, 3) unit
    if isinstance(surface, s3.Cylinder):
        lines = [c + h * axis + r * circle for h in np.linspace(-WIRE_HALF, WIRE_HALF, 5)]
        for a in np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False):
            u = np.cos(a) * e1 + np.sin(a) * e2
            lines.append(c + r * u + np.outer([-WIRE_HALF, WIRE_HALF], axis))
        return lines
    lines = []
    for lat in np.linspace(-0.8, 0.8, 7) * np.pi / 2:  # circles of latitude about the axis
        lines.append(c + r * (np.sin(lat) * axis + np.cos(lat) * circle))
    for a in np.linspace(0.0, np.pi, 6, endpoint=False):  # meridians, each a great circle
        u = np.cos(a) * e1 + np.sin(a) * e2
        lines.append(c + r * (np.sin(ring)[:, None] * axis + np.cos(ring)[:, None] * u))
    return lines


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
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    q, force = np.asarray(q, float), np.asarray(force, float)
    points = arm_points(arm, q)  # (steps, n + 1, 3)
    tips = points[:, -1]
    _, normals, _ = s3.contact_frame(surface, tips)
    normals = np.asarray(normals, float)
    scale = ARROW_PER_FD / max(abs(float(desired_force)), 1e-9)  # [m/N]
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    outline = surface_lines(surface)
    if isinstance(surface, s3.Plane):
        patch = Poly3DCollection([outline[0][:-1]], alpha=0.3, facecolor="0.6", edgecolor="k")
        ax.add_collection3d(patch)
    else:
        for line in outline:
            ax.plot(*line.T, "-", color="0.5", lw=0.6)
    drawn = np.concatenate([points.reshape(-1, 3), *outline, np.zeros((1, 3))])
    low, high = drawn.min(0), drawn.max(0)
    centre, half = (low + high) / 2, max(float((high - low).max()) / 2, 0.05) * 1.05
    ax.set(
        xlim=(centre[0] - half, centre[0] + half),
        ylim=(centre[1] - half, centre[1] + half),
        zlim=(centre[2] - half, centre[2] + half),
        xlabel="x [m]",
        ylabel="y [m]",
        zlabel="z [m]",
    )
    ax.set_box_aspect((1, 1, 1))
    (links,) = ax.plot([], [], [], "o-", color="C0", lw=3, ms=5)
    (path_line,) = ax.plot([], [], [], "-", color="C1", lw=1)
    arrow = None
    writer = PillowWriter(fps=fps)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    with writer.saving(fig, str(tmp), dpi=80):
        for k in frames:
            links.set_data_3d(*points[k].T)
            path_line.set_data_3d(*tips[: k + 1].T)
            if arrow is not None:
                arrow.remove()
            push = -scale * force[k] * normals[k]  # the force on the tip, -F n
            arrow = ax.quiver(*tips[k], *push, color="C3", lw=2)
            ax.set_title(f"t = {k * dt:5.2f} s   F = {force[k]:6.2f} N   (Fd {desired_force:g} N)")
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
