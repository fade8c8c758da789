"""Plants: the arm plus what acts on it (contact surface, payload, disturbances), stepped in time.

A plant is a frozen dataclass registered as a pytree: the physical numbers are leaves (so a batch
of plants, or a gradient with respect to a mass, is ordinary JAX), while the integrator name and
sub-step count are static. ``step(plant, state, tau, noise) -> state`` advances one control
period ``dt`` with the motor torque held (zero-order hold); ``observe(plant, state)`` reads the
sensors. Neither ever raises inside a jitted loop: a non-finite state or a violated joint or
workspace limit is reported as a failure code (``Failure``).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim import contact as contact_model
from armrl.sim import sensing
from armrl.sim.disturbances import WindowDisturbance, disturbance_torque
from armrl.sim.dynamics import (
    ArmParams,
    clip_torque,
    forward_dynamics,
    forward_dynamics_with_tip_force,
    jacobian,
    one_link_forward_dynamics,
    tip_position,
    tip_velocity,
)
from armrl.sim.integrators import integrate
from armrl.sim.sensing import ActuatorModel, ActuatorState, SensorModel, SensorState
from armrl.sim.surfaces import ContactReading, Surface, normal_force, read_contact, tip_force
from armrl.sim.trig import SINCOS


class Failure(enum.IntEnum):
    """Why a plant state is unusable; 0 means it is fine."""

    NONE = 0
    NON_FINITE = 1
    JOINT_LIMIT = 2
    WORKSPACE = 3


FAILURE_REASONS: tuple[str, ...] = tuple(f.name.lower() for f in Failure)
# The codes as plain ints for the host loops (an IntEnum member's lookup costs microseconds).
_OK, _NON_FINITE, _JOINT_LIMIT, _WORKSPACE = (int(f) for f in Failure)


class PlantState(NamedTuple):
    """Joint state of a plant: angles [rad], rates [rad/s], and the step counter.

    Time is kept as an integer count of control periods (``elapsed`` gives seconds), so a 10 s
    trial ends on exactly step 10,000 in float32 too. The other fields are None unless the
    plant has the model that needs them (``TwoLinkPlant.contact``, ``sensor``, ``actuator``).
    """

    q: Array  #: [rad] joint angles, shape (..., n_joints)
    dq: Array  #: [rad/s] joint rates, shape (..., n_joints)
    k: Array  #: [-] control periods since the start, int32
    #: [m, m/s, N] surface with mass: its displacement s, rate ds/dt and the force F, (..., 3)
    surface: Array | None = None
    sensor: SensorState | None = None  #: the force sensor's filter, delay line and reading
    actuator: ActuatorState | None = None  #: the motor commands in flight
    key: Array | None = None  #: the sensor's and actuator's noise stream


def _pytree_dataclass(cls: type, static: tuple[str, ...]) -> type:
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    return jax.tree_util.register_dataclass(
        cls, data_fields=[n for n in names if n not in static], meta_fields=list(static)
    )


_INF2 = (math.inf, math.inf)


class TwoLinkPlant:
    """The paper's two-link SCARA arm (eqs. 13-15) with an optional surface and disturbance."""

    arm: ArmParams = ArmParams()
    surface: Surface | None = None  #: contact surface; None: free motion
    disturbance: WindowDisturbance | None = None  #: joint-window disturbance torque
    dt: float = 1e-3  #: [s] control period T (paper: 1 ms)
    q_lower: tuple[float, float] = (-math.inf, -math.inf)  #: [rad] joint lower limits
    q_upper: tuple[float, float] = _INF2  #: [rad] joint upper limits
    reach_min: float = 0.0  #: [m] smallest allowed tip distance from the base
    reach_max: float = math.inf  #: [m] largest allowed tip distance from the base
    substeps: int = 1  #: physics sub-steps per control period (static)
    integrator: str = "semi_implicit_euler"  #: "semi_implicit_euler" or "rk4" (static)
    #: sin/cos: "xla" (XLA's own) or "polynomial" (``armrl.sim.trig``: vectorises, so batched
    #: arms run several times faster; the presets' numbers were computed with "xla") (static)
    trig: str = "xla"
    #: surface mass, damping and friction (``armrl.sim.contact``); None: the massless spring
    contact: contact_model.ContactModel | None = None
    sensor: SensorModel | None = None  #: force sensor reading model; None: the true force
    actuator: ActuatorModel | None = None  #: motor delay and noise; None: the command at once

    def replace(self, **changes: object) -> TwoLinkPlant:
        return dataclasses.replace(self, **changes)


TwoLinkPlant = _pytree_dataclass(TwoLinkPlant, static=("substeps", "integrator", "trig"))


class OneLinkPlant:
    """Link 1 held fixed, link 2 driven by motor 2 (paper Sec. 5.1); state arrays of shape (1,)."""

    arm: ArmParams = ArmParams()
    disturbance: WindowDisturbance | None = None  #: window disturbance on joint 2, shape (1,)
    dt: float = 1e-3  #: [s] control period T
    q_lower: tuple[float] = (-math.inf,)  #: [rad] joint-2 lower limit
    q_upper: tuple[float] = (math.inf,)  #: [rad] joint-2 upper limit
    substeps: int = 1  #: physics sub-steps per control period (static)
    integrator: str = "semi_implicit_euler"  #: "semi_implicit_euler" or "rk4" (static)

    def replace(self, **changes: object) -> OneLinkPlant:
        return dataclasses.replace(self, **changes)


OneLinkPlant = _pytree_dataclass(OneLinkPlant, static=("substeps", "integrator"))

Plant = TwoLinkPlant | OneLinkPlant


def n_joints(plant: Plant) -> int:
    return 1 if isinstance(plant, OneLinkPlant) else 2


def _robot(plant: Plant) -> bool:
    """Whether the plant has a contact, sensor or actuator model (state besides the joints)."""
    return isinstance(plant, TwoLinkPlant) and (
        plant.contact is not None or plant.sensor is not None or plant.actuator is not None
    )


def initial_state(
    plant: Plant, q0: Array, dq0: Array | None = None, key: Array | None = None
) -> PlantState:
    """A state at rest (or moving with ``dq0``) at joint angles ``q0`` [rad], time 0.

    With a surface of mass, the surface rests where the tip presses it (s = max(d, 0)); with a
    sensor or actuator model, ``key`` (default ``jax.random.key(0)``) starts their noise."""
    q0 = jnp.asarray(q0, dtype=jnp.result_type(float))
    dq0 = jnp.zeros_like(q0) if dq0 is None else jnp.asarray(dq0, dtype=q0.dtype)
    state = PlantState(q0, dq0, jnp.zeros(q0.shape[:-1], jnp.int32))
    if not _robot(plant):
        return state
    return _robot_initial_state(plant, state, key)


def _robot_initial_state(plant: TwoLinkPlant, state: PlantState, key: Array | None) -> PlantState:
    q0, dq0 = state.q, state.dq
    zero = jnp.zeros_like(q0)
    surface = None
    if plant.contact is not None and plant.contact.massive and plant.surface is not None:
        d, rate = contact_model.surface_rate(plant.surface, plant.arm, q0, dq0)
        d = jnp.maximum(d, 0.0)  # pressed by the tip, or at rest at 0
        c = contact_model.dynamics(plant.contact, plant.surface, plant.arm, q0, dq0, zero, d, rate)
        surface = jnp.stack([d, jnp.where(c.touching, rate, 0.0), c.force], axis=-1)
    state = state._replace(surface=surface)
    if plant.sensor is not None:
        state = state._replace(sensor=sensing.sensor_init(plant.sensor, true_force(plant, state)))
    if plant.actuator is not None:
        state = state._replace(
            actuator=sensing.actuator_init(plant.actuator, q0.shape[-1], q0.shape[:-1])
        )
    if plant.sensor is not None or plant.actuator is not None:
        state = state._replace(key=jax.random.key(0) if key is None else key)
    return state


def true_force(plant: TwoLinkPlant, state: PlantState) -> Array:
    """The normal force F [N] between the tip and the surface at ``state`` (before the
    sensor's reading model)."""
    if plant.contact is None:
        return normal_force(plant.surface, tip_position(plant.arm, state.q))
    if plant.contact.massive:
        return state.surface[..., 2]
    zero = jnp.zeros_like(state.q)
    return contact_model.dynamics(
        plant.contact, plant.surface, plant.arm, state.q, state.dq, zero
    ).force


def elapsed(plant: Plant, state: PlantState) -> Array:
    """Time since the start [s]: step count times the control period."""
    return state.k * plant.dt


def clip_motor(plant: Plant, tau: Array) -> Array:
    """The motor torques ``tau`` saturated at the arm's limits [N·m] (what the plant applies)."""
    if isinstance(plant, OneLinkPlant):
        return jnp.clip(tau, -plant.arm.tau_max2, plant.arm.tau_max2)
    return clip_torque(plant.arm, tau)


def accelerations(plant: Plant, q: Array, dq: Array, tau_held: Array) -> Array:
    """Joint accelerations with the held torque ``tau_held`` plus the state-dependent contact."""
    if isinstance(plant, OneLinkPlant):
        return one_link_forward_dynamics(plant.arm, q, dq, tau_held)
    try:
        sincos = SINCOS[plant.trig]
    except KeyError:
        raise ValueError(f"trig: unknown {plant.trig!r}; allowed: {sorted(SINCOS)}") from None
    if plant.surface is None:
        return forward_dynamics(plant.arm, q, dq, tau_held, sincos)
    return forward_dynamics_with_tip_force(
        plant.arm, q, dq, tau_held, functools.partial(tip_force, plant.surface), sincos
    )


def step(plant: Plant, state: PlantState, tau: Array, noise: Array | None = None) -> PlantState:
    """Advance one control period with motor torque ``tau`` [N·m] held (zero-order hold).

    The motor torque is saturated at the arm's limits; the disturbance is evaluated at the start
    of the period (``noise``: standard normal per joint, for the random variant); the contact
    force J^T(-F n) is re-evaluated at every integrator stage.
    """
    if _robot(plant):
        return _robot_step(plant, state, jnp.asarray(tau), noise)
    tau_held = clip_motor(plant, jnp.asarray(tau)) + disturbance_torque(
        plant.disturbance, state.q, noise
    )
    return integrate_held(plant, accelerations, state, tau_held)


def integrate_held(
    plant: Any, accelerations: Callable, state: PlantState, tau_held: Array
) -> PlantState:
    """One period ``plant.dt`` of ``accelerations(plant, q, dq, tau_held)`` with the torque
    held, by the plant's integrator (``substeps``, ``integrator``): q, dq and the step count
    (a plant without contact, sensor or actuator state; ``armrl.sim.arm_plant`` too)."""
    q, dq = integrate(
        lambda q, dq: accelerations(plant, q, dq, tau_held),
        state.q,
        state.dq,
        plant.dt,
        plant.substeps,
        plant.integrator,
    )
    return PlantState(q, dq, state.k + 1)


def noise_keys(key: Array | None) -> tuple[Array | None, Array | None, Array | None]:
    """A step's split of the noise stream ``key``: (the stream's next key, the actuator's key,
    the sensor's key); all None without a stream."""
    if key is None:
        return None, None, None
    key, k_act, k_sensor = jax.random.split(key, 3)
    return key, k_act, k_sensor


def _robot_step(
    plant: TwoLinkPlant, state: PlantState, tau: Array, noise: Array | None
) -> PlantState:
    """``step`` with the contact, sensor and actuator models (``armrl.sim.contact``,
    ``armrl.sim.sensing``): the command goes through the actuator, the arm and the surface
    are integrated together, the sensor reads the new state."""
    key, k_act, k_sensor = noise_keys(state.key)
    actuator = state.actuator
    if plant.actuator is not None:
        actuator, tau = sensing.actuator_step(plant.actuator, actuator, tau, k_act)
    tau_held = clip_motor(plant, tau) + disturbance_torque(plant.disturbance, state.q, noise)
    model, surface = plant.contact, plant.surface
    q, dq, surface_state = state.q, state.dq, state.surface
    if model is None or surface is None:
        q, dq = integrate(
            lambda q, dq: accelerations(plant, q, dq, tau_held),
            q,
            dq,
            plant.dt,
            plant.substeps,
            plant.integrator,
        )
    elif not model.massive:
        q, dq = integrate(
            lambda q, dq: contact_model.dynamics(model, surface, plant.arm, q, dq, tau_held).ddq,
            q,
            dq,
            plant.dt,
            plant.substeps,
            plant.integrator,
        )
    else:

        def accel(x: Array, dx: Array) -> Array:
            c = contact_model.dynamics(
                model, surface, plant.arm, x[..., :2], dx[..., :2], tau_held, x[..., 2], dx[..., 2]
            )
            return jnp.concatenate([c.ddq, c.dds[..., None]], axis=-1)

        x = jnp.concatenate([q, surface_state[..., :1]], axis=-1)
        dx = jnp.concatenate([dq, surface_state[..., 1:2]], axis=-1)
        x, dx = integrate(accel, x, dx, plant.dt, plant.substeps, plant.integrator)
        q, dq, s, ds = x[..., :2], dx[..., :2], x[..., 2], dx[..., 2]
        d, rate = contact_model.surface_rate(surface, plant.arm, q, dq)
        caught = d >= s - contact_model.TOUCH  # the tip at the face takes it along
        s, ds = jnp.where(caught, d, s), jnp.where(caught, rate, ds)
        c = contact_model.dynamics(model, surface, plant.arm, q, dq, tau_held, s, ds)
        surface_state = jnp.stack([s, ds, c.force], axis=-1)
    new = PlantState(q, dq, state.k + 1, surface_state, None, actuator, key)
    if plant.sensor is not None:
        force = true_force(plant, new)
        new = new._replace(sensor=sensing.sensor_step(plant.sensor, state.sensor, force, k_sensor))
    return new


def failure_code(plant: Plant, q: Array, dq: Array, tip: Array | None, xp=jnp) -> Array:
    """Failure code (``Failure``) of joint angles ``q`` [rad], rates ``dq`` [rad/s] and tip
    position ``tip`` [m] (two-link; None for one link): non-finite, then the workspace, then
    a joint limit. Written for any array module ``xp`` (``jax.numpy``, ``numpy``), so that a
    plant simulated elsewhere (``armrl.mujoco``) fails by the same rule."""
    finite = xp.all(xp.isfinite(q), axis=-1) & xp.all(xp.isfinite(dq), axis=-1)
    lower = xp.asarray(plant.q_lower, q.dtype)
    upper = xp.asarray(plant.q_upper, q.dtype)
    joints_ok = xp.all((q >= lower) & (q <= upper), axis=-1)
    code = xp.where(joints_ok, _OK, _JOINT_LIMIT)
    if tip is not None:
        reach = xp.sqrt(xp.sum(tip * tip, axis=-1))
        inside = (reach >= plant.reach_min) & (reach <= plant.reach_max)
        code = xp.where(inside, code, _WORKSPACE)
    return xp.where(finite, code, _NON_FINITE).astype(xp.int32)


def failure(plant: Plant, state: PlantState) -> Array:
    """Failure code (``Failure``) of a state: non-finite, joint limit, or workspace limit."""
    tip = tip_position(plant.arm, state.q) if isinstance(plant, TwoLinkPlant) else None
    return failure_code(plant, state.q, state.dq, tip)


class Observation(NamedTuple):
    """What the sensors read: joints, tip, contact (None without a surface), failure code."""

    q: Array  #: [rad] joint angles
    dq: Array  #: [rad/s] joint rates
    tip: Array  #: [m] tip position (two-link) or joint-2 angle copy (one-link)
    tip_velocity: Array  #: [m/s] tip velocity (two-link) or joint-2 rate copy (one-link)
    contact: ContactReading | None  #: its force is the sensor's reading
    failure: Array  #: int32 ``Failure`` code
    #: [N] the true normal force where a sensor model reads another (None: ``contact.force``)
    true_force: Array | None = None


def observe(plant: Plant, state: PlantState) -> Observation:
    """Read the plant's sensors at ``state``."""
    if isinstance(plant, OneLinkPlant):
        return Observation(state.q, state.dq, state.q, state.dq, None, failure(plant, state))
    tip = tip_position(plant.arm, state.q)
    vel = tip_velocity(plant.arm, state.q, state.dq)
    contact = None if plant.surface is None else read_contact(plant.surface, tip, vel)
    if contact is None or not _robot(plant):
        return Observation(state.q, state.dq, tip, vel, contact, failure(plant, state))
    force = true_force(plant, state)
    read = force if plant.sensor is None else state.sensor.reading
    true = None if plant.sensor is None else force
    return Observation(
        state.q, state.dq, tip, vel, contact._replace(force=read), failure(plant, state), true
    )


class PlantInterface(NamedTuple):
    """A plant as the tasks use it: the functions that start, step and read it, and the array
    module its states are made of. ``SIMULATED`` is armrl's own (pure JAX: jit, vmap, scan);
    ``armrl.mujoco.plant.MujocoArm.interface()`` is MuJoCo's (NumPy, stepped on the host, each
    state once and in order). The force task's rules (``armrl.tasks``) run unchanged on
    either."""

    #: (plant, q0, key=None) -> PlantState at rest at q0 [rad], time 0 (``key``: the sensor's
    #: and actuator's noise stream)
    initial_state: Callable
    step: Callable  #: (plant, state, tau) -> PlantState one period later, tau [N·m] held
    observe: Callable  #: (plant, state) -> Observation (joints, tip, contact, failure)
    jacobian: Callable  #: (plant, state) -> tip Jacobian J(theta), (2, 2)
    xp: Any = jnp  #: the array module of the states (``jax.numpy`` or ``numpy``)


def _jacobian(plant: Plant, state: PlantState) -> Array:
    return jacobian(plant.arm, state.q)


def _step(plant: Plant, state: PlantState, tau: Array) -> PlantState:
    return step(plant, state, tau)


def simulate(
    plant: Plant, state: PlantState, torques: Array, noise: Array | None = None
) -> tuple[PlantState, PlantState]:
    """Open-loop run: apply ``torques`` (shape (steps, n_joints)); return (final, trajectory)."""

    def body(s: PlantState, inputs: tuple[Array, Array | None]) -> tuple[PlantState, PlantState]:
        nxt = step(plant, s, *inputs)
        return nxt, nxt

    # Two steps per loop iteration: the same arithmetic, and XLA then vectorises the batched
    # loop that reads a torque row per step (with one it does not: docs/benchmarks.md).
    return jax.lax.scan(body, state, (jnp.asarray(torques), noise), unroll=2)


#: armrl's own plants (``TwoLinkPlant``, ``OneLinkPlant``) behind ``PlantInterface``.
SIMULATED = PlantInterface(initial_state, _step, observe, _jacobian, jnp)
