"""``[train_distribution]``: the task fields a force learner draws per training trial (and an
evaluation suite per task), each a range or a list (``armrl.tasks.distribution``)::

    [train_distribution]
    surface = {choices = ["circle", "line", "disc"]}
    radius = {low = 0.05, high = 0.12}                      # [m]
    stiffness = {low = 30.0, high = 3000.0, log = true}     # [N/m], log-uniform
    desired_force = {low = 0.5, high = 2.0, kinds = ["constant", "steps", "ramp", "sine"]}
    desired_speed = {low = 2.0, high = 8.0}                 # [cm/s], a constant per trial
    contact = {surface_mass = {low = 0.02, high = 1.0}, friction = {choices = [0.0, 0.3]}}
    sensor = {noise = {low = 0.0, high = 0.05}}
    q0_deg = [{low = 40.0, high = 50.0}, {choices = [-45.0]}]

A field left out keeps the ``[task]`` value. Not drawn per trial (refused, exit 2): the sensor's
and the actuator's delays, whose delay lines have a fixed length in the compiled program (set
them in ``[task.sensor]`` / ``[task.actuator]``); a surface mass below ``MIN_DRAWN_MASS``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from armrl.config.base import FieldError, _Model
from armrl.config.tasks import MAX_FORCE, MAX_SPEED, MAX_STIFFNESS, Surface

#: [kg] the lightest surface a trial draws: a drawn mass gives the surface its own state,
#: m d²s/dt² = -k s - c ds/dt when free, which semi-implicit Euler at 1 ms integrates
#: stably up to k = 3000 N/m and c = 20 N·s/m from this mass on (sqrt(k / m) dt = 0.39,
#: c dt / m = 1, both < 2)
MIN_DRAWN_MASS = 0.02

#: per drawn number: its lowest and highest allowed value and unit
BOUNDS = {
    "radius": (1e-3, 0.3, "m"),
    "stiffness": (1.0, MAX_STIFFNESS, "N/m"),
    "contact.surface_mass": (MIN_DRAWN_MASS, 100.0, "kg"),
    "contact.surface_damping": (0.0, 1e5, "N·s/m"),
    "contact.friction": (0.0, 2.0, "-"),
    "sensor.noise": (0.0, 100.0, "N"),
    "actuator.torque_noise": (0.0, 1e3, "N·m"),
    "q0_deg.0": (-3600.0, 3600.0, "deg"),
    "q0_deg.1": (-3600.0, 3600.0, "deg"),
    "desired_force": (0.0, MAX_FORCE, "N"),
    "desired_speed": (-MAX_SPEED, MAX_SPEED, "cm/s"),
}


class NumberDraw(_Model):
    """A drawn number: ``{low, high}`` (uniform; ``log = true``: log-uniform) or
    ``{choices = [...]}`` (each equally likely)."""

    low: float | None = Field(None, description="lowest value (with high)")
    high: float | None = Field(None, description="highest value (with low)")
    log: bool = Field(False, description="log-uniform in [low, high] (low > 0)")
    choices: list[float] | None = Field(None, min_length=1, description="the values to pick from")

    @model_validator(mode="after")
    def _one_form(self):
        ranged = self.low is not None or self.high is not None
        if ranged == (self.choices is not None):
            raise FieldError("choices", self.choices, "give either low and high, or choices")
        if ranged:
            if self.low is None or self.high is None:
                raise FieldError("low", self.low, "a range needs both low and high")
            if not self.low <= self.high:
                raise FieldError("high", self.high, f"must be >= low ({self.low})")
            if self.log and not self.low > 0:
                raise FieldError("low", self.low, "a log-uniform range needs low > 0")
        elif self.log:
            raise FieldError("log", True, "applies to a range, not to choices")
        return self

    def extremes(self) -> tuple[float, float]:
        values = [self.low, self.high] if self.choices is None else self.choices
        return min(values), max(values)

    def spec(self):
        from armrl.tasks import distribution as dist

        if self.choices is not None:
            return dist.Choices(tuple(self.choices))
        return dist.Range(self.low, self.high, self.log)


class SurfaceDraw(_Model):
    """The surface kind of a trial: one of ``choices``, each equally likely."""

    choices: list[Surface] = Field(min_length=1, description="circle/bore, line, disc")


ProfileKind = Literal["constant", "steps", "ramp", "sine"]


class SetPointDraw(_Model):
    """A drawn set point: a profile of one of ``kinds``, every level in [low, high]
    (``armrl.tasks.distribution.draw_set_point``)."""

    low: float = Field(description="lowest level")
    high: float = Field(description="highest level")
    kinds: list[ProfileKind] = Field(
        ["constant"], min_length=1, description="constant, steps, ramp, sine (equally likely)"
    )
    segments: int = Field(3, ge=1, le=50, description="[-] levels of a steps or ramp profile")
    min_hold: float = Field(1.0, ge=0, lt=5, description="[s] no switch closer to either end")
    max_frequency: float = Field(1.0, ge=0, le=50, description="[Hz] highest sine frequency")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.low <= self.high:
            raise FieldError("high", self.high, f"must be >= low ({self.low})")
        return self

    def extremes(self) -> tuple[float, float]:
        return self.low, self.high

    def spec(self):
        from armrl.tasks import distribution as dist

        return dist.SetPointDraw(
            self.low,
            self.high,
            tuple(self.kinds),
            self.segments,
            self.min_hold,
            self.max_frequency,
        )


class ContactDraw(_Model):
    surface_mass: NumberDraw | None = Field(None, description="[kg] (from 0.02 kg)")
    surface_damping: NumberDraw | None = Field(None, description="[N·s/m]")
    friction: NumberDraw | None = Field(None, description="[-] Coulomb mu")


_NO_DELAY = (
    "cannot be drawn per trial: the delay line's length is fixed in the compiled program; "
    "set it in [task.{table}]"
)


class SensorDraw(_Model):
    noise: NumberDraw | None = Field(None, description="[N] standard deviation")
    delay: NumberDraw | None = Field(None, description="refused: see the module docstring")

    @model_validator(mode="after")
    def _no_delay(self):
        if self.delay is not None:
            raise FieldError(
                "delay", self.delay.model_dump(exclude_none=True), _NO_DELAY.format(table="sensor")
            )
        return self


class ActuatorDraw(_Model):
    torque_noise: NumberDraw | None = Field(None, description="[N·m] standard deviation")
    delay: NumberDraw | None = Field(None, description="refused: see the module docstring")

    @model_validator(mode="after")
    def _no_delay(self):
        if self.delay is not None:
            raise FieldError(
                "delay",
                self.delay.model_dump(exclude_none=True),
                _NO_DELAY.format(table="actuator"),
            )
        return self


class DistributionConfig(_Model):
    """What each trial draws; a field left out keeps the ``[task]`` value."""

    surface: SurfaceDraw | None = Field(None, description="the surface kind")
    radius: NumberDraw | None = Field(None, description="[m] of a bore or disc")
    stiffness: NumberDraw | None = Field(None, description="[N/m] k")
    desired_force: SetPointDraw | None = Field(None, description="[N] Fd")
    desired_speed: SetPointDraw | None = Field(None, description="[cm/s] Vd")
    contact: ContactDraw = Field(ContactDraw(), description="surface mass, damping, friction")
    sensor: SensorDraw = Field(SensorDraw(), description="the force sensor's noise")
    actuator: ActuatorDraw = Field(ActuatorDraw(), description="the motors' torque noise")
    q0_deg: tuple[NumberDraw, NumberDraw] | None = Field(None, description="[deg] start angles")

    def drawn(self) -> dict[str, NumberDraw | SetPointDraw]:
        """The drawn number fields by dotted name (``BOUNDS``' keys)."""
        out = {}
        for name in ("radius", "stiffness", "desired_force", "desired_speed"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        for table in ("contact", "sensor", "actuator"):
            for name, value in getattr(self, table):
                if value is not None:
                    out[f"{table}.{name}"] = value
        if self.q0_deg is not None:
            out["q0_deg.0"], out["q0_deg.1"] = self.q0_deg
        return out

    @model_validator(mode="after")
    def _within_bounds(self):
        for name, value in self.drawn().items():
            lo, hi, unit = BOUNDS[name]
            low, high = value.extremes()
            strict = name == "desired_force"  # Fd > 0
            if (low <= lo if strict else low < lo) or high > hi:
                side, x = ("low", low) if (low <= lo if strict else low < lo) else ("high", high)
                if isinstance(value, NumberDraw) and value.choices is not None:
                    side = "choices"
                rule = f"> {lo:g}" if strict else f">= {lo:g}"
                raise FieldError(f"{name}.{side}", x, f"must be {rule} and <= {hi:g} [{unit}]")
        return self

    def spec(self):
        """The ``armrl.tasks.distribution.Distribution`` of this table."""
        from armrl.sim.surfaces import SWITCHED_KINDS
        from armrl.tasks import distribution as dist

        def of(value):
            return None if value is None else value.spec()

        surface = None
        if self.surface is not None:
            surface = dist.Choices(tuple(SWITCHED_KINDS[k] for k in self.surface.choices))
        q0 = (None, None) if self.q0_deg is None else tuple(v.spec() for v in self.q0_deg)
        return dist.Distribution(
            surface=surface,
            radius=of(self.radius),
            stiffness=of(self.stiffness),
            desired_force=of(self.desired_force),
            desired_speed=of(self.desired_speed),
            surface_mass=of(self.contact.surface_mass),
            surface_damping=of(self.contact.surface_damping),
            friction=of(self.contact.friction),
            sensor_noise=of(self.sensor.noise),
            torque_noise=of(self.actuator.torque_noise),
            q1_deg=q0[0],
            q2_deg=q0[1],
        )


#: the first seed a suite may use: training seeds are 0..999 (``ForceConfig.seeds`` <= 1000)
MIN_SUITE_SEED = 1000


class SuiteConfig(_Model):
    """A named evaluation suite (``armrl evaluate RUN --suite NAME``): ``tasks`` tasks drawn
    from ``distribution`` with keys of ``seed`` (one training never uses), plus the
    distribution's corners."""

    description: str = Field("", description="what the suite judges")
    distribution: DistributionConfig = Field(description="what each task draws")
    seed: int = Field(ge=MIN_SUITE_SEED, le=2**31 - 1, description="[-] the suite's key")
    tasks: int = Field(50, ge=1, le=100_000, description="[-] drawn tasks")
    corners: bool = Field(True, description="also judge the distribution's corners")


def check_one_draw(config) -> None:
    """A training config draws its trials' k and Fd once: from ``train_distribution`` or from
    ``train_stiffness_range`` / ``train_desired_force``, never both (FieldError naming the
    second)."""
    if getattr(config, "train_distribution", None) is None:
        return
    for name in ("train_stiffness_range", "train_desired_force"):
        if getattr(config, name, None) is not None:
            raise FieldError(
                name,
                getattr(config, name),
                "give it in [train_distribution] instead (stiffness, desired_force): "
                "one draw per trial",
            )
