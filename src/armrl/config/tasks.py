"""The tables a job is built from: the arm, the plant, the force controller's gains, the
force task, and the trajectory tables of the tracking jobs."""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, field_validator, model_serializer, model_validator

from armrl.config.base import FieldError, _check_times, _Model
from armrl.config.profiles import ProfileField, profile_range, read_csv_rows, set_point
from armrl.sim.dynamics import ArmParams

#: [N] largest desired force: far past what the arm's motors press, far inside float32
MAX_FORCE = 1e4
#: [cm/s] fastest desired speed along the surface (10 m/s)
MAX_SPEED = 1000.0
#: [N/m] stiffest surface: semi-implicit Euler at dt = 1 ms integrates a contact spring on a
#: tip of mass m while k < 4 m / dt^2, 1e6 N/m for 0.25 kg
MAX_STIFFNESS = 1e6

#: [deg] a joint angle: within ten turns either way
Angle = Annotated[float, Field(ge=-3600, le=3600)]
#: [N/m] a surface stiffness: 1 to MAX_STIFFNESS
Stiffness = Annotated[float, Field(ge=1, le=MAX_STIFFNESS)]
#: [N·m] a torque bound: positive, at most 1e6
Torque = Annotated[float, Field(gt=0, le=1e6)]

# The learner-input and action options every force learner's config has (``ForceConfig``'s and
# the compiled learners', ``armrl.config.rl``), each defined here once.
#: [s] > 0: the learner also sees exp(-t / this), t the time in the trial
TimeFeature = Annotated[
    float,
    Field(
        ge=0, description="[s] > 0: the learner also sees exp(-t / this), t the time in the trial"
    ),
]
#: the action a tip force [N] along n and t through J^T, in place of joint torques
TipForceAction = Annotated[
    bool,
    Field(
        description="the learner's action is a tip force [N] along the surface normal and "
        "tangent, through J^T (false: joint torques [N·m])"
    ),
]
#: the input ∫(Vd - V) dt over the trial (``armrl.tasks.force_features``)
SpeedIntegral = Annotated[
    bool,
    Field(
        description="the learner also sees ∫(Vd - V) dt over the trial [cm] (/ 2, clipped to "
        "±5), the integral a PI speed loop acts on"
    ),
]
#: the inputs in the contact frame (``armrl.tasks.force_features``)
ContactFrame = Annotated[
    bool,
    Field(
        description="the learner's inputs in the contact frame (eF, eV, v.n, ∫eF, dF/dt; no "
        "joint angles or rates: the same inputs on any arm; always so on an arm from a file)"
    ),
]


def _positive_force(value: float | BaseModel) -> float | BaseModel:
    low, high = profile_range(value)
    if not low > 0:
        raise ValueError(f"the desired force must stay > 0 N; its lowest value is {low}")
    if not high <= MAX_FORCE:
        raise ValueError(f"the desired force must stay <= {MAX_FORCE:.7g} N; its highest is {high}")
    return value


def _bounded_speed(value: float | BaseModel) -> float | BaseModel:
    low, high = profile_range(value)
    if not max(-low, high) <= MAX_SPEED:
        raise ValueError(
            f"the desired speed must stay within ±{MAX_SPEED:.7g} cm/s; its range is {low} "
            f"to {high}"
        )
    return value


class ArmConfig(_Model):
    """The arm (paper Sec. 4 values)."""

    l1: float = Field(0.4, ge=1e-3, le=10, description="[m] length of link 1 (1 mm to 10 m)")
    l2: float = Field(0.3, ge=1e-3, le=10, description="[m] length of link 2 (1 mm to 10 m)")
    m1: float = Field(15.0, ge=1e-3, le=1e4, description="[kg] point mass at the elbow (1 g-10 t)")
    m2: float = Field(3.0, ge=1e-3, le=1e4, description="[kg] point mass at the tip (1 g-10 t)")
    m_load: float = Field(0.0, ge=0, le=1e4, description="[kg] payload at the tip (at most 10 t)")
    b1: float = Field(0.0, ge=0, le=1e4, description="[N·m·s/rad] viscous friction, joint 1")
    b2: float = Field(0.0, ge=0, le=1e4, description="[N·m·s/rad] viscous friction, joint 2")
    tau_max1: float | None = Field(
        None, gt=0, le=1e6, description="[N·m] motor 1 limit (at most 1e6); none: unlimited"
    )
    tau_max2: float | None = Field(
        None, gt=0, le=1e6, description="[N·m] motor 2 limit (at most 1e6); none: unlimited"
    )

    #: an arm from a file (``armrl.sim.arms``): the paper's numbers above are then unused
    model: str | None = Field(
        None, description="an MJCF .xml or URDF .urdf file; none: the paper's"
    )
    tip: str | None = Field(None, description="the file's site or body that touches the surface")
    q0_deg: tuple[Angle, ...] | None = Field(
        None, description="[deg] the file arm's start posture, one angle a joint; none: its qpos0"
    )

    @model_validator(mode="after")
    def _file_arm(self):
        """``model`` and ``tip`` together; the file loads (``armrl.sim.arms.load``) with that
        tip; ``q0_deg`` only with a model, one angle per joint."""
        if self.model is None:
            for name in ("tip", "q0_deg"):
                if getattr(self, name) is not None:
                    raise FieldError(name, getattr(self, name), "needs arm.model (a file)")
            return self
        if self.tip is None:
            raise FieldError("tip", None, "an arm from a file needs its tip: a site or body name")
        arm = self.file_arm()
        if self.q0_deg is not None and len(self.q0_deg) != arm.dof:
            raise FieldError("q0_deg", list(self.q0_deg), f"needs {arm.dof} angles, one a joint")
        ranges = arm.joint_range if self.q0_deg is not None else ()
        for i, (angle, (low, high)) in enumerate(zip(self.q0_deg or (), ranges, strict=True)):
            if not low <= math.radians(angle) <= high:  # a trial would end at its first step
                raise FieldError(
                    "q0_deg",
                    list(self.q0_deg),
                    f"joint {i + 1} at {angle:g} deg is outside its range "
                    f"[{math.degrees(low):.6g}, {math.degrees(high):.6g}] deg in {self.model}",
                )
        return self

    @model_serializer(mode="wrap")
    def _omit_file_arm(self, handler):
        """A dump leaves out the file fields while they are unset (run files stay as they
        were)."""
        data = handler(self)
        for name in ("model", "tip", "q0_deg"):
            if getattr(self, name) is None:
                data.pop(name, None)
        return data

    def file_arm(self):
        """The ``armrl.sim.arms.Arm`` of ``model`` (a ``FieldError`` naming ``model`` or
        ``tip`` when it does not load)."""
        from armrl.errors import ConfigError
        from armrl.sim import arms

        try:
            return arms.load(self.model, tip=self.tip)
        except ConfigError as err:
            field = "tip" if str(err.field).endswith(": tip") else "model"
            raise FieldError(field, err.value, f"{err.field}: {err.allowed}") from None

    def params(self) -> ArmParams:
        """The paper's two-link arm (every job runs it; a file arm is refused here)."""
        if self.model is not None:
            from armrl.errors import ConfigError

            raise ConfigError(
                "task.arm.model",
                self.model,
                "this job runs the paper's two-link arm; an arm from a file trains in the "
                'force job (family = "force")',
            )
        values = self.model_dump(exclude={"model", "tip", "q0_deg"})
        for name in ("tau_max1", "tau_max2"):
            values[name] = math.inf if values[name] is None else values[name]
        return ArmParams(**values)


class PlantConfig(_Model):
    dt: float = Field(
        1e-3, ge=1e-4, le=0.02, description="[s] control period T (0.1 ms; stable up to 20 ms)"
    )
    substeps: int = Field(1, ge=1, le=1000, description="[-] physics sub-steps per period")
    integrator: Literal["semi_implicit_euler", "rk4"] = "semi_implicit_euler"
    trig: Literal["xla", "polynomial"] = Field(
        "xla", description="sin/cos: XLA's, or polynomials that vectorise (armrl.sim.trig)"
    )


class ForceControlConfig(_Model):
    """Gains of the conventional force controller (``armrl.control.force``); its set points
    are the task's."""

    kp_force: float = Field(3.0, ge=0, description="[-]")
    ki_force: float = Field(20.0, ge=0, description="[1/s]")
    kd_normal: float = Field(80.0, ge=0, description="[N·s/m]")
    kp_speed: float = Field(300.0, ge=0, description="[N·s/m]")
    ki_speed: float = Field(1000.0, ge=0, description="[N/m]")


class ContactConfig(_Model):
    """``[task.contact]``: the surface as a mass-spring-damper along its normal, and friction
    along it (``armrl.sim.contact``). All zero: the massless, frictionless spring F = k d."""

    surface_mass: float = Field(
        0.0, ge=0, le=100, description="[kg] surface mass on its spring (0: massless; to 100 kg)"
    )
    surface_damping: float = Field(
        0.0, ge=0, le=1e5, description="[N·s/m] damping of the surface's spring (to 1e5)"
    )
    friction: float = Field(
        0.0, ge=0, le=2, description="[-] Coulomb friction coefficient mu along the surface (to 2)"
    )
    viscous_friction: float = Field(
        0.0, ge=0, le=1e4, description="[N·s/m] viscous friction along the surface (to 1e4)"
    )

    def model(self):
        """The ``armrl.sim.contact.ContactModel``, or None for today's massless spring."""
        from armrl.sim.contact import ContactModel

        if self == ContactConfig():
            return None
        return ContactModel(
            self.surface_mass,
            self.surface_damping,
            self.friction,
            self.viscous_friction,
            massive=self.surface_mass > 0,
        )


class SensorConfig(_Model):
    """``[task.sensor]``: the force sensor's reading model (``armrl.sim.sensing``): a first-order
    low-pass of the true force, plus bias and white noise, delayed. All zero: the true force."""

    noise: float = Field(0.0, ge=0, le=100, description="[N] standard deviation of white noise")
    bias: float = Field(0.0, ge=-100, le=100, description="[N] constant offset (within ±100)")
    lowpass_hz: float = Field(
        0.0, ge=0, le=1e6, description="[Hz] first-order low-pass cut-off (0: no filter)"
    )
    delay: float = Field(
        0.0, ge=0, le=1, description="[s] delay, round(delay / dt) samples (to 1 s)"
    )

    def model(self, dt: float):
        """The ``armrl.sim.sensing.SensorModel`` at period ``dt`` [s], or None (no model)."""
        from armrl.sim.sensing import SensorModel, delay_steps, lowpass_gain

        if self == SensorConfig():
            return None
        return SensorModel(
            self.noise,
            self.bias,
            lowpass_gain(self.lowpass_hz, dt),
            delay_steps=delay_steps(self.delay, dt),
        )


class ActuatorConfig(_Model):
    """``[task.actuator]``: the motors' delay and torque noise (``armrl.sim.sensing``). All zero:
    the commanded torque, applied at once."""

    delay: float = Field(
        0.0, ge=0, le=1, description="[s] delay, round(delay / dt) samples (to 1 s)"
    )
    torque_noise: float = Field(
        0.0, ge=0, le=1e3, description="[N·m] standard deviation of white torque noise per joint"
    )

    def model(self, dt: float):
        """The ``armrl.sim.sensing.ActuatorModel`` at period ``dt`` [s], or None (no model)."""
        from armrl.sim.sensing import ActuatorModel, delay_steps

        if self == ActuatorConfig():
            return None
        return ActuatorModel(self.torque_noise, delay_steps=delay_steps(self.delay, dt))


#: the ``[task.*]`` tables of the contact and sensing models (left out of a dump at defaults)
ROBOT_TABLES = ("contact", "sensor", "actuator")


Surface = Literal["circle", "bore", "line", "disc"]
Positive = Annotated[float, Field(gt=0)]


class ForceTask(_Model):
    """A force-tracking task: the ``[task]`` table of every force command (`armrl train` with
    a force preset, `armrl evaluate`, `armrl simulate`) and the keywords of the
    ``armrl/ForceTracking-v0`` envs. The surface is placed so that the tip starts Fd(0)/k
    inside it (docs/paper-readings.md, "Surface placement")."""

    surface: Surface = Field(
        "circle", description="circle/bore: inside of a bore; line: a wall; disc: outside of a post"
    )
    radius: float = Field(0.08, ge=1e-3, le=0.3, description="[m] radius of the bore or disc")
    stiffness: Stiffness = Field(
        100.0, description="[N/m] surface stiffness k (1 to 1e6: what 1 ms steps integrate)"
    )
    direction: Literal["ccw", "cw"] = Field(
        "ccw", description="travel: counter-clockwise (line: toward -y) or the reverse"
    )
    desired_force: ProfileField = Field(
        1.0, description="[N] Fd: a number or a profile (> 0, at most 1e4)"
    )
    desired_speed: ProfileField = Field(
        5.0, description="[cm/s] Vd: a number or a profile (within ±1000)"
    )
    duration: float = Field(
        10.0, ge=0.01, le=600, description="[s] length of a run (a trial; 10 ms to 600 s)"
    )
    q0_deg: tuple[Angle, Angle] = Field((45.0, -45.0), description="[deg] start angles")
    contact_loss_grace: float | None = Field(
        0.1, ge=0, le=600, description="[s] fail after F < 0.1 N this long; none: off"
    )
    failure_cost: float = Field(
        1.0, gt=0, le=1, description="[-] eq. 17's r at which a run fails (paper: 1)"
    )
    arm: ArmConfig = Field(ArmConfig(), description="the arm (default: the paper's)")
    contact: ContactConfig = Field(ContactConfig(), description="surface mass, damping, friction")
    sensor: SensorConfig = Field(SensorConfig(), description="the force sensor's reading model")
    actuator: ActuatorConfig = Field(ActuatorConfig(), description="the motors' delay and noise")

    _desired_force_positive = field_validator("desired_force")(_positive_force)
    _desired_speed_bounded = field_validator("desired_speed")(_bounded_speed)

    @model_serializer(mode="wrap")
    def _omit_default_tables(self, handler):
        """A dump leaves out the contact, sensor and actuator tables at their defaults (the
        files of a run without them stay as they were)."""
        data = handler(self)
        for name in ROBOT_TABLES:
            if getattr(self, name) == type(getattr(self, name))():
                data.pop(name, None)
        return data

    def file_arm_params(self, stiffness: float | None = None, dt: float = 1e-3):
        """The task's ``ForceTrackingParams`` on an arm from a file: its
        ``armrl.sim.arm_plant.ArmPlant`` (RK4 at ``dt`` [s]) and surface
        (``armrl.control.task_space_loop.from_task``), Fd [N] and Vd [cm/s] constants."""
        from armrl.control import task_space_loop
        from armrl.tasks import force_tracking as ft

        grace = self.contact_loss_grace
        plant, q0, _ = task_space_loop.from_task(self, stiffness, dt)
        return ft.ForceTrackingParams(
            plant=plant,
            q0=q0,
            desired_force=float(self.desired_force),
            desired_speed=float(self.desired_speed),
            contact_loss_grace=math.inf if grace is None else grace,
            failure_cost=self.failure_cost,
        )

    @property
    def direction_sign(self) -> float:
        return 1.0 if self.direction == "ccw" else -1.0

    def params(
        self,
        stiffness: float | None = None,
        dt: float = 1e-3,
        integrator: str = "semi_implicit_euler",
        substeps: int = 1,
        trig: str = "xla",
    ):
        """The task's ``armrl.tasks.force_tracking.ForceTrackingParams`` on a plant of period
        ``dt`` [s] (``stiffness`` [N/m] in place of the table's, where given)."""
        from armrl.sim.plants import TwoLinkPlant
        from armrl.tasks import force_tracking as ft

        plant = TwoLinkPlant(
            arm=self.arm.params(),
            dt=dt,
            integrator=integrator,
            substeps=substeps,
            trig=trig,
            contact=self.contact.model(),
            sensor=self.sensor.model(dt),
            actuator=self.actuator.model(dt),
        )
        grace = self.contact_loss_grace
        return ft.make_params(
            self.surface,
            self.stiffness if stiffness is None else stiffness,
            self.direction_sign,
            plant=plant,
            q0_deg=tuple(self.q0_deg),
            desired_force=set_point(self.desired_force),
            contact_loss_grace=math.inf if grace is None else grace,
            radius=self.radius,
            desired_speed=set_point(self.desired_speed),
            failure_cost=self.failure_cost,
        )


class TrainingForceTask(ForceTask):
    """The ``[task]`` of a force training config: ``stiffness`` may list several surfaces
    (each trains its own seeds and is judged on its own)."""

    stiffness: list[Stiffness] = Field(
        [100.0], min_length=1, description="[N/m] train (and judge) at each of these"
    )
    duration: float = Field(10.0, description="[s] length of a trial: 10 s (the engine's)")

    @field_validator("stiffness", mode="before")
    @classmethod
    def _listed(cls, value):
        return [value] if isinstance(value, (int, float)) else value

    @field_validator("duration")
    @classmethod
    def _trial_length(cls, value: float) -> float:
        if value != 10.0:
            raise ValueError(
                "training trials last 10 s; judge a policy on another length with "
                "`armrl evaluate RUN --set task.duration=...`"
            )
        return value


class PaperForceTask(ForceTask):
    """The ``[task]`` of paper mode (Sec. 4): constant set points, no contact-loss rule."""

    desired_force: float = Field(1.0, gt=0, le=MAX_FORCE, description="[N] Fd (at most 1e4)")
    desired_speed: float = Field(
        5.0, ge=-MAX_SPEED, le=MAX_SPEED, description="[cm/s] Vd (within ±1000)"
    )
    contact_loss_grace: float | None = Field(
        None, ge=0, le=600, description="[s] fail after F < 0.1 N this long; none: off (paper mode)"
    )


class MoveTrajectory(_Model):
    """Eqs. 18-19's move: the rate ramped up over a third of ``duration``, held, ramped down."""

    kind: Literal["move"] = "move"
    angle: list[Angle] = Field(min_length=1, max_length=2, description="[deg] per joint")
    duration: float = Field(ge=0.01, le=60, description="[s] of the move (then held; >= 10 ms)")


class MinJerkTrajectory(_Model):
    """Rest-to-rest minimum-jerk (quintic) segments through waypoints."""

    kind: Literal["min_jerk"] = "min_jerk"
    waypoints: list[list[Angle]] = Field(
        min_length=2, description="[deg] one row per waypoint, one value per joint"
    )
    times: list[float] = Field(min_length=2, description="[s] of each waypoint, increasing")

    @model_validator(mode="after")
    def _check(self):
        if len(self.times) != len(self.waypoints):
            raise ValueError(
                f"{len(self.waypoints)} waypoints but {len(self.times)} times: one time each"
            )
        if len({len(row) for row in self.waypoints}) != 1:
            raise ValueError("every waypoint needs the same number of joint angles")
        _check_times(self.times)
        gap = min(b - a for a, b in itertools.pairwise(self.times))
        if gap < 0.01:
            raise ValueError(f"waypoints must be at least 10 ms apart, got {gap} s")
        return self


class WavesTrajectory(_Model):
    """theta_j = offset_j + amplitude_j cos(2 pi frequency_j t + phase_j) (eq. 23's form)."""

    kind: Literal["waves"] = "waves"
    amplitudes: list[Angle] = Field(min_length=1, max_length=2, description="[deg] per joint")
    frequencies: list[Annotated[float, Field(ge=0, le=50)]] = Field(
        min_length=1, max_length=2, description="[Hz] per joint"
    )
    offsets: list[Angle] = Field(min_length=1, max_length=2, description="[deg] per joint")
    phases: list[float] | None = Field(None, description="[rad] per joint (none: zeros)")

    @model_validator(mode="after")
    def _check(self):
        sizes = {len(self.amplitudes), len(self.frequencies), len(self.offsets)}
        if self.phases is not None:
            sizes.add(len(self.phases))
        if len(sizes) != 1:
            raise ValueError("amplitudes, frequencies, offsets and phases need one value per joint")
        return self


class CsvTrajectory(_Model):
    """``t, theta_1[, theta_2]`` rows [s, deg] through a smoothing spline; the file is read when
    the config loads and the run's saved config holds its rows."""

    kind: Literal["csv"] = "csv"
    file: str = Field(description="a csv of t [s], angle [deg] per joint (a header is allowed)")
    smoothing: float | None = Field(
        None,
        gt=0,
        description="[-] the spline's penalty lambda (none: generalised cross-validation per "
        "joint, which fits the angles but can leave noise in the acceleration)",
    )
    times: list[float] = Field(min_length=5, description="[s] read from the file")
    rows: list[list[Angle]] = Field(min_length=5, description="[deg] read from the file")

    @model_validator(mode="before")
    @classmethod
    def _read_file(cls, data: Any) -> Any:
        if isinstance(data, dict) and "file" in data and "times" not in data:
            times, rows = read_csv_rows(str(data["file"]), min_rows=5)
            data = {**data, "times": times, "rows": rows}
        return data


TrajectoryConfig = Annotated[
    MoveTrajectory | MinJerkTrajectory | WavesTrajectory | CsvTrajectory,
    Field(discriminator="kind"),
]


def trajectory_joints(spec) -> int | None:
    """How many joints a trajectory drives (None: the experiment's own)."""
    if spec == "paper":
        return None
    if isinstance(spec, MoveTrajectory):
        return len(spec.angle)
    if isinstance(spec, MinJerkTrajectory):
        return len(spec.waypoints[0])
    if isinstance(spec, WavesTrajectory):
        return len(spec.amplitudes)
    return len(spec.rows[0])


class RandomStepsConfig(_Model):
    """Per training trial, a stepped Fd: ``segments`` levels uniform in [low, high], switching
    at times uniform in [min_hold, 10 s - min_hold] (``armrl.tasks.profile.random_steps``)."""

    low: float = Field(gt=0, description="[N] lowest level")
    high: float = Field(gt=0, description="[N] highest level")
    segments: int = Field(3, ge=1, le=50, description="[-] levels per trial")
    min_hold: float = Field(1.0, ge=0, lt=5, description="[s] no switch closer to either end")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.low < self.high:
            raise ValueError(f"low must be < high, got low {self.low} and high {self.high}")
        return self


def increasing_range(value: list[float] | None) -> list[float] | None:
    """A [low, high] range (or none), ``ValueError`` unless low < high."""
    if value is not None and not value[0] < value[1]:
        raise ValueError(f"must be [low, high] with low < high, got {value}")
    return value


def require_contact_loss(task) -> None:
    """The force learners train with the contact-loss rule on (``FieldError`` naming it)."""
    if task.contact_loss_grace is None:
        raise FieldError(
            "task.contact_loss_grace", None, "the force learners train with contact loss on"
        )


class ForceTrainingRules(_Model):
    """The rules every force learner's config shares (each declares ``task`` and
    ``train_stiffness_range``): the stiffness range increasing, contact loss on."""

    @field_validator("train_stiffness_range", check_fields=False)
    @classmethod
    def _increasing(cls, value: list[float] | None) -> list[float] | None:
        return increasing_range(value)

    @model_validator(mode="after")
    def _contact_rule(self):
        require_contact_loss(self.task)
        return self
