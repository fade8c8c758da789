"""Stiffness contact surfaces in 3D, for arms read from files (``armrl.sim.arms``).

Each surface is a NamedTuple of arrays (a pytree: ``jit``, ``vmap`` and batches work) with a
stiffness k [N/m] and a path for the tip on its face. ``contact_frame(surface, p)`` gives, at
the tip position ``p`` [m]:

* the penetration d [m] (positive inside the material),
* the push direction n (unit, into the material: the tip pushes along n, the surface pushes
  back along -n),
* the travel tangent t (unit, in the face, along the path: the tip's velocity target is Vd t).

``path_frame(surface, p)`` adds the third axis b = n x t and the tip's signed distance e [m]
from the path along b (the tip is on the path at e = 0). The force law is that of
``armrl.sim.contact`` for a surface without mass (``contact_force``):

    F   = max(k d + c dd/dt, 0)  while d > 0, else 0           (c: damping along n)
    f_s = -(mu F tanh(|v_s| / V_SMOOTH) + b_v |v_s|) v_s / |v_s|   (friction, while F > 0)
    f   = -F n + f_s                                             (the force on the tip)

with v_s = v - (v . n) n the tip's slip velocity in the face. On a path along t (v_s = v_t t)
this is ``armrl.sim.contact``'s f_t = -(mu F tanh(v_t / V_SMOOTH) + b_v v_t) along t.

The shapes:

* ``Plane`` (a table): the face through ``point`` with push direction ``normal``. The path is
  the line through ``point`` along ``tangent`` (``path_radius = 0``) or the circle of
  ``path_radius`` about ``point`` in the face.
* ``Cylinder``: axis through ``center`` along ``axis``, ``side = +1`` a bore (the tip inside,
  pushing outward), ``side = -1`` a pipe (the tip outside, pushing inward). The path is the
  circle about the axis through ``center`` (axial coordinate 0).
* ``Sphere``: ``side = -1`` a ball (outside), ``+1`` a bowl (inside); the path is the circle of
  latitude about ``axis`` at ``height`` along it from the centre.

``direction`` (+1 or -1) picks the travel sense: on a line path t = direction * tangent; on the
circles +1 is counter-clockwise about the circle's axis (the cylinder's and the sphere's
``axis``, and -n for the plane: counter-clockwise seen from the side the tip presses from).

The paper's planar surfaces are the special case: ``from_planar`` turns a ``Line`` into the
vertical ``Plane`` and a ``Bore``/``Disc`` into the z-axis ``Cylinder`` with the same d, n, t in
the xy-plane (tests/sim/test_surfaces3d.py).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.sim import surfaces as planar
from armrl.sim.contact import V_SMOOTH, ContactModel

_TINY = 1e-12  #: [m²] added under square roots so that the frame is smooth at the axis


class Plane(NamedTuple):
    """A flat face (a table) through ``point`` with push direction ``normal``."""

    point: Array  #: [m] (3,) a point on the undeformed face; the path's start or centre
    normal: Array  #: [-] (3,) unit push direction, into the material
    tangent: Array  #: [-] (3,) unit direction in the face: the line path's direction
    stiffness: float = 5000.0  #: [N/m] face stiffness k
    path_radius: float = 0.0  #: [m] 0: a line path along ``tangent``; > 0: a circle about point
    direction: float = 1.0  #: [-] +1: along ``tangent`` (line), counter-clockwise about -n


class Cylinder(NamedTuple):
    """A round face about an axis: a bore (``side = +1``) or a pipe (``side = -1``)."""

    center: Array  #: [m] (3,) a point on the axis; the path circle is in its cross-section
    axis: Array  #: [-] (3,) unit axis direction
    radius: float = 0.08  #: [m] radius R
    stiffness: float = 5000.0  #: [N/m] face stiffness k
    side: float = 1.0  #: [-] +1: bore (tip inside, pushing outward); -1: pipe (outside)
    direction: float = 1.0  #: [-] +1: counter-clockwise about ``axis``; -1: clockwise


class Sphere(NamedTuple):
    """A spherical face: a ball (``side = -1``) or a bowl (``side = +1``)."""

    center: Array  #: [m] (3,) centre
    axis: Array  #: [-] (3,) unit axis of the path's circle of latitude
    radius: float = 0.1  #: [m] radius R
    height: float = 0.0  #: [m] the path's plane: (p - center) . axis = height
    stiffness: float = 5000.0  #: [N/m] face stiffness k
    side: float = -1.0  #: [-] -1: ball (tip outside, pushing inward); +1: bowl (inside)
    direction: float = 1.0  #: [-] +1: counter-clockwise about ``axis``; -1: clockwise


Surface3D = Plane | Cylinder | Sphere


def _dot(a: Array, b: Array) -> Array:
    return jnp.sum(a * b, axis=-1)


def _cross(a: Array, b: Array) -> Array:
    return jnp.cross(a, b)


def _unit(v: Array) -> Array:
    return v / jnp.sqrt(_dot(v, v) + _TINY)[..., None]


def _radial(center: Array, axis: Array, p: Array) -> tuple[Array, Array, Array]:
    """Axial coordinate a, distance r from the axis and the unit radial direction u of p."""
    offset = p - center
    a = _dot(offset, axis)
    radial = offset - a[..., None] * axis
    r = jnp.sqrt(_dot(radial, radial) + _TINY)
    return a, r, radial / r[..., None]


def contact_frame(surface: Surface3D, p: Array) -> tuple[Array, Array, Array]:
    """Penetration d [m], push direction n and travel tangent t at tip position ``p`` (..., 3).

    Plane: d = (p - point) . normal, n = normal; t = direction * tangent on a line path, and on a
    circle path t = direction * ((-n) x u) with u the unit direction from ``point`` to p in
    the face. Cylinder: d = side (r - R), n = side u, t = direction * (axis x u) (r, u: distance
    and direction from the axis). Sphere: d = side (|p - c| - R), n = side u (u from the
    centre), t = direction * (axis x u) / |axis x u|. Defined everywhere (out of contact too).
    """
    p = jnp.asarray(p)
    if isinstance(surface, Plane):
        n = jnp.broadcast_to(jnp.asarray(surface.normal, p.dtype), p.shape)
        offset = p - surface.point
        depth = _dot(offset, n)
        in_face = offset - depth[..., None] * n
        u = _unit(in_face)
        circle = surface.direction * _cross(-n, u)
        line = jnp.broadcast_to(surface.direction * jnp.asarray(surface.tangent, p.dtype), p.shape)
        t = jnp.where(jnp.asarray(surface.path_radius) > 0, circle, line)
        return depth, n, t
    if isinstance(surface, Cylinder):
        axis = jnp.asarray(surface.axis, p.dtype)
        _, r, u = _radial(surface.center, axis, p)
        t = surface.direction * _cross(jnp.broadcast_to(axis, u.shape), u)
        return surface.side * (r - surface.radius), surface.side * u, t
    if isinstance(surface, Sphere):
        axis = jnp.asarray(surface.axis, p.dtype)
        offset = p - surface.center
        dist = jnp.sqrt(_dot(offset, offset) + _TINY)
        u = offset / dist[..., None]
        t = surface.direction * _unit(_cross(jnp.broadcast_to(axis, u.shape), u))
        return surface.side * (dist - surface.radius), surface.side * u, t
    raise TypeError(f"surface: expected Plane, Cylinder or Sphere, got {type(surface).__name__}")


def path_frame(surface: Surface3D, p: Array) -> tuple[Array, Array]:
    """The tip's signed distance e [m] from the surface's path along b, and b = n x t.

    Moving the tip by e b puts it on the path (to first order): plane, line path:
    e = -(p - point) . b; plane, circle path: e = (R_path - r) (u . b) (r, u: distance and
    direction from ``point`` in the face); cylinder: e = -(p - center) . axis / (b . axis);
    sphere: e = (height - (p - center) . axis) / (b . axis).
    """
    p = jnp.asarray(p)
    _, n, t = contact_frame(surface, p)
    b = _cross(n, t)
    if isinstance(surface, Plane):
        offset = p - surface.point
        in_face = offset - _dot(offset, n)[..., None] * n
        r = jnp.sqrt(_dot(in_face, in_face) + _TINY)
        circle = (surface.path_radius - r) * _dot(in_face / r[..., None], b)
        line = -_dot(offset, b)
        return jnp.where(jnp.asarray(surface.path_radius) > 0, circle, line), b
    axis = jnp.asarray(surface.axis, p.dtype)
    along = _dot(b, axis)
    along = jnp.where(jnp.abs(along) > 1e-6, along, 1e-6)
    height = 0.0 if isinstance(surface, Cylinder) else surface.height
    return (height - _dot(p - surface.center, axis)) / along, b


class Contact3D(NamedTuple):
    """The contact at one tip state."""

    force: Array  #: [N] normal force F
    penetration: Array  #: [m] depth d (negative: out of contact)
    normal_velocity: Array  #: [m/s] dd/dt = v . n
    tangential_velocity: Array  #: [m/s] v . t (V)
    tip_force: Array  #: [N] (..., 3) the force of the surface on the tip, -F n + f_s
    normal: Array  #: [-] (..., 3) push direction n
    tangent: Array  #: [-] (..., 3) travel tangent t


def slip(v: Array, n: Array) -> tuple[Array, Array]:
    """The tip's slip velocity in the face v_s = v - (v . n) n [m/s] and its smoothed speed
    |v_s| [m/s] (never 0: the friction's direction v_s / |v_s| is defined at rest)."""
    v_s = v - _dot(v, n)[..., None] * n
    return v_s, jnp.sqrt(_dot(v_s, v_s) + V_SMOOTH * V_SMOOTH * 1e-6)


def friction_coefficient(model: ContactModel, speed: Array) -> Array:
    """mu tanh(|v_s| / V_SMOOTH) / |v_s| [s/m]: the Coulomb friction is this times F v_s (and
    the viscous friction b_v v_s)."""
    return model.friction * jnp.tanh(speed / V_SMOOTH) / speed


def tip_force(model: ContactModel, force: Array, n: Array, v: Array) -> Array:
    """f = -F n + f_s [N] of the module docstring at normal force ``force`` (friction only
    while F > 0)."""
    v_s, speed = slip(v, n)
    coefficient = friction_coefficient(model, speed) * force + model.viscous_friction
    return -force[..., None] * n - jnp.where(force > 0, coefficient, 0.0)[..., None] * v_s


def contact_force(
    surface: Surface3D,
    p: Array,
    v: Array,
    model: ContactModel | None = None,
    force: Array | None = None,
) -> Contact3D:
    """The force law of the module docstring at tip position ``p`` [m] and velocity ``v``
    [m/s]; ``model`` (``armrl.sim.contact.ContactModel``) adds the surface's damping and
    friction, None: the pure spring F = k max(d, 0). A surface with mass has its own state:
    its F comes from that state (``force``, ``armrl.sim.arm_plant``)."""
    depth, n, t = contact_frame(surface, p)
    rate = _dot(v, n)
    inside = depth > 0.0
    if model is None:
        force = surface.stiffness * jnp.maximum(depth, 0.0)
        f_tip = -force[..., None] * n
    else:
        if model.massive and force is None:
            raise ValueError("contact.mass: a surface with mass: pass its state's force")
        if force is None:
            spring = surface.stiffness * depth + model.damping * rate
            force = jnp.where(inside, jnp.maximum(spring, 0), 0)
        f_tip = tip_force(model, force, n, v)
    return Contact3D(force, depth, rate, _dot(v, t), f_tip, n, t)


def from_planar(surface: planar.Surface, stiffness: float | None = None) -> Surface3D:
    """The 3D surface equal to a planar one in the xy-plane: a ``Line`` is the vertical
    ``Plane`` with tangent (n_y, -n_x, 0), a ``Bore`` the z-axis ``Cylinder`` with side +1, a
    ``Disc`` the one with side -1 (same d, n, t at every point of the plane z = 0)."""
    k = surface.stiffness if stiffness is None else stiffness
    z = jnp.zeros(())
    if isinstance(surface, planar.Line):
        nx, ny = surface.normal[0], surface.normal[1]
        point = jnp.stack([surface.point[0], surface.point[1], z])
        normal = jnp.stack([nx, ny, z])
        return Plane(point, normal, jnp.stack([ny, -nx, z]), k, 0.0, surface.direction)
    if isinstance(surface, (planar.Bore, planar.Disc)):
        center = jnp.stack([surface.center[0], surface.center[1], z])
        side = 1.0 if isinstance(surface, planar.Bore) else -1.0
        axis = jnp.array([0.0, 0.0, 1.0])
        return Cylinder(center, axis, surface.radius, k, side, surface.direction)
    raise TypeError(f"surface: expected Line, Bore or Disc, got {type(surface).__name__}")


def _np_unit(v) -> Array:
    v = jnp.asarray(v, dtype=float)
    return v / jnp.linalg.norm(v)


def place_plane(
    tip: Array,
    normal: Array = (0.0, 0.0, -1.0),
    tangent: Array = (1.0, 0.0, 0.0),
    stiffness: float = 5000.0,
    desired_force: float = 10.0,
    path_radius: float = 0.0,
    direction: float = 1.0,
) -> Plane:
    """A plane whose face lies ``desired_force / stiffness`` behind the start ``tip`` along the
    push direction ``normal`` (default: a table below the tip, the tip pressing down), its
    path starting at the tip: the line along ``tangent`` (made orthogonal to n), or the
    circle of ``path_radius`` through the tip, centred ``path_radius`` along -tangent."""
    n = _np_unit(normal)
    tan = jnp.asarray(tangent, dtype=float)
    tan = _np_unit(tan - jnp.dot(tan, n) * n)
    tip = jnp.asarray(tip, dtype=float)
    point = tip - (desired_force / stiffness) * n
    if path_radius > 0:
        point = point - path_radius * tan
    return Plane(point, n, tan, stiffness, path_radius, direction)


def place_cylinder(
    tip: Array,
    push: Array,
    axis: Array = (0.0, 0.0, 1.0),
    radius: float = 0.08,
    stiffness: float = 5000.0,
    desired_force: float = 10.0,
    side: float = 1.0,
    direction: float = 1.0,
) -> Cylinder:
    """A bore (``side = +1``) or pipe (-1) about ``axis`` with the start ``tip`` pressed
    ``desired_force / stiffness`` into its wall along the push direction ``push`` (made
    orthogonal to the axis); the path circle passes through the tip's cross-section."""
    a = _np_unit(axis)
    n = jnp.asarray(push, dtype=float)
    n = _np_unit(n - jnp.dot(n, a) * a)
    tip = jnp.asarray(tip, dtype=float)
    # bore: tip = c + (R + d) n (n outward); pipe: tip = c - (R - d) n (n toward the axis)
    center = tip - (side * radius + desired_force / stiffness) * n
    return Cylinder(center, a, radius, stiffness, side, direction)
