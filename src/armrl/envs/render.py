"""``render_mode="rgb_array"`` frames (matplotlib, off screen) and GIFs of rendered episodes."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from armrl.runs import atomic_write_bytes
from armrl.sim.surfaces import Line

SIZE_IN = 4.0  #: [in] frame size at 80 dpi: 320 x 320 pixels
DPI = 80


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(SIZE_IN, SIZE_IN), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _to_array(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _links(ax, l1: float, l2: float, q: np.ndarray) -> np.ndarray:
    elbow = l1 * np.array([np.cos(q[0]), np.sin(q[0])])
    tip = elbow + l2 * np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1])])
    ax.plot([0, elbow[0], tip[0]], [0, elbow[1], tip[1]], "o-", color="C0", lw=4, ms=7)
    return tip


def draw_force_tracking(task, state) -> np.ndarray:
    """The arm, the surface (black), and the force on the tip (red, 5 cm per newton)."""
    surface, arm = task.plant.surface, task.plant.arm
    fig, ax = _figure()
    q = np.asarray(state.task.plant.q)
    tip = _links(ax, float(arm.l1), float(arm.l2), q)
    if isinstance(surface, Line):
        normal = np.asarray(surface.normal)
        ends = np.asarray(surface.point) + np.outer([-0.4, 0.4], [normal[1], -normal[0]])
        ax.plot(ends[:, 0], ends[:, 1], "k-", lw=3)
        push = normal
    else:
        angle = np.linspace(0.0, 2.0 * np.pi, 181)
        centre = np.asarray(surface.center)
        ring = centre + float(surface.radius) * np.stack([np.cos(angle), np.sin(angle)], 1)
        ax.plot(ring[:, 0], ring[:, 1], "k-", lw=3)
        radial = (tip - centre) / max(float(np.linalg.norm(tip - centre)), 1e-9)
        push = radial if type(surface).__name__ == "Bore" else -radial
    force = float(state.reading.force)
    ax.arrow(*tip, *(-0.05 * force * push), color="C3", width=0.004, length_includes_head=True)
    seconds = int(state.task.plant.k) * float(task.plant.dt)
    ax.set_title(f"t = {seconds:5.2f} s   F = {force:4.2f} N")
    ax.set(xlim=(-0.1, 0.75), ylim=(-0.3, 0.6), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.grid(alpha=0.3)
    return _to_array(fig)


def draw_tracking(task, state) -> np.ndarray:
    """The arm (one link: link 2 alone) with the desired angle dashed."""
    fig, ax = _figure()
    q = np.asarray(state.plant.q)
    k = min(int(state.k), task.theta_d.shape[0] - 1)
    wanted = np.radians(np.asarray(task.theta_d[k]))
    arm = task.plant.arm
    if q.shape[0] == 1:
        length = float(arm.l2)
        for angle, style in ((wanted[0], "k--"), (q[0], "o-")):
            ax.plot([0, length * np.cos(angle)], [0, length * np.sin(angle)], style, lw=3)
        reach = length
    else:
        _links(ax, float(arm.l1), float(arm.l2), wanted)
        ax.lines[-1].set(color="0.6", ls="--")
        _links(ax, float(arm.l1), float(arm.l2), q)
        reach = float(arm.l1 + arm.l2)
    lim = 1.1 * reach
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.set_title(f"t = {int(state.plant.k) * float(task.plant.dt):4.2f} s")
    ax.grid(alpha=0.3)
    return _to_array(fig)


def save_gif(frames: Sequence[np.ndarray], path: Path | str, fps: int = 25) -> Path:
    """Write rendered frames as a GIF, atomically."""
    import io

    from PIL import Image

    if not frames:
        raise ValueError("frames: no frames to write")
    images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
    buffer = io.BytesIO()
    images[0].save(
        buffer, format="GIF", save_all=True, append_images=images[1:], duration=1000 // fps, loop=0
    )
    return atomic_write_bytes(Path(path), buffer.getvalue())
