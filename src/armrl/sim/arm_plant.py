"""A plant for any serial arm read from a file (``armrl.sim.arms``) pressing on a 3D surface
(``armrl.sim.surfaces3d``).

The arm's rigid-body dynamics with the contact force through the transposed tip Jacobian:

    (M(q) + diag(armature)) ddq = tau_m + J(q)^T f(p, v) - c(q, dq) - g(q) - b dq - k (q - q_s)

with p = tip_position(q), v = J(q) dq and f the surface's force on the tip
(``surfaces3d.contact_force``: F = max(k d + c dd/dt, 0) along -n plus friction), re-evaluated
at every integrator stage.

A surface with mass m (``ContactModel.mass > 0``) moves along n with its own state (s, ds/dt),
as ``armrl.sim.contact``'s planar surface: while the tip is at the face (d >= s) and pushes,
the two move together and

    F = k d + c dd/dt + m d²d/dt²,   d²d/dt² = g . ddq + e,   g = J^T n,   e = dqᵀ (∂²d/∂q²) dq

(d(q) the penetration of the tip at q; e by forward-mode differentiation of the surface's d
along the arm's kinematics, so every surface and arm has its curvature and dJ/dt terms exactly).
With friction u = g + mu tanh(|v_s| / V_SMOOTH) J^T v_s / |v_s|, the arm and the surface solve

    (M + m u gᵀ) ddq = r - b_v J^T v_s - u (k d + c dd/dt + m e)

(r: the right-hand side of free motion) by Sherman-Morrison: ddq = z - y m (g . z) / (1 + m g .
y), z and y the free arm's M⁻¹ of the right-hand side and of u. Where that F would pull or the
tip is off the face, the two part: F = 0 and m d²s/dt² = -k s - c ds/dt; a tip that catches up
with the face (d >= s after a step) takes it along (s, ds/dt = d, dd/dt).

The motor torque ``tau_m`` is clipped to the arm's torque limits (``Arm.torque_range``) and
held over the period (zero-order hold). ``step(plant, state, tau)`` advances one period ``dt``
(1 ms) with ``armrl.sim.integrators`` (RK4 by default); states are
``armrl.sim.plants.PlantState`` (q, dq, the step count and, with mass, the surface's s, ds/dt
and F). Pure functions of their arguments:
``jit``, ``vmap``, ``grad``, float32 and float64.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim import arms
from armrl.sim import contact as contact_model
from armrl.sim import surfaces3d as s3
from armrl.sim.contact import TOUCH, ContactModel
from armrl.sim.integrators import integrate
from armrl.sim.plants import Failure, Observation, PlantInterface, PlantState, integrate_held
from armrl.sim.surfaces import ContactReading


class ArmPlant:
    """An ``arms.Arm`` with an optional 3D surface (and its mass, damping and friction)."""

    arm: arms.Arm
    surface: s3.Surface3D | None = None  #: contact surface; None: free motion
    contact: ContactModel | None = None  #: mass, damping and friction of the surface
    dt: float = 1e-3  #: [s] control period
    substeps: int = 1  #: physics sub-steps per period (static)
    integrator: str = "rk4"  #: ``armrl.sim.integrators`` method (static)

    def replace(self, **changes: object) -> ArmPlant:
        return dataclasses.replace(self, **changes)


ArmPlant = dataclasses.dataclass(frozen=True)(ArmPlant)
ArmPlant = jax.tree_util.register_dataclass(
    ArmPlant,
    data_fields=["arm", "surface", "contact", "dt"],
    meta_fields=["substeps", "integrator"],
)


def _massive(plant: ArmPlant) -> bool:
    return plant.surface is not None and plant.contact is not None and plant.contact.massive


def initial_state(plant: ArmPlant, q0: Array, dq0: Array | None = None) -> PlantState:
    """At joint angles ``q0`` [rad] (rates ``dq0``, default 0), time 0; a surface with mass
    rests where the tip presses it (s = max(d, 0)), its F at zero torque."""
    q0 = jnp.asarray(q0, dtype=jnp.result_type(float))
    dq0 = jnp.zeros_like(q0) if dq0 is None else jnp.asarray(dq0, q0.dtype)
    state = PlantState(q0, dq0, jnp.zeros(q0.shape[:-1], jnp.int32))
    if not _massive(plant):
        return state
    d, rate = penetration(plant, q0, dq0)
    d = jnp.maximum(d, 0.0)
    c = massive_dynamics(plant, q0, dq0, jnp.zeros_like(q0), d, rate)
    return state._replace(surface=jnp.stack([d, jnp.where(c.touching, rate, 0.0), c.force], -1))


def clip_motor(plant: ArmPlant, tau: Array) -> Array:
    """The motor torques saturated at the arm's torque limits [N·m]."""
    limits = jnp.asarray(plant.arm.torque_range, tau.dtype)
    return jnp.clip(tau, limits[..., 0], limits[..., 1])


def contact(plant: ArmPlant, q: Array, dq: Array, force: Array | None = None) -> s3.Contact3D:
    """The contact at joint state (q, dq): force, penetration, frame, force on the tip (with a
    surface of mass: its F, ``force``, from the plant state)."""
    p = arms.tip_position(plant.arm, q)
    v = jnp.einsum("...ij,...j->...i", arms.tip_jacobian(plant.arm, q), dq)
    return s3.contact_force(plant.surface, p, v, plant.contact, force)


def true_force(plant: ArmPlant, state: PlantState) -> Array:
    """The normal force F [N] between the tip and the surface at ``state``."""
    if _massive(plant):
        return state.surface[..., 2]
    return contact(plant, state.q, state.dq).force


def penetration(plant: ArmPlant, q: Array, dq: Array) -> tuple[Array, Array]:
    """The tip's penetration d [m] and its rate dd/dt [m/s] at joint state (q, dq)."""
    depth, rate = jax.jvp(lambda x: _depth(plant, x), (q,), (dq,))
    return depth, rate


def _depth(plant: ArmPlant, q: Array) -> Array:
    return s3.contact_frame(plant.surface, arms.tip_position(plant.arm, q))[0]


def massive_dynamics(
    plant: ArmPlant, q: Array, dq: Array, tau_held: Array, s: Array, ds: Array
) -> contact_model.Contact:
    """The module docstring's accelerations and F with a surface of mass at joint state (q, dq)
    [rad, rad/s], held torque ``tau_held`` [N·m] and surface state (s, ds/dt) [m, m/s]."""
    arm, model, k = plant.arm, plant.contact, plant.surface.stiffness
    jac = arms.tip_jacobian(arm, q)
    v = jnp.einsum("...ij,...j->...i", jac, dq)
    _, n, _ = s3.contact_frame(plant.surface, arms.tip_position(arm, q))

    def rate(x: Array) -> Array:
        return jax.jvp(lambda y: _depth(plant, y), (x,), (dq,))[1]

    (depth, d_rate), (_, e) = jax.jvp(lambda x: (_depth(plant, x), rate(x)), (q,), (dq,))
    v_s, speed = s3.slip(v, n)
    joint = lambda f: jnp.einsum("...ji,...j->...i", jac, f)  # noqa: E731  J^T f
    g = joint(n)
    u = g + (s3.friction_coefficient(model, speed)[..., None] * joint(v_s))
    m, c = model.mass, model.damping
    base = k * depth + c * d_rate
    free_rhs = tau_held - arms.bias_torques(arm, q, dq) + arms.passive_torques(arm, q, dq)
    held_rhs = free_rhs - model.viscous_friction * joint(v_s) - u * (base + m * e)[..., None]
    columns = jnp.stack([free_rhs, held_rhs, u], axis=-1)
    free, z, y = jnp.moveaxis(arms.mass_solve(arm, q, columns), -1, 0)
    gz, gy = jnp.sum(g * z, -1), jnp.sum(g * y, -1)
    held = z - (m * gz / (1.0 + m * gy))[..., None] * y
    d_acc = jnp.sum(g * held, -1) + e
    return contact_model.with_mass(model, k, base, d_acc, depth, s, ds, held, free)


def accelerations(plant: ArmPlant, q: Array, dq: Array, tau_held: Array) -> Array:
    """ddq of the module docstring with the motor torque ``tau_held`` [N·m]."""
    if plant.surface is None:
        return arms.forward_dynamics(plant.arm, q, dq, tau_held)
    jac = arms.tip_jacobian(plant.arm, q)
    v = jnp.einsum("...ij,...j->...i", jac, dq)
    p = arms.tip_position(plant.arm, q)
    f_tip = s3.contact_force(plant.surface, p, v, plant.contact).tip_force
    tau_contact = jnp.einsum("...ji,...j->...i", jac, f_tip)
    return arms.forward_dynamics(plant.arm, q, dq, tau_held + tau_contact)


def step(plant: ArmPlant, state: PlantState, tau: Array) -> PlantState:
    """One control period with the motor torque ``tau`` [N·m] clipped and held."""
    tau_held = clip_motor(plant, jnp.asarray(tau, state.q.dtype))
    if _massive(plant):
        return _massive_step(plant, state, tau_held)
    return integrate_held(plant, accelerations, state, tau_held)


def _massive_step(plant: ArmPlant, state: PlantState, tau_held: Array) -> PlantState:
    """``step`` with a surface of mass: the arm and the surface (s, ds/dt) integrated together,
    then the catch and the new F (``armrl.sim.plants``' planar step, the same order)."""
    n = state.q.shape[-1]

    def accel(x: Array, dx: Array) -> Array:
        c = massive_dynamics(plant, x[..., :n], dx[..., :n], tau_held, x[..., n], dx[..., n])
        return jnp.concatenate([c.ddq, c.dds[..., None]], axis=-1)

    x = jnp.concatenate([state.q, state.surface[..., :1]], axis=-1)
    dx = jnp.concatenate([state.dq, state.surface[..., 1:2]], axis=-1)
    x, dx = integrate(accel, x, dx, plant.dt, plant.substeps, plant.integrator)
    q, dq, s, ds = x[..., :n], dx[..., :n], x[..., n], dx[..., n]
    d, rate = penetration(plant, q, dq)
    caught = d >= s - TOUCH  # the tip at the face takes it along
    s, ds = jnp.where(caught, d, s), jnp.where(caught, rate, ds)
    force = massive_dynamics(plant, q, dq, tau_held, s, ds).force
    return PlantState(q, dq, state.k + 1, jnp.stack([s, ds, force], axis=-1))


def failure(plant: ArmPlant, state: PlantState) -> Array:
    """``plants.Failure`` code: non-finite state, else a joint outside ``Arm.joint_range``."""
    finite = jnp.all(jnp.isfinite(state.q), -1) & jnp.all(jnp.isfinite(state.dq), -1)
    ranges = jnp.asarray(plant.arm.joint_range, state.q.dtype)
    inside = jnp.all((state.q >= ranges[..., 0]) & (state.q <= ranges[..., 1]), -1)
    code = jnp.where(inside, int(Failure.NONE), int(Failure.JOINT_LIMIT))
    return jnp.where(finite, code, int(Failure.NON_FINITE)).astype(jnp.int32)


class ArmObservation(NamedTuple):
    """What the encoders and the force sensor read (the force: the contact law's true F)."""

    q: Array  #: [rad] joint angles
    dq: Array  #: [rad/s] joint rates
    tip: Array  #: [m] (..., 3) tip position
    tip_velocity: Array  #: [m/s] (..., 3) tip velocity
    contact: s3.Contact3D | None  #: None without a surface
    failure: Array  #: int32 ``Failure`` code


def observe(plant: ArmPlant, state: PlantState) -> ArmObservation:
    p = arms.tip_position(plant.arm, state.q)
    v = jnp.einsum("...ij,...j->...i", arms.tip_jacobian(plant.arm, state.q), state.dq)
    c = None
    if plant.surface is not None:
        force = state.surface[..., 2] if _massive(plant) else None
        c = s3.contact_force(plant.surface, p, v, plant.contact, force)
    return ArmObservation(state.q, state.dq, p, v, c, failure(plant, state))


def observation(plant: ArmPlant, state: PlantState) -> Observation:
    """``observe`` as ``armrl.sim.plants.Observation`` (the contact a ``ContactReading`` with
    3D n and t), what the force task's rules and ``armrl.control.force`` read."""
    obs = observe(plant, state)
    c = obs.contact
    reading = None
    if c is not None:
        reading = ContactReading(
            c.force, c.penetration, c.tangential_velocity, c.normal_velocity, c.normal, c.tangent
        )
    return Observation(obs.q, obs.dq, obs.tip, obs.tip_velocity, reading, obs.failure)


def _initial_state(plant: ArmPlant, q0: Array, key: Array | None = None) -> PlantState:
    del key  # no sensor or actuator noise model
    return initial_state(plant, q0)


def _jacobian(plant: ArmPlant, state: PlantState) -> Array:
    return arms.tip_jacobian(plant.arm, state.q)


#: ``ArmPlant`` behind ``armrl.sim.plants.PlantInterface`` (the Jacobian 3 x n).
INTERFACE = PlantInterface(_initial_state, step, observation, _jacobian, jnp)
