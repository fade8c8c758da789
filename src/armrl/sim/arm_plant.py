"""A plant for any serial arm read from a file (``armrl.sim.arms``) pressing on a 3D surface
(``armrl.sim.surfaces3d``).

The arm's rigid-body dynamics with the contact force through the transposed tip Jacobian:

    (M(q) + diag(armature)) ddq = tau_m + J(q)^T f(p, v) - c(q, dq) - g(q) - b dq - k (q - q_s)

with p = tip_position(q), v = J(q) dq and f the surface's force on the tip
(``surfaces3d.contact_force``: F = max(k d + c dd/dt, 0) along -n plus friction), re-evaluated
at every integrator stage. The motor torque ``tau_m`` is clipped to the arm's torque limits
(``Arm.torque_range``) and held over the period (zero-order hold). ``step(plant, state, tau)``
advances one period ``dt`` (1 ms) with ``armrl.sim.integrators`` (RK4 by default); states are
``armrl.sim.plants.PlantState`` (q, dq and the step count). Pure functions of their arguments:
``jit``, ``vmap``, ``grad``, float32 and float64.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim import arms
from armrl.sim import surfaces3d as s3
from armrl.sim.contact import ContactModel
from armrl.sim.integrators import integrate
from armrl.sim.plants import Failure, Observation, PlantInterface, PlantState
from armrl.sim.surfaces import ContactReading


class ArmPlant:
    """An ``arms.Arm`` with an optional 3D surface (and its damping and friction)."""

    arm: arms.Arm
    surface: s3.Surface3D | None = None  #: contact surface; None: free motion
    contact: ContactModel | None = None  #: damping and friction of the surface (no mass)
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


def initial_state(plant: ArmPlant, q0: Array, dq0: Array | None = None) -> PlantState:
    """At joint angles ``q0`` [rad] (rates ``dq0``, default 0), time 0."""
    q0 = jnp.asarray(q0, dtype=jnp.result_type(float))
    dq0 = jnp.zeros_like(q0) if dq0 is None else jnp.asarray(dq0, q0.dtype)
    return PlantState(q0, dq0, jnp.zeros(q0.shape[:-1], jnp.int32))


def clip_motor(plant: ArmPlant, tau: Array) -> Array:
    """The motor torques saturated at the arm's torque limits [N·m]."""
    limits = jnp.asarray(plant.arm.torque_range, tau.dtype)
    return jnp.clip(tau, limits[..., 0], limits[..., 1])


def contact(plant: ArmPlant, q: Array, dq: Array) -> s3.Contact3D:
    """The contact at joint state (q, dq): force, penetration, frame, force on the tip."""
    p = arms.tip_position(plant.arm, q)
    v = jnp.einsum("...ij,...j->...i", arms.tip_jacobian(plant.arm, q), dq)
    return s3.contact_force(plant.surface, p, v, plant.contact)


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
    q, dq = integrate(
        lambda q, dq: accelerations(plant, q, dq, tau_held),
        state.q,
        state.dq,
        plant.dt,
        plant.substeps,
        plant.integrator,
    )
    return PlantState(q, dq, state.k + 1)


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
    c = None if plant.surface is None else s3.contact_force(plant.surface, p, v, plant.contact)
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
