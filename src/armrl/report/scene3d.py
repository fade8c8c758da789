"""One 3D drawing of an arm from a file on its surface (matplotlib's mplot3d), for ``armrl
animate``'s GIFs (``armrl.report.animate3d``) and the Gymnasium env's ``rgb_array`` frames:

* the arm as a polyline through its joint anchors to the tip (``arm_points``: the anchors
  ``armrl.sim.arms.joint_positions``, MuJoCo's ``xanchor``, then ``armrl.sim.arms.tip_position``),
* the surface (``armrl.sim.surfaces3d``): a plane as a square patch about its point, a cylinder
  or a sphere as a wireframe,
* the tip's path so far, and
* the surface's force on the tip, -F n, as an arrow at the tip, ``ARROW_PER_FD`` long at F = Fd,

with the time and F in the title. It imports the simulator only.
"""

from __future__ import annotations

import numpy as np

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


def scene(fig, arm: arms.Arm, surface: s3.Surface3D, points: np.ndarray):
    """The figure's 3D axes with the surface drawn and limits around ``points`` (..., 3) [m];
    returns (axes, the arm's line, the path's line), both empty."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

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
    return ax, links, path_line


def draw(ax, links, path_line, arrow, points, tips, normal, force, scale, label):
    """One frame: the arm through ``points`` (n + 1, 3), the path through ``tips`` (k, 3), the
    force on the tip -F n as an arrow ``scale`` [m/N] long per newton (the last frame's
    ``arrow`` removed); returns the new arrow."""
    links.set_data_3d(*points.T)
    path_line.set_data_3d(*tips.T)
    if arrow is not None:
        arrow.remove()
    push = -scale * force * normal
    arrow = ax.quiver(*tips[-1], *push, color="C3", lw=2)
    ax.set_title(label)
    return arrow


def title(t: float, force: float, desired_force: float) -> str:
    return f"t = {t:5.2f} s   F = {force:6.2f} N   (Fd {desired_force:g} N)"


def draw_frame(
    arm: arms.Arm,
    surface: s3.Surface3D,
    q,
    force: float,
    desired_force: float,
    t: float,
    size_in: float = 4.0,
    dpi: int = 80,
) -> np.ndarray:
    """One frame as an RGB array (``size_in`` x ``size_in`` inches at ``dpi``) of the arm at
    ``q`` (n,) [rad] pressing with ``force`` [N] at time ``t`` [s] (the Gymnasium env's
    ``render_mode="rgb_array"`` on an arm from a file)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    points = arm_points(arm, np.asarray(q, float))
    _, normal, _ = s3.contact_frame(surface, points[-1])
    fig = Figure(figsize=(size_in, size_in), dpi=dpi)
    FigureCanvasAgg(fig)
    ax, links, path_line = scene(fig, arm, surface, points)
    scale = ARROW_PER_FD / max(abs(float(desired_force)), 1e-9)
    label = title(t, float(force), desired_force)
    draw(ax, links, path_line, None, points, points[-1:], np.asarray(normal), force, scale, label)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
