"""Task distributions: the force task's fields drawn per trial, inside a compiled program.

A ``Distribution`` names, per field, what a trial draws (``None``: the base task's value):

* ``Range(low, high)``: uniform in [low, high]; ``log=True``: log-uniform,
  x = exp(u), u ~ U(ln low, ln high);
* ``Choices(values)``: one of ``values``, each with probability 1 / len(values);
* ``SetPointDraw`` (Fd, Vd): a profile of the trial's time, its kind one of ``kinds`` with equal
  probability: ``constant`` (one level), ``steps`` (``segments`` levels held, switching at sorted
  times uniform in [min_hold, duration - min_hold]: ``profile.random_steps``), ``ramp`` (the same
  breakpoints, interpolated), ``sine`` (offset o ~ U(low, high), amplitude a = u min(o - low,
  high - o) with u ~ U(0, 1), frequency ~ U(0, max_frequency), phase 0); every level in
  [low, high].

``draw(spec, key)`` is pure: the i-th field of ``FIELDS`` draws from ``fold_in(key, i)``, so a
key gives the same trial every time and a field's values do not depend on which other fields
are drawn. ``trial_params(base, draw)`` makes the trial's ``ForceTrackingParams`` from them
(every value may be traced): the surface re-placed at the start tip for the drawn kind, radius,
k and Fd(0) (a drawn kind: ``armrl.sim.surfaces.Switched``), the start angles, the set points
as profiles, the contact, sensor and actuator numbers. ``with_models(base, spec)`` gives the
base task the contact, sensor and actuator models that the drawn fields need (their structure
is static: the same for every trial).

The training loops draw a task per trial from ``fold_in`` of their own keys
(``armrl.train.blocks``); an evaluation suite draws from keys of its own seed
(``armrl.train.suite``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim.contact import ContactModel
from armrl.sim.sensing import ActuatorModel, SensorModel
from armrl.sim.surfaces import (
    Bore,
    Disc,
    Line,
    place_bore,
    place_disc,
    place_line,
    place_switched,
    start_tip,
)
from armrl.tasks import force_tracking as ft
from armrl.tasks import profile
from armrl.tasks.profile import Profile

#: profile kinds of a ``SetPointDraw``, in the order of their codes
PROFILE_KINDS = ("constant", "steps", "ramp", "sine")
#: surface kinds a trial may draw (``armrl.sim.surfaces.SWITCHED_KINDS`` order)
SURFACES = ("line", "bore", "disc")


class Range(NamedTuple):
    low: float
    high: float
    log: bool = False  #: log-uniform (low > 0)


class Choices(NamedTuple):
    values: tuple[float, ...]


class SetPointDraw(NamedTuple):
    low: float  #: lowest level
    high: float  #: highest level
    kinds: tuple[str, ...] = ("constant",)  #: of ``PROFILE_KINDS``
    segments: int = 3  #: [-] levels of a steps or ramp profile
    min_hold: float = 1.0  #: [s] no switch closer to either end of the trial
    max_frequency: float = 1.0  #: [Hz] of a sine
    duration: float = ft.SUCCESS.duration  #: [s] a trial's length


class Distribution(NamedTuple):
    """What a trial draws (see the module docstring); None: the base task's value."""

    surface: Choices | None = None  #: indices into ``SURFACES``
    radius: Range | Choices | None = None  #: [m] of a bore or disc
    stiffness: Range | Choices | None = None  #: [N/m] k
    desired_force: SetPointDraw | None = None  #: [N] Fd
    desired_speed: SetPointDraw | None = None  #: [cm/s] Vd
    surface_mass: Range | Choices | None = None  #: [kg] (the surface has its own state)
    surface_damping: Range | Choices | None = None  #: [N·s/m]
    friction: Range | Choices | None = None  #: [-] Coulomb mu
    sensor_noise: Range | Choices | None = None  #: [N] standard deviation
    torque_noise: Range | Choices | None = None  #: [N·m] standard deviation per joint
    q1_deg: Range | Choices | None = None  #: [deg] start angle of joint 1
    q2_deg: Range | Choices | None = None  #: [deg] start angle of joint 2


FIELDS = Distribution._fields


class Draw(NamedTuple):
    """One trial's drawn values, the fields of ``Distribution`` (None: not drawn)."""

    surface: Array | None = None
    radius: Array | None = None
    stiffness: Array | None = None
    desired_force: Profile | None = None
    desired_speed: Profile | None = None
    surface_mass: Array | None = None
    surface_damping: Array | None = None
    friction: Array | None = None
    sensor_noise: Array | None = None
    torque_noise: Array | None = None
    q1_deg: Array | None = None
    q2_deg: Array | None = None


def draw_number(spec: Range | Choices, key: Array) -> Array:
    """One number of a ``Range`` (uniform, or log-uniform) or of ``Choices``."""
    if isinstance(spec, Choices):
        values = jnp.asarray(spec.values, float)
        return values[jax.random.randint(key, (), 0, len(spec.values))]
    if spec.log:
        lo, hi = math.log(spec.low), math.log(spec.high)
        return jnp.exp(jax.random.uniform(key, (), minval=lo, maxval=hi))
    return jax.random.uniform(key, (), minval=spec.low, maxval=spec.high)


def draw_set_point(spec: SetPointDraw, key: Array) -> Profile:
    """One profile of a ``SetPointDraw`` (a steps-only draw is ``profile.random_steps``)."""
    if spec.kinds == ("steps",):
        return profile.random_steps(
            key, spec.low, spec.high, spec.segments, spec.duration, spec.min_hold
        )
    k_kind, k_steps, k_offset, k_amplitude, k_frequency = jax.random.split(key, 5)
    codes = jnp.asarray([PROFILE_KINDS.index(k) for k in spec.kinds], jnp.int32)
    code = codes[jax.random.randint(k_kind, (), 0, len(spec.kinds))]
    steps = profile.random_steps(
        k_steps, spec.low, spec.high, spec.segments, spec.duration, spec.min_hold
    )
    offset = jax.random.uniform(k_offset, (), minval=spec.low, maxval=spec.high)
    room = jnp.minimum(offset - spec.low, spec.high - offset)
    amplitude = jax.random.uniform(k_amplitude, ()) * room
    frequency = jax.random.uniform(k_frequency, (), minval=0.0, maxval=spec.max_frequency)
    values = jnp.asarray(steps.values)
    sine, constant = code == PROFILE_KINDS.index("sine"), code == PROFILE_KINDS.index("constant")
    values = jnp.where(sine, offset, jnp.where(constant, values[0], values))
    return Profile(
        steps.times,
        values,
        (code == PROFILE_KINDS.index("ramp")).astype(values.dtype),
        jnp.where(sine, amplitude, 0.0),
        jnp.where(sine, frequency, 0.0),
        jnp.zeros((), values.dtype),
    )


def draw_field(spec: Range | Choices | SetPointDraw, key: Array):
    """One field's value (``draw_number`` or ``draw_set_point``)."""
    if isinstance(spec, SetPointDraw):
        return draw_set_point(spec, key)
    return draw_number(spec, key)


def draw(spec: Distribution, key: Array) -> Draw:
    """A trial's values: field i of ``FIELDS`` from ``fold_in(key, i)`` (see the module
    docstring)."""
    values = {}
    for i, name in enumerate(FIELDS):
        field = getattr(spec, name)
        values[name] = None if field is None else draw_field(field, jax.random.fold_in(key, i))
    surface = values["surface"]
    if surface is not None:
        values["surface"] = surface.astype(jnp.int32)
    return Draw(**values)


def _set_point_profile(value: float | Array, prof: Profile | None) -> Profile:
    """A set point as a profile (a constant one where it has none)."""
    if prof is not None:
        return prof
    return Profile(jnp.zeros(1), jnp.reshape(jnp.asarray(value, float), (1,)))


def as_profiles(params: ft.ForceTrackingParams) -> ft.ForceTrackingParams:
    """The task with both set points as profiles (the same values): the form whose set
    points are data, for a batch of tasks."""
    return params._replace(
        force_profile=_set_point_profile(params.desired_force, params.force_profile),
        speed_profile=_set_point_profile(params.desired_speed, params.speed_profile),
    )


def with_models(base: ft.ForceTrackingParams, spec: Distribution) -> ft.ForceTrackingParams:
    """``base`` with the models its drawn fields need: a contact model where the mass,
    damping or friction is drawn (with its own surface state where the mass is), a sensor
    model where its noise is, an actuator model where the torque noise is; with both set
    points as profiles where either is drawn."""
    plant = base.plant
    if any(getattr(spec, n) is not None for n in ("surface_mass", "surface_damping", "friction")):
        model = plant.contact or ContactModel()
        massive = model.massive or spec.surface_mass is not None
        plant = plant.replace(contact=dataclasses.replace(model, massive=massive))
    if spec.sensor_noise is not None and plant.sensor is None:
        plant = plant.replace(sensor=SensorModel())
    if spec.torque_noise is not None and plant.actuator is None:
        plant = plant.replace(actuator=ActuatorModel())
    base = base._replace(plant=plant)
    if spec.desired_force is not None or spec.desired_speed is not None:
        base = as_profiles(base)
    return base


def _placed(base: ft.ForceTrackingParams, d: Draw, q0: Array, fd0: Array, stiffness: Array):
    """The base's surface re-placed at the start tip of ``q0`` for Fd(0) ``fd0`` [N] and
    ``stiffness`` [N/m]: of the drawn kind (``Switched``, the base's direction; the radius the
    drawn one, else the base's, else 0.08 m), else of the base's kind."""
    surface = base.plant.surface
    tip = start_tip(base.plant.arm, q0)
    radius = getattr(surface, "radius", 0.08) if d.radius is None else d.radius
    if d.surface is not None:
        return place_switched(d.surface, tip, stiffness, fd0, surface.direction, radius)
    if isinstance(surface, Line):
        return place_line(tip, surface.normal, stiffness, fd0, surface.direction)
    if isinstance(surface, Bore):
        return place_bore(tip, radius, stiffness, fd0, surface.direction)
    if isinstance(surface, Disc):
        return place_disc(tip, radius, stiffness, fd0, surface.direction)
    raise TypeError(f"surface: expected Line, Bore or Disc, got {type(surface).__name__}")


def trial_params(base: ft.ForceTrackingParams, d: Draw) -> ft.ForceTrackingParams:
    """The trial's task: ``base`` (prepared by ``with_models``) with the drawn values (see
    the module docstring); the surface placed so that the tip starts Fd(0)/k inside it."""
    p = base
    q0 = p.q0
    if d.q1_deg is not None or d.q2_deg is not None:
        q0_deg = jnp.degrees(jnp.asarray(q0, float))
        q1 = q0_deg[0] if d.q1_deg is None else d.q1_deg
        q2 = q0_deg[1] if d.q2_deg is None else d.q2_deg
        q0 = jnp.radians(jnp.stack([q1, q2]))
    if d.desired_force is not None:
        p = p._replace(force_profile=d.desired_force)
    if d.desired_speed is not None:
        p = p._replace(speed_profile=d.desired_speed)
    if p.force_profile is not None:
        p = p._replace(desired_force=profile.start_value(p.force_profile))
    if p.speed_profile is not None:
        p = p._replace(desired_speed=profile.start_value(p.speed_profile))
    plant = p.plant
    stiffness = plant.surface.stiffness if d.stiffness is None else d.stiffness
    placement = (d.surface, d.radius, d.stiffness, d.desired_force, d.q1_deg, d.q2_deg)
    if any(x is not None for x in placement):
        plant = plant.replace(surface=_placed(p, d, q0, p.desired_force, stiffness))
    if plant.contact is not None:
        contact = plant.contact
        for name, value in (
            ("mass", d.surface_mass),
            ("damping", d.surface_damping),
            ("friction", d.friction),
        ):
            if value is not None:
                contact = dataclasses.replace(contact, **{name: value})
        plant = plant.replace(contact=contact)
    if d.sensor_noise is not None:
        plant = plant.replace(sensor=dataclasses.replace(plant.sensor, noise=d.sensor_noise))
    if d.torque_noise is not None:
        actuator = dataclasses.replace(plant.actuator, torque_noise=d.torque_noise)
        plant = plant.replace(actuator=actuator)
    return p._replace(plant=plant, q0=q0)


def centre(spec: Range | Choices | SetPointDraw, side: str = "mid"):
    """A field's value at ``side``: ``low``, ``high`` or ``mid`` (the geometric mean of a
    log range; the first of choices). A set point: a constant at that level."""
    if isinstance(spec, Choices):
        values = list(spec.values)
        return {"low": values[0], "high": values[-1], "mid": values[0]}[side]
    if isinstance(spec, SetPointDraw):
        level = centre(Range(spec.low, spec.high), side)
        n = spec.segments
        times = jnp.linspace(0.0, spec.duration, n, endpoint=False)
        return Profile(times, jnp.full((n,), level, float), 0.0, 0.0, 0.0, 0.0)
    if side == "low":
        return spec.low
    if side == "high":
        return spec.high
    return math.sqrt(spec.low * spec.high) if spec.log else 0.5 * (spec.low + spec.high)


def _fixed(spec: Distribution, values: dict[str, Any]) -> Draw:
    out = {}
    for name in FIELDS:
        field = getattr(spec, name)
        if field is None:
            out[name] = None
            continue
        value = values[name]
        if isinstance(value, Profile):
            value = Profile(*(jnp.asarray(x, float) for x in value))
        else:
            value = jnp.asarray(value, jnp.int32 if name == "surface" else float)
        out[name] = value
    return Draw(**out)


def corners(spec: Distribution) -> list[tuple[str, Draw]]:
    """The distribution's corners, named: every field at its centre (``centre``); each
    drawn field at each end (each choice) with the others at their centres; all at their
    low ends; all at their high ends. Set points at a corner are constants."""
    drawn = [n for n in FIELDS if getattr(spec, n) is not None]
    mid = {n: centre(getattr(spec, n)) for n in drawn}
    out = [("centre", _fixed(spec, mid))]
    for name in drawn:
        field = getattr(spec, name)
        if isinstance(field, Choices):
            names = SURFACES if name == "surface" else None
            sides = [(f"{name}={names[int(v)] if names else f'{v:g}'}", v) for v in field.values]
        else:
            sides = [(f"{name}={side}", centre(field, side)) for side in ("low", "high")]
        for label, value in sides:
            out.append((label, _fixed(spec, {**mid, name: value})))
    for side in ("low", "high"):
        out.append(
            (f"all={side}", _fixed(spec, {n: centre(getattr(spec, n), side) for n in drawn}))
        )
    return out


def stack(draws: list[Draw]) -> Draw:
    """Draws of the same distribution as one batch (leading axis: the draw)."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *draws)
