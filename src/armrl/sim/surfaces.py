"""Stiffness contact surfaces for the force-tracking task (paper Sec. 4, docs/paper-readings.md,
"Section 4 task").

The environment is a pure stiffness: the normal force is ``F = k * penetration`` when the tip is
inside the surface and zero otherwise. The surface is frictionless, so the force on the tip is
``-F * n`` where ``n`` is the *push direction* (the unit vector the tip pushes along, into the
material). In joint space it enters the dynamics as ``J(theta)^T (-F n)``.

Three shapes, each a NamedTuple (a pytree: batches and ``vmap`` over surfaces work):

* ``Line``: a straight wall; ``n`` is constant.
* ``Bore``: the inside of a circular hole; the tip pushes outward, away from the centre.
* ``Disc``: the outside of a round post; the tip pushes inward, toward the centre.

``direction`` (+1 or -1) picks the travel direction along the tangent ``t``. For the round
surfaces +1 is counter-clockwise about the centre. For the line, +1 is ``t = (n_y, -n_x)``: with
the paper's wall (``n = +x``) that is travel toward -y.

The placement helpers put the start tip position ``Fd / k`` inside the surface, so the force
starts at ``Fd`` (1 cm at Fd = 1 N, k = 100 N/m; docs/paper-readings.md, "Surface placement").
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.sim.dynamics import ArmParams, jacobian, tip_position


class Line(NamedTuple):
    """A straight wall through ``point`` with push direction ``normal`` (unit, into the wall)."""

    point: Array  #: [m] a point on the undeformed wall, shape (2,)
    normal: Array  #: [-] unit push direction, shape (2,)
    stiffness: float = 100.0  #: [N/m] wall stiffness k
    direction: float = 1.0  #: [-] +1: travel along (n_y, -n_x); -1: the other way


class Bore(NamedTuple):
    """The inside of a circular bore; the tip pushes outward (paper's circle path)."""

    center: Array  #: [m] centre of the bore, shape (2,)
    radius: float = 0.08  #: [m] bore radius (paper: 8 cm)
    stiffness: float = 100.0  #: [N/m] wall stiffness k
    direction: float = 1.0  #: [-] +1: counter-clockwise about the centre; -1: clockwise


class Disc(NamedTuple):
    """The outside of a circular disc (a post); the tip pushes inward."""

    center: Array  #: [m] centre of the disc, shape (2,)
    radius: float = 0.08  #: [m] disc radius
    stiffness: float = 100.0  #: [N/m] surface stiffness k
    direction: float = 1.0  #: [-] +1: counter-clockwise about the centre; -1: clockwise


class Switched(NamedTuple):
    """One of the three surfaces, picked at run time: ``kind`` 0 is ``line``, 1 ``bore``, 2
    ``disc`` (``SWITCHED_KINDS``). Every law evaluates the three and selects the picked one's
    values, so a drawn kind is data (a per-trial draw inside a compiled program, a ``vmap``
    over tasks of several kinds) and gives the values of the fixed surface it picks."""

    kind: Array  #: [-] int32 index into ``SWITCHED_KINDS``
    line: Line
    bore: Bore
    disc: Disc

    @property
    def stiffness(self) -> Array:
        """[N/m] the picked surface's k."""
        return pick(self.kind, (self.line.stiffness, self.bore.stiffness, self.disc.stiffness))

    @property
    def direction(self) -> Array:
        """[-] the picked surface's travel direction."""
        return pick(self.kind, (self.line.direction, self.bore.direction, self.disc.direction))

    def fixed(self) -> Line | Bore | Disc:
        """The picked surface itself (``kind`` a concrete number: on the host)."""
        return (self.line, self.bore, self.disc)[int(self.kind)]


Surface = Line | Bore | Disc | Switched

#: Names accepted wherever a path is chosen by name (configs, CLI).
SURFACE_KINDS = {"line": Line, "circle": Bore, "bore": Bore, "disc": Disc}
#: ``Switched.kind`` of each surface name
SWITCHED_KINDS = {"line": 0, "circle": 1, "bore": 1, "disc": 2}


def pick(kind: Array, options: tuple) -> Array:
    """``options[kind]`` element-wise for arrays of the same shape or of ``kind``'s shape plus
    trailing axes (a vector per kind)."""
    kind = jnp.asarray(kind)
    out = jnp.asarray(options[-1])
    for index in range(len(options) - 2, -1, -1):
        value = jnp.asarray(options[index])
        k = jnp.reshape(kind, kind.shape + (1,) * (max(value.ndim, out.ndim) - kind.ndim))
        out = jnp.where(k == index, value, out)
    return out


def _picked(surface: Switched, law, *args) -> tuple:
    """``law(s, *args)`` of the surface that ``surface.kind`` picks, each output selected."""
    outputs = [law(s, *args) for s in (surface.line, surface.bore, surface.disc)]
    return tuple(pick(surface.kind, values) for values in zip(*outputs, strict=True))


_TINY = 1e-12


def _perp(v: Array) -> Array:
    """Rotate by +90° (counter-clockwise)."""
    return jnp.stack([-v[..., 1], v[..., 0]], axis=-1)


def contact_frame(surface: Surface, p: Array) -> tuple[Array, Array, Array]:
    """Penetration depth [m], push direction n and travel tangent t at tip position ``p``.

    Penetration is positive inside the material; the frame is defined everywhere (also out of
    contact), so a controller can use it before the tip touches.
    """
    p = jnp.asarray(p)
    if isinstance(surface, Switched):
        return _picked(surface, contact_frame, p)
    if isinstance(surface, Line):
        n = jnp.broadcast_to(jnp.asarray(surface.normal, p.dtype), p.shape)
        depth = jnp.sum((p - surface.point) * n, axis=-1)
        tangent = -surface.direction * _perp(n)
        return depth, n, tangent
    offset = p - surface.center
    dist = jnp.sqrt(jnp.sum(offset * offset, axis=-1) + _TINY)
    radial = offset / dist[..., None]
    ccw = surface.direction * _perp(radial)
    if isinstance(surface, Bore):
        return dist - surface.radius, radial, ccw
    if isinstance(surface, Disc):
        return surface.radius - dist, -radial, ccw
    raise TypeError(f"surface: expected Line, Bore or Disc, got {type(surface).__name__}")


def normal_force(surface: Surface, p: Array) -> Array:
    """Normal contact force F = k * max(penetration, 0) [N] (zero out of contact)."""
    depth, _, _ = contact_frame(surface, p)
    return surface.stiffness * jnp.maximum(depth, 0.0)


def contact_torque(surface: Surface, arm: ArmParams, q: Array) -> Array:
    """Joint torques of the contact force, J(theta)^T (-F n) [N·m]."""
    p = tip_position(arm, q)
    depth, n, _ = contact_frame(surface, p)
    f_tip = -(surface.stiffness * jnp.maximum(depth, 0.0))[..., None] * n
    return jnp.einsum("...ji,...j->...i", jacobian(arm, q), f_tip)


def tip_force(surface: Surface, x: Array, y: Array) -> tuple[Array, Array]:
    """Force of the surface on the tip, -F n [N], from the tip coordinates (x, y) [m].

    The same law as ``contact_frame``/``normal_force``, written on components so the simulator's
    hot path (``dynamics.forward_dynamics_with_tip_force``) fuses into few operations.
    """
    if isinstance(surface, Switched):
        return _picked(surface, tip_force, x, y)
    if isinstance(surface, Line):
        nx, ny = surface.normal[..., 0], surface.normal[..., 1]
        depth = (x - surface.point[..., 0]) * nx + (y - surface.point[..., 1]) * ny
        force = surface.stiffness * jnp.maximum(depth, 0.0)
        return -force * nx, -force * ny
    ox, oy = x - surface.center[..., 0], y - surface.center[..., 1]
    dist = jnp.sqrt(ox * ox + oy * oy + _TINY)
    if isinstance(surface, Bore):
        scale = -surface.stiffness * jnp.maximum(dist - surface.radius, 0.0) / dist
    elif isinstance(surface, Disc):
        scale = surface.stiffness * jnp.maximum(surface.radius - dist, 0.0) / dist
    else:
        raise TypeError(f"surface: expected Line, Bore or Disc, got {type(surface).__name__}")
    return scale * ox, scale * oy


class ContactReading(NamedTuple):
    """What a force sensor and the arm's encoders tell about the contact."""

    force: Array  #: [N] normal force F
    penetration: Array  #: [m] depth into the surface (negative: out of contact)
    tangential_velocity: Array  #: [m/s] tip velocity along the travel tangent t (V)
    normal_velocity: Array  #: [m/s] tip velocity along the push direction n
    normal: Array  #: [-] push direction n, shape (..., 2)
    tangent: Array  #: [-] travel tangent t, shape (..., 2)


def read_contact(surface: Surface, p: Array, v: Array) -> ContactReading:
    """Force, penetration and the tip velocity split along the surface at position p, velocity v."""
    depth, n, t = contact_frame(surface, p)
    return ContactReading(
        force=surface.stiffness * jnp.maximum(depth, 0.0),
        penetration=depth,
        tangential_velocity=jnp.sum(v * t, axis=-1),
        normal_velocity=jnp.sum(v * n, axis=-1),
        normal=n,
        tangent=t,
    )


def _unit(v: Array) -> Array:
    v = jnp.asarray(v, dtype=float)
    return v / jnp.linalg.norm(v)


def place_line(
    tip: Array,
    push_direction: Array = (1.0, 0.0),
    stiffness: float = 100.0,
    desired_force: float = 1.0,
    direction: float = 1.0,
) -> Line:
    """A wall whose undeformed face lies ``desired_force / stiffness`` behind the start ``tip``.

    docs/paper-readings.md, "Line and circle paths": the paper's wall faces -x, the tip pushes +x
    and travels -y (the defaults).
    """
    n = _unit(push_direction)
    depth = desired_force / stiffness
    return Line(jnp.asarray(tip, dtype=float) - depth * n, n, stiffness, direction)


def place_bore(
    tip: Array,
    radius: float = 0.08,
    stiffness: float = 100.0,
    desired_force: float = 1.0,
    direction: float = 1.0,
    push_direction: Array | None = None,
) -> Bore:
    """A bore of ``radius`` with the start ``tip`` pressed ``Fd/k`` into its wall.

    The tip pushes along ``push_direction`` (default: away from the base, so the whole bore lies
    in the paper arm's reach from theta = (45°, -45°)).
    """
    n = _unit(jnp.asarray(tip) if push_direction is None else push_direction)
    center = jnp.asarray(tip, dtype=float) - (radius + desired_force / stiffness) * n
    return Bore(center, radius, stiffness, direction)


def place_disc(
    tip: Array,
    radius: float = 0.08,
    stiffness: float = 100.0,
    desired_force: float = 1.0,
    direction: float = 1.0,
    push_direction: Array | None = None,
) -> Disc:
    """A disc of ``radius`` with the start ``tip`` pressed ``Fd/k`` into its rim.

    The tip pushes along ``push_direction`` (default: toward the base, the disc lying between the
    tip and the base).
    """
    n = _unit(-jnp.asarray(tip) if push_direction is None else push_direction)
    center = jnp.asarray(tip, dtype=float) + (radius - desired_force / stiffness) * n
    return Disc(center, radius, stiffness, direction)


def place_surface(
    kind: str,
    tip: Array,
    stiffness: float = 100.0,
    desired_force: float = 1.0,
    direction: float = 1.0,
    radius: float = 0.08,
) -> Surface:
    """Place a surface by name (``line``, ``circle``/``bore``, ``disc``) at the start ``tip``."""
    if kind not in SURFACE_KINDS:
        raise ValueError(f"path: unknown surface {kind!r}; allowed: {sorted(SURFACE_KINDS)}")
    if stiffness <= 0:
        raise ValueError(f"stiffness: must be > 0 N/m, got {stiffness}")
    if SURFACE_KINDS[kind] is Line:
        return place_line(
            tip, stiffness=stiffness, desired_force=desired_force, direction=direction
        )
    placer = place_bore if SURFACE_KINDS[kind] is Bore else place_disc
    return placer(tip, radius, stiffness, desired_force, direction)


def place_switched(
    kind: Array,
    tip: Array,
    stiffness: float | Array = 100.0,
    desired_force: float | Array = 1.0,
    direction: float = 1.0,
    radius: float | Array = 0.08,
) -> Switched:
    """``place_surface`` of each kind at the start ``tip``, the one used picked by ``kind``
    (``SWITCHED_KINDS``); every argument may be traced."""
    return Switched(
        jnp.asarray(kind, jnp.int32),
        place_line(tip, stiffness=stiffness, desired_force=desired_force, direction=direction),
        place_bore(tip, radius, stiffness, desired_force, direction),
        place_disc(tip, radius, stiffness, desired_force, direction),
    )


def start_tip(arm: ArmParams, q0: Array) -> Array:
    """Tip position at the start configuration ``q0`` (for the placement helpers)."""
    return tip_position(arm, jnp.asarray(q0, dtype=float))
