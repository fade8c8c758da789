"""The surface as a mass-spring-damper along its normal, with friction along it.

The surfaces of ``armrl.sim.surfaces`` are massless springs, F = k max(d, 0) with d the tip's
penetration. A ``ContactModel`` gives the surface a mass m [kg] and a damping c [N·s/m] along
the push direction n, and friction along the travel tangent t:

Surface with mass (m > 0; ``massive``): the surface's face has its own displacement s [m] along
n (0: undeformed) and rate ds/dt. While the tip is at the face (d >= s) and pushes, the two move
together (s = d) and the force between them is

    F = k d + c dd/dt + m d²d/dt²,   d²d/dt² = n . (J ddtheta + dJ/dt dtheta) + kappa v_t²

(kappa: 0 on the line, 1/r inside the bore, -1/r on the disc, r the distance from the centre),
solved together with the arm's eq. (13), M ddtheta = tau - V - b dtheta + J^T f, as one linear
system (the surface's mass adds m (J^T u)(J^T n)^T to M). Where that F would pull (F < 0), or
the tip is off the face (d < s), the two part: F = 0 and the surface rings on its own,
m d²s/dt² = -k s - c ds/dt. The tip that catches up with the face (d >= s after a step) takes
it along: s, ds/dt are set to d, dd/dt (an inelastic catch; the arm's velocity is kept).

Surface without mass (m = 0): a spring-damper, F = max(k d + c dd/dt, 0) while d > 0, else 0.

Friction, while F > 0: the tip feels, along t,

    f_t = -(mu F tanh(v_t / V_SMOOTH) + b_v v_t)

with v_t = v . t the tip's tangential velocity: Coulomb friction mu F, smoothed over
``V_SMOOTH`` (1 mm/s) so that it is a continuous function of the state, plus viscous friction
b_v. The force on the tip is f = -F n + f_t t; in joint space J^T f.

The sensor's F is the force between the tip and the surface at the state, with the torque held
over the step that reached it (with mass, F depends on the acceleration: it is kept in the
plant state, ``PlantState.surface[..., 2]``).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim import dynamics as dyn
from armrl.sim.surfaces import Bore, Disc, Line, Surface, Switched, contact_frame, pick

V_SMOOTH = 1e-3  #: [m/s] tangential speed over which Coulomb friction rises to mu F (tanh)
TOUCH = 1e-6  #: [m] the tip counts as at the surface's face within this of it (float32: a tip
#: position 0.6 m from the base resolves to 6e-8 m)


class ContactModel:
    """Surface mass, damping and friction (see the module docstring)."""

    mass: float = 0.0  #: [kg] surface mass m along the normal
    damping: float = 0.0  #: [N·s/m] surface damping c along the normal
    friction: float = 0.0  #: [-] Coulomb friction coefficient mu
    viscous_friction: float = 0.0  #: [N·s/m] viscous friction b_v along the tangent
    massive: bool = False  #: the surface has its own state (m > 0) (static)


ContactModel = dataclasses.dataclass(frozen=True)(ContactModel)
ContactModel = jax.tree_util.register_dataclass(
    ContactModel,
    data_fields=["mass", "damping", "friction", "viscous_friction"],
    meta_fields=["massive"],
)


def curvature(surface: Surface, p: Array) -> Array:
    """kappa [1/m]: d²d/dt² = n . a + kappa v_t² on ``surface`` at tip position ``p``."""
    if isinstance(surface, Switched):
        each = (surface.line, surface.bore, surface.disc)
        return pick(surface.kind, tuple(curvature(s, p) for s in each))
    if isinstance(surface, Line):
        return jnp.zeros(p.shape[:-1], p.dtype)
    offset = p - surface.center
    dist = jnp.sqrt(jnp.sum(offset * offset, axis=-1) + 1e-12)
    if isinstance(surface, Bore):
        return 1.0 / dist
    if isinstance(surface, Disc):
        return -1.0 / dist
    raise TypeError(f"surface: expected Line, Bore or Disc, got {type(surface).__name__}")


class Contact(NamedTuple):
    """One evaluation of the contact dynamics."""

    ddq: Array  #: [rad/s²] joint accelerations, shape (..., 2)
    dds: Array  #: [m/s²] the surface's acceleration along n (0 without mass)
    force: Array  #: [N] normal force F between tip and surface
    touching: Array  #: [-] the tip at the surface's face (massive) or inside it


def _pair(a: Array, b: Array) -> Array:
    return jnp.stack([a, b], axis=-1)


def dynamics(
    model: ContactModel,
    surface: Surface,
    arm: dyn.ArmParams,
    q: Array,
    dq: Array,
    tau: Array,
    s: Array | None = None,
    ds: Array | None = None,
) -> Contact:
    """Eq. (13) with the contact of the module docstring: accelerations and F at joint state
    (q, dq) [rad, rad/s], held torque ``tau`` [N·m] and (massive) surface state (s, ds) [m, m/s]."""
    t = dyn._trig(q)
    x, y = dyn._tip_from(arm, t)
    p = _pair(x, y)
    j11, j12, j21, j22 = dyn._jacobian_from(arm, t)
    dq1, dq2 = dq[..., 0], dq[..., 1]
    v = _pair(j11 * dq1 + j12 * dq2, j21 * dq1 + j22 * dq2)
    depth, n, tan = contact_frame(surface, p)
    d_rate = jnp.sum(v * n, axis=-1)
    v_t = jnp.sum(v * tan, axis=-1)
    # Joint-space directions of n and t: g = J^T n, h = J^T t.
    g1, g2 = j11 * n[..., 0] + j21 * n[..., 1], j12 * n[..., 0] + j22 * n[..., 1]
    h1, h2 = j11 * tan[..., 0] + j21 * tan[..., 1], j12 * tan[..., 0] + j22 * tan[..., 1]
    hb = arm.l1 * arm.l2 * (arm.m2 + arm.m_load) * t.s2
    r1 = tau[..., 0] + hb * dq2 * (dq2 + 2.0 * dq1) - arm.b1 * dq1
    r2 = tau[..., 1] - hb * dq1 * dq1 - arm.b2 * dq2
    m11, m12, m22 = dyn._mass_entries(arm, t.c2)
    free = dyn._solve(m11, m12, m22, r1, r2)
    k, c, m = surface.stiffness, model.damping, model.mass
    # F = k d + c dd/dt + m (g . ddq + e), e = n . (dJ/dt dtheta) + kappa v_t²
    w1, w12 = dq1, dq1 + dq2
    a0x = -arm.l1 * t.c1 * w1 * w1 - arm.l2 * t.c12 * w12 * w12
    a0y = -arm.l1 * t.s1 * w1 * w1 - arm.l2 * t.s12 * w12 * w12
    e = a0x * n[..., 0] + a0y * n[..., 1] + curvature(surface, p) * v_t * v_t
    sigma = jnp.tanh(v_t / V_SMOOTH)
    mu = model.friction
    # J^T f = -F u - b_v v_t h with u = g + mu sigma h (the normal force and Coulomb friction)
    u1, u2 = g1 + mu * sigma * h1, g2 + mu * sigma * h2
    base = k * depth + c * d_rate
    bv = model.viscous_friction * v_t
    if model.massive:
        # (M + m u g^T) ddq = r - b_v v_t h - u (k d + c dd/dt + m e)
        a11, a12 = m11 + m * u1 * g1, m12 + m * u1 * g2
        a21, a22 = m12 + m * u2 * g1, m22 + m * u2 * g2
        f0 = base + m * e
        b1 = r1 - bv * h1 - u1 * f0
        b2 = r2 - bv * h2 - u2 * f0
        inv = 1.0 / (a11 * a22 - a12 * a21)
        held = _pair((a22 * b1 - a12 * b2) * inv, (a11 * b2 - a21 * b1) * inv)
        d_acc = g1 * held[..., 0] + g2 * held[..., 1] + e
        return with_mass(model, k, base, d_acc, depth, s, ds, held, free)
    touching = depth > 0.0
    force = jnp.where(touching, jnp.maximum(base, 0.0), 0.0)
    pressed = force > 0.0
    b1 = r1 - jnp.where(pressed, bv * h1 + u1 * force, 0.0)
    b2 = r2 - jnp.where(pressed, bv * h2 + u2 * force, 0.0)
    ddq = dyn._solve(m11, m12, m22, b1, b2)
    return Contact(ddq, jnp.zeros_like(force), force, touching)


def with_mass(
    model: ContactModel,
    k: Array,
    base: Array,
    d_acc: Array,
    depth: Array,
    s: Array,
    ds: Array,
    held: Array,
    free: Array,
) -> Contact:
    """The surface with mass (module docstring) given the arm's accelerations moving with it
    (``held``) and apart from it (``free``) [rad/s²] and d²d/dt² with it (``d_acc``) [m/s²]:
    while the tip is at the face (d >= s) and F = k d + c dd/dt + m d²d/dt² >= 0 (``base``: k d
    + c dd/dt [N]) the two move together; else F = 0 and m d²s/dt² = -k s - c ds/dt. Every
    plant with a surface of mass (this module's planar arm, ``armrl.sim.arm_plant``) ends here."""
    m, c = model.mass, model.damping
    force = base + m * d_acc
    touching = depth >= s - TOUCH
    together = touching & (force >= 0.0)
    ddq = jnp.where(together[..., None], held, free)
    dds = jnp.where(together, d_acc, -(k * s + c * ds) / m)
    return Contact(ddq, dds, jnp.where(together, force, 0.0), touching)


def surface_rate(surface: Surface, arm: dyn.ArmParams, q: Array, dq: Array) -> tuple[Array, Array]:
    """The tip's penetration d [m] and its rate dd/dt [m/s] at joint state (q, dq)."""
    p = dyn.tip_position(arm, q)
    v = dyn.tip_velocity(arm, q, dq)
    depth, n, _ = contact_frame(surface, p)
    return depth, jnp.sum(v * n, axis=-1)
