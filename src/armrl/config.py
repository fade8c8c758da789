"""Typed, validated configuration (TOML files, ``--set key=value`` overrides).

Every model forbids unknown keys and non-finite numbers; a bad value raises ``ConfigError`` with
a one-line message naming the field (dotted path), the value and what is allowed.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from armrl.errors import ConfigError
from armrl.sim.dynamics import ArmParams


class FieldError(ValueError):
    """A model-level check's failure that names its own field (dotted, below the model)."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field}: {allowed}")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _check_times(times: list[float]) -> None:
    """Breakpoint times: from >= 0 s, strictly increasing (``ValueError`` naming the pair)."""
    if times[0] < 0:
        raise ValueError(f"times must start at >= 0 s, got {times[0]}")
    for a, b in itertools.pairwise(times):
        if not b > a:
            raise ValueError(f"times must be strictly increasing, got {a} then {b}")


class _Breakpoints(_Model):
    times: list[float] = Field(min_length=1, description="[s] breakpoints, increasing, from 0")
    values: list[float] = Field(min_length=1, description="the value from each breakpoint on")

    @model_validator(mode="after")
    def _check_breakpoints(self):
        if len(self.times) != len(self.values):
            raise ValueError(
                f"times and values differ in length ({len(self.times)} and {len(self.values)})"
            )
        _check_times(self.times)
        return self


class StepsProfile(_Breakpoints):
    """Held levels: ``values[i]`` from ``times[i]`` to the next breakpoint."""

    kind: Literal["steps"] = "steps"


class RampProfile(_Breakpoints):
    """Linear between breakpoints, held past the ends."""

    kind: Literal["ramp"] = "ramp"
    times: list[float] = Field(min_length=2, description="[s] breakpoints, increasing, from 0")
    values: list[float] = Field(min_length=2, description="the value at each breakpoint")


class SineProfile(_Model):
    """offset + amplitude sin(2 pi frequency t + phase)."""

    kind: Literal["sine"] = "sine"
    offset: float = Field(description="the mean value")
    amplitude: float = Field(ge=0, description="the sine's amplitude")
    frequency: float = Field(ge=0, le=500, description="[Hz] (at most half the 1 kHz rate)")
    phase: float = Field(0.0, description="[rad]")


class CsvProfile(_Breakpoints):
    """``t, value`` rows of a file (a header line is allowed), linearly interpolated. The file
    is read once, when the config loads; the run's saved config holds its rows."""

    kind: Literal["csv"] = "csv"
    file: str = Field(description="a csv of t [s], value rows (relative to the working folder)")
    times: list[float] = Field(min_length=2, description="[s] read from the file")
    values: list[float] = Field(min_length=2, description="read from the file")

    @model_validator(mode="before")
    @classmethod
    def _read_file(cls, data: Any) -> Any:
        if isinstance(data, dict) and "file" in data and "times" not in data:
            times, values = read_profile_csv(str(data["file"]))
            data = {**data, "times": times, "values": values}
        return data


ProfileConfig = Annotated[
    StepsProfile | RampProfile | SineProfile | CsvProfile, Field(discriminator="kind")
]
ProfileField = float | ProfileConfig  #: a set point: a number, or a profile over time


def read_profile_csv(file: str) -> tuple[list[float], list[float]]:
    """The ``t, value`` rows of ``file``: at least two, finite, times strictly increasing."""
    times, rows = read_csv_rows(file, min_rows=2, columns=1)
    return times, [r[0] for r in rows]


def read_csv_rows(
    file: str, min_rows: int, columns: int | None = None
) -> tuple[list[float], list[list[float]]]:
    """The ``t, v1[, v2 ...]`` rows of ``file`` (a header line is allowed): at least
    ``min_rows``, every value finite, times strictly increasing, the same number of columns."""
    import csv

    try:
        with open(file, newline="") as handle:
            rows = [r for r in csv.reader(handle) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise ValueError(f"cannot read {file!r}: {exc.strerror}") from None
    if rows and not _numeric(rows[0][0]):
        rows = rows[1:]  # a header line
    width = (columns or len(rows[0]) - 1) if rows else 1
    times, values = [], []
    for number, row in enumerate(rows, start=1):
        cells = [c for c in row if c.strip()]
        if len(cells) != width + 1 or not all(_numeric(c) for c in cells):
            raise ValueError(
                f"{file!r} row {number}: expected {width + 1} numbers (t and {width} values), "
                f"got {row}"
            )
        numbers = [float(c) for c in cells]
        if not all(math.isfinite(x) for x in numbers):
            raise ValueError(f"{file!r} row {number}: non-finite value in {row}")
        if times and not numbers[0] > times[-1]:
            raise ValueError(
                f"{file!r} row {number}: times must be strictly increasing, got {times[-1]} "
                f"then {numbers[0]}"
            )
        times.append(numbers[0])
        values.append(numbers[1:])
    if len(times) < min_rows:
        raise ValueError(f"{file!r} has {len(times)} data rows; at least {min_rows} are needed")
    return times, values


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def profile_range(spec: float | BaseModel) -> tuple[float, float]:
    """The lowest and highest value a set point takes."""
    if isinstance(spec, (int, float)):
        return float(spec), float(spec)
    if isinstance(spec, SineProfile):
        return spec.offset - spec.amplitude, spec.offset + spec.amplitude
    return min(spec.values), max(spec.values)


def set_point(spec: float | BaseModel):
    """What a task takes for a set point: a number stays a number (the constant task, compiled
    without a profile lookup); a profile config becomes its ``Profile``."""
    return float(spec) if isinstance(spec, (int, float)) else profile_of(spec)


def profile_of(spec: float | BaseModel):
    """The ``armrl.tasks.profile.Profile`` of a set point."""
    from armrl.tasks import profile

    if isinstance(spec, (int, float)):
        return profile.constant(spec)
    if isinstance(spec, SineProfile):
        return profile.sine(spec.offset, spec.amplitude, spec.frequency, spec.phase)
    if isinstance(spec, StepsProfile):
        return profile.steps(spec.times, spec.values)
    return profile.ramp(spec.times, spec.values)


#: [N] largest float32 number: a set point above it becomes inf in the simulator
_FLOAT32_MAX = 3.4028234663852886e38


def _positive_force(value: float | BaseModel) -> float | BaseModel:
    low, high = profile_range(value)
    if not low > 0:
        raise ValueError(f"the desired force must stay > 0 N; its lowest value is {low}")
    if not high <= _FLOAT32_MAX:
        raise ValueError(
            f"the desired force must stay <= {_FLOAT32_MAX:.7g} N; its highest is {high}"
        )
    return value


class ArmConfig(_Model):
    """The arm (paper Sec. 4 values)."""

    l1: float = Field(0.4, gt=0, description="[m] length of link 1")
    l2: float = Field(0.3, gt=0, description="[m] length of link 2")
    m1: float = Field(15.0, gt=0, description="[kg] point mass at the elbow")
    m2: float = Field(3.0, gt=0, description="[kg] point mass at the tip")
    m_load: float = Field(0.0, ge=0, description="[kg] payload at the tip")
    b1: float = Field(0.0, ge=0, description="[N·m·s/rad] viscous friction, joint 1")
    b2: float = Field(0.0, ge=0, description="[N·m·s/rad] viscous friction, joint 2")
    tau_max1: float | None = Field(None, gt=0, description="[N·m] motor 1 limit; none: unlimited")
    tau_max2: float | None = Field(None, gt=0, description="[N·m] motor 2 limit; none: unlimited")

    def params(self) -> ArmParams:
        values = self.model_dump()
        for name in ("tau_max1", "tau_max2"):
            values[name] = math.inf if values[name] is None else values[name]
        return ArmParams(**values)


class PlantConfig(_Model):
    dt: float = Field(1e-3, gt=0, le=0.02, description="[s] control period T (stable up to 20 ms)")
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
    radius: float = Field(0.08, gt=0, le=0.3, description="[m] radius of the bore or disc")
    stiffness: float = Field(100.0, gt=0, description="[N/m] surface stiffness k")
    direction: Literal["ccw", "cw"] = Field(
        "ccw", description="travel: counter-clockwise (line: toward -y) or the reverse"
    )
    desired_force: ProfileField = Field(1.0, description="[N] Fd: a number or a profile")
    desired_speed: ProfileField = Field(5.0, description="[cm/s] Vd: a number or a profile")
    duration: float = Field(10.0, gt=0, le=600, description="[s] length of a run (a trial)")
    q0_deg: tuple[float, float] = Field((45.0, -45.0), description="[deg] start angles")
    contact_loss_grace: float | None = Field(
        0.1, ge=0, description="[s] fail after F < 0.1 N this long; none: off"
    )
    failure_cost: float = Field(
        1.0, gt=0, le=1, description="[-] eq. 17's r at which a run fails (paper: 1)"
    )
    arm: ArmConfig = Field(ArmConfig(), description="the arm (default: the paper's)")

    _desired_force_positive = field_validator("desired_force")(_positive_force)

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
            arm=self.arm.params(), dt=dt, integrator=integrator, substeps=substeps, trig=trig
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

    stiffness: list[Positive] = Field(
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

    desired_force: float = Field(1.0, gt=0, description="[N] Fd")
    desired_speed: float = Field(5.0, description="[cm/s] Vd")
    contact_loss_grace: float | None = Field(
        None, ge=0, description="[s] fail after F < 0.1 N this long; none: off (paper mode)"
    )


class SimulateConfig(_Model):
    """The demo job: the arm pressing on a surface under the conventional force controller."""

    family: Literal["simulate"] = Field("simulate", description="which job this config runs")

    task: ForceTask = Field(ForceTask(), description="the task (its duration: simulated time)")
    plant: PlantConfig = PlantConfig()
    controller: ForceControlConfig = ForceControlConfig()


class CompensatorConfig(_Model):
    """The Fig. 8 learning compensator: an SRV unit (paper-mode constants of Sec. 3)."""

    scale: tuple[float, ...] | None = Field(
        None, description="[N·m] output bound per joint; none: the experiment's default"
    )
    hidden: int = Field(10, ge=1, le=1024, description="[-] hidden units (paper: 10)")
    alpha: float = Field(0.01, ge=0, description="[-] actor learning rate, eq. 3")
    beta: float = Field(0.01, ge=0, description="[-] critic learning rate, eq. 8")
    momentum: float = Field(0.5, ge=0, lt=1, description="[-] critic momentum, eq. 8")
    sigma_scale: float = Field(0.15, ge=0, description="[-] eq. 12: sigma = scale * r_hat")
    init_range: float = Field(0.5, gt=0, description="[-] initial weights uniform in ±range")
    critic_scale_deg: float = Field(1.5, gt=0, description="[deg] eq. 20 divisor")


class OneLinkConfig(_Model):
    """Paper Sec. 5.1 (defaults: docs/paper-readings.md, "Section 5 plant"): link 2 alone, PID
    eq. 22, a tip load."""

    family: Literal["paper-one-link"] = Field(
        "paper-one-link", description="which job this config runs"
    )

    seeds: int = Field(10, ge=1, le=10_000, description="[-] seeds 0..N-1")
    iterations: int = Field(100, ge=1, le=1_000_000, description="[-] learning iterations")
    load: float = Field(3.0, ge=0, description="[kg] tip load (the disturbance)")
    friction: float = Field(2.0, ge=0, description="[N·m·s/rad] viscous friction")
    tau_max: float = Field(15.0, gt=0, description="[N·m] motor 2 torque limit")
    ka: float = Field(1.0, gt=0, description="[N·m/U] torque per controller unit")
    kp: float = Field(3.0, ge=0, description="[U/deg] Kp")
    ki: float = Field(0.005, ge=0, description="[U/deg] Ki' = Ki T")
    kd: float = Field(1.5, ge=0, description="[U/deg] Kd' = Kd / T")
    duration: float = Field(2.5, gt=0, le=60, description="[s] one iteration")
    dt: float = Field(1e-3, gt=0, le=0.02, description="[s] sampling period T")
    compensator: CompensatorConfig = CompensatorConfig()


class TwoLinkConfig(_Model):
    """Paper Sec. 5.2 (defaults: docs/paper-readings.md, "Section 5 plant"): both links, PD
    eq. 25, noise torques."""

    family: Literal["paper-two-link"] = Field(
        "paper-two-link", description="which job this config runs"
    )

    seeds: int = Field(10, ge=1, le=10_000, description="[-] seeds 0..N-1")
    iterations: int = Field(180, ge=1, le=1_000_000, description="[-] learning iterations")
    noise_torque: tuple[float, float] = Field((20.0, 5.0), description="[N·m] per motor")
    noise_window_deg: tuple[float, float] = Field((0.0, 15.0), description="[deg] window")
    friction: float = Field(2.0, ge=0, description="[N·m·s/rad] viscous friction per joint")
    tau_max: tuple[float, float] = Field((150.0, 30.0), description="[N·m] torque limits")
    ka: tuple[float, float] = Field((10.0, 3.0), description="[N·m/U] torque per unit")
    kp: tuple[float, float] = Field((3.0, 1.0), description="[U/deg] Kp")
    kd: tuple[float, float] = Field((1.5, 0.5), description="[U/deg] Kd'")
    duration: float = Field(2.0, gt=0, le=60, description="[s] one iteration")
    dt: float = Field(1e-3, gt=0, le=0.02, description="[s] sampling period T")
    compensator: CompensatorConfig = CompensatorConfig()


class SRVLearnerConfig(_Model):
    """The SRV unit of Sec. 3 (paper-mode defaults, docs/paper-readings.md, "Section 3 learner")."""

    action_scale: tuple[float, float] = Field((6.0, 3.0), description="[N·m] eqs. 10-11 bounds")
    hidden: tuple[int, ...] = Field((12, 12), description="[-] hidden layer sizes (Fig. 3)")
    alpha: float = Field(0.01, ge=0, description="[-] actor learning rate, eq. 3")
    beta: float = Field(0.01, ge=0, description="[-] critic learning rate, eq. 8")
    momentum: float = Field(0.5, ge=0, lt=1, description="[-] critic momentum, eq. 8")
    sigma_scale: float = Field(0.15, ge=0, description="[-] eq. 12: sigma = scale * r_hat")
    init_range: float = Field(0.5, gt=0, description="[-] initial weights uniform in ±range")


class ForceTrackingConfig(_Model):
    """Paper Sec. 4: the SRV learner on force/velocity tracking (eq. 17)."""

    family: Literal["paper-force"] = Field("paper-force", description="which job this config runs")

    task: PaperForceTask = Field(PaperForceTask(), description="the task (duration: a trial)")
    seeds: int = Field(10, ge=1, le=10_000, description="[-] seeds 0..N-1")
    trials: int = Field(1000, ge=1, le=10_000_000, description="[-] trials per seed")
    dt: float = Field(1e-3, gt=0, le=0.02, description="[s] control period T")
    null_control: bool = Field(False, description="random-sign actor steps (control learner)")
    learner: SRVLearnerConfig = SRVLearnerConfig()


class TDLearnerConfig(_Model):
    """The TD actor-critic (``armrl.learn.td``; docs/paper-readings.md,
    "What made learning work")."""

    hidden: int = Field(16, ge=1, le=1024, description="[-] tanh units, actor and critic")
    torque_scale: list[Positive] = Field(
        [1.0, 0.5], min_length=1, description="[N·m] a_max per joint (mu = a_max tanh(...))"
    )
    gamma: float = Field(0.98, gt=0, lt=1, description="[-] discount per control block")
    lam: float = Field(0.9, ge=0, le=1, description="[-] trace decay lambda")
    alpha: float = Field(2e-3, ge=0, le=1, description="[-] actor step")
    beta: float = Field(0.01, ge=0, le=1, description="[-] critic step")
    td_clip: float = Field(5.0, gt=0, description="[-] bound on the TD error")
    noise: float = Field(1.0, ge=0, description="[-] exploration scale")
    noise_floor: float = Field(0.05, ge=0, description="[-] sigma / a_max at V = 0")
    noise_slope: float = Field(0.3, ge=0, description="[-] extra sigma / a_max per unit V")
    anneal_depth: float = Field(
        0.9, ge=0, le=1, description="[-] alpha and sigma scaled by 1 - depth * success average"
    )
    anneal_rate: float = Field(0.05, gt=0, le=1, description="[-] weight of the latest trial")
    anneal_on: Literal["success", "survival"] = Field(
        "success", description="what drives the annealing: a successful or a 10 s trial"
    )
    anneal_alpha: bool = Field(True, description="anneal the actor step too, not only sigma")
    weight_clip: float = Field(50.0, gt=0, description="[-] bound on every weight")

    def td_config(self, n_inputs: int, null_control: bool = False):
        from armrl.learn import td

        values = self.model_dump()
        scale = tuple(values.pop("torque_scale"))
        return td.TDConfig(
            n_inputs=n_inputs, action_scale=scale, null_control=null_control, **values
        )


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


class ForceConfig(_Model):
    """armrl mode, force tracking: the TD learner alone (``base = "none"``) or as the
    compensator of a conventional force controller (``"pi"``, ``"pid"``), contact loss on."""

    family: Literal["force"] = Field("force", description="which job this config runs")

    base: Literal["none", "pi", "pid"] = Field("none", description="conventional controller")
    task: TrainingForceTask = Field(
        TrainingForceTask(), description="the task trained on and judged (Fd: the judged one)"
    )
    unseen_stiffness: list[Positive] = Field(
        [50.0, 300.0, 1000.0], description="[N/m] judge the learned policy here, untrained"
    )
    train_desired_force: RandomStepsConfig | None = Field(
        None, description="draw each training trial's Fd as random steps (none: desired_force)"
    )
    set_point_lookahead: float = Field(
        0.0,
        ge=0,
        le=10,
        description="[s] > 0: the learner also sees Fd and Vd and their change over the next "
        "this many seconds (a step is anticipated)",
    )
    seeds: int = Field(10, ge=1, le=1000, description="[-] seeds 0..N-1")
    simulated_seconds: float = Field(
        12_000.0, gt=0, le=1e7, description="[s] learning budget per seed (trials reset inside)"
    )
    control_period: float = Field(0.02, ge=1e-3, le=0.2, description="[s] block length")
    max_trials: int = Field(4000, ge=1, le=1_000_000, description="[-] trials recorded per seed")
    force_rate_scale: float = Field(20.0, gt=0, description="[N/s] dF/dt feature scaling")
    force_rate_asinh: bool = Field(
        False, description="dF/dt feature as asinh(dF/dt / force_rate_scale) (false: linear)"
    )
    time_feature: float = Field(
        0.0,
        ge=0,
        description="[s] > 0: the learner also sees exp(-t / this), t the time in the trial",
    )
    tip_force_action: bool = Field(
        False,
        description="the learner's action is a tip force [N] along the surface normal and "
        "tangent, through J^T (false: joint torques [N·m])",
    )
    train_stiffness_range: list[Positive] | None = Field(
        None,
        min_length=2,
        max_length=2,
        description="[N/m] draw each training trial's k log-uniformly here (none: train at k)",
    )
    anneal_force_error: float = Field(
        0.1,
        gt=0,
        description="[N] a 10 s trial with mean |F - Fd| at most this counts as a success for "
        "the annealing (0.1: the success test)",
    )
    actor_substeps: int = Field(
        1,
        ge=1,
        le=200,
        description="[-] the actor's mean is recomputed this many times per control block, "
        "the block's exploration noise held (1: one action per block)",
    )
    noise_hold: int = Field(
        1,
        ge=1,
        le=1000,
        description="[-] consecutive control blocks that share one exploration draw "
        "(1: a fresh draw every block)",
    )
    null_control: bool = Field(True, description="also run the null control on the same seeds")
    chunk_blocks: int = Field(
        50_000,
        ge=1,
        le=10_000_000,
        description="[-] control blocks per compiled chunk: progress and a checkpoint between "
        "chunks (the numbers do not depend on it)",
    )
    learner: TDLearnerConfig = TDLearnerConfig()

    @field_validator("train_stiffness_range")
    @classmethod
    def _increasing(cls, value: list[float] | None) -> list[float] | None:
        if value is not None and not value[0] < value[1]:
            raise ValueError(f"must be [low, high] with low < high, got {value}")
        return value

    @model_validator(mode="after")
    def _contact_rule(self):
        if self.task.contact_loss_grace is None:
            raise FieldError(
                "task.contact_loss_grace", None, "the force learners train with contact loss on"
            )
        return self


#: Methods of `armrl tracking` (armrl.train.iterations); the default runs them all.
TrackingMethod = Literal[
    "pid_x2",
    "pid_x3",
    "ilc",
    "fel",
    "fel_ilc",
    "fel_model",
    "fel_model_ilc",
    "adaptive_ff",
    "td",
    "ct_exact",
    "ct_no_load",
    "pid_ff",
]


class MoveTrajectory(_Model):
    """Eqs. 18-19's move: the rate ramped up over a third of ``duration``, held, ramped down."""

    kind: Literal["move"] = "move"
    angle: list[float] = Field(min_length=1, max_length=2, description="[deg] per joint")
    duration: float = Field(gt=0, le=60, description="[s] of the move (then held)")


class MinJerkTrajectory(_Model):
    """Rest-to-rest minimum-jerk (quintic) segments through waypoints."""

    kind: Literal["min_jerk"] = "min_jerk"
    waypoints: list[list[float]] = Field(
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
        return self


class WavesTrajectory(_Model):
    """theta_j = offset_j + amplitude_j cos(2 pi frequency_j t + phase_j) (eq. 23's form)."""

    kind: Literal["waves"] = "waves"
    amplitudes: list[float] = Field(min_length=1, max_length=2, description="[deg] per joint")
    frequencies: list[Annotated[float, Field(ge=0, le=50)]] = Field(
        min_length=1, max_length=2, description="[Hz] per joint"
    )
    offsets: list[float] = Field(min_length=1, max_length=2, description="[deg] per joint")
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
    rows: list[list[float]] = Field(min_length=5, description="[deg] read from the file")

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


class TrackingCaseConfig(_Model):
    """A case the learned compensators are judged on, untrained: another trajectory and/or
    another load."""

    name: str = Field(min_length=1, max_length=80, description="the case's name in the results")
    trajectory: Literal["trained"] | Literal["paper"] | TrajectoryConfig = Field(
        "trained", description="trained: the training trajectory; paper; or a trajectory table"
    )
    load: float | None = Field(None, ge=0, le=50, description="[kg] tip load (none: trained)")


class TrackingConfig(_Model):
    """armrl mode, Sec. 5: compensators and peers on experiment 1 or 2."""

    family: Literal["tracking"] = Field("tracking", description="which job this config runs")

    experiment: Literal[1, 2] = Field(1, description="1: one link, PID, 3 kg; 2: two links, PD")
    iterations: int = Field(100, ge=1, le=100_000, description="[-] learning runs per method")
    seeds: int = Field(10, ge=1, le=1000, description="[-] seeds 0..N-1 (FEL and TD inits)")
    methods: list[TrackingMethod] = Field(
        list(get_args(TrackingMethod)),
        min_length=1,
        description="methods to run (the null control runs with td)",
    )
    ilc_kp: float = Field(0.3, ge=0, description="[U/deg] ILC gain on e(k + lead)")
    ilc_kd: float = Field(30.0, ge=0, description="[U/deg] ILC gain on the error's change")
    ilc_lead: int = Field(1, ge=0, le=100, description="[steps] ILC lead")
    ilc_q_filter: float = Field(0.9, ge=0, lt=1, description="[-] zero-phase low-pass pole")
    fel_lr: float = Field(1e-4, ge=0, le=1, description="[-] FEL learning rate")
    fel_model_lr: float = Field(
        3e-3, ge=0, le=1, description="[-] regressor FEL's normalised learning rate"
    )
    rls_forgetting: float = Field(
        0.999, gt=0, le=1, description="[-] adaptive feed-forward's RLS forgetting factor"
    )
    td_alpha: float = Field(1e-3, ge=0, le=1, description="[-] TD actor step")
    td_period: float = Field(0.01, ge=1e-3, le=0.2, description="[s] TD control block")
    td_torque_scale: list[Positive] | None = Field(
        None,
        min_length=1,
        max_length=2,
        description="[N·m] a_max per joint of the TD compensator (none: 3, or 6 and 3)",
    )
    stability_iterations: int = Field(
        0, ge=0, le=100_000, description="[-] extra TD run checking for non-finite weights"
    )
    trajectory: Literal["paper"] | TrajectoryConfig = Field(
        "paper", description="the trained trajectory: the experiment's own or a table"
    )
    duration: float | None = Field(
        None, gt=0, le=60, description="[s] of each run (none: 2.5 s in experiment 1, 2 s in 2)"
    )
    load: float | None = Field(
        None, ge=0, le=50, description="[kg] tip load (none: 3 kg in experiment 1, 0 in 2)"
    )
    friction: float = Field(2.0, ge=0, le=100, description="[N·m·s/rad] viscous friction")
    unseen: list[TrackingCaseConfig] | None = Field(
        None, description="the cases judged untrained (none: the experiment's standard ones)"
    )

    @model_validator(mode="after")
    def _joints_match(self):
        specs = [("trajectory", self.trajectory)]
        specs += [(f"unseen.{i}.trajectory", c.trajectory) for i, c in enumerate(self.unseen or [])]
        for field, spec in specs:
            n = None if spec == "trained" else trajectory_joints(spec)
            if n is not None and n != self.experiment:
                raise FieldError(
                    field,
                    spec.kind,
                    f"drives {n} joint(s); experiment {self.experiment} has {self.experiment}",
                )
        names = [c.name for c in self.unseen or []]
        if len(set(names)) != len(names):
            raise FieldError("unseen", names, "case names must differ")
        return self


PRESETS = Path(__file__).parent / "presets"  #: the named presets (configs/ links to them)


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESETS.glob("*.toml"))


def preset_path(name: str) -> Path:
    """The file of a named preset, e.g. ``force-td``; ``ConfigError`` if unknown."""
    path = PRESETS / f"{name}.toml"
    if not path.is_file():
        raise ConfigError("preset", name, f"allowed: {', '.join(preset_names())}")
    return path


def config_path(text: str | Path) -> Path:
    """``--config NAME|FILE``: an existing file, else a preset name (``force-td``), else an
    error naming both."""
    path = Path(text)
    if path.is_file():
        return path
    name = path.stem if path.suffix == ".toml" and path.parent.name == "configs" else str(text)
    if (PRESETS / f"{name}.toml").is_file():
        return preset_path(name)
    if "/" in str(text) or str(text).endswith(".toml"):
        raise ConfigError("--config", str(text), "file not found")
    raise ConfigError(
        "--config", str(text), f"no such preset (presets: {', '.join(preset_names())})"
    )


def family_model(family: str) -> type[_Model]:
    """The config model of a job family (the ``family`` field of every config)."""
    models = {m.model_fields["family"].default: m for m in FAMILIES}
    if family not in models:
        raise ConfigError("family", family, f"allowed: {', '.join(sorted(models))}")
    return models[family]


def load_any(path: str | Path | None, overrides: list[str] | None = None, default=None):
    """A config of whichever family its ``family`` field names (``default`` where it has none)."""
    data = read_toml(config_path(path)) if path is not None else {}
    data = apply_overrides(data, overrides or [])
    family = data.get("family", default)
    if family is None:
        raise ConfigError(
            "family",
            None,
            'the config names no family; add family = "..." ('
            + ", ".join(sorted(m.model_fields["family"].default for m in FAMILIES))
            + ")",
        )
    return load_dict(family_model(family), data)


def _format_error(err: ValidationError) -> ConfigError:
    errors = err.errors()

    def scalar_branch(part) -> bool:  # a union's number or literal alternative
        return str(part) in ("float", "int", "str") or str(part).startswith("literal[")

    # A table given for a "number or table" field: the table's error, not the number's.
    first = next(
        (
            e
            for e in errors
            if not (e["loc"] and scalar_branch(e["loc"][-1]) and isinstance(e["input"], dict))
        ),
        errors[0],
    )
    parts = [str(p) for p in first["loc"]]
    if parts and scalar_branch(parts[-1]):
        parts = parts[:-1]
    parts = [p for p in parts if not p.startswith("tagged-union[")]
    cause = first.get("ctx", {}).get("error")
    if isinstance(cause, FieldError):
        return ConfigError(".".join([*parts, cause.field]), cause.value, cause.allowed)
    field = ".".join(parts) or "config"
    message = first["msg"]
    return ConfigError(field, first.get("input"), message[:1].lower() + message[1:])


def _parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, quoted strings, arrays) or a bare word."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.sub=value`` overrides to a nested dict (a new dict; the input is untouched)."""
    import copy

    data = copy.deepcopy(data)
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", item, "expected key=value, e.g. arm.m_load=3")
        node = data
        parts = key.strip().split(".")
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(key, item, f"{part!r} is a value, not a section")
            node = child
        node[parts[-1]] = _parse_value(text.strip())
    return data


def read_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError("--config", str(path), "file not found") from None
    except OSError as exc:
        raise ConfigError("--config", str(path), f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", str(path), f"not valid TOML: {exc}") from None


def load(
    model: type[_Model], path: str | Path | None = None, overrides: list[str] | None = None
) -> _Model:
    """Build ``model`` from an optional TOML file or preset name plus overrides; raise
    ``ConfigError`` if bad."""
    data = read_toml(config_path(path)) if path is not None else {}
    return load_dict(model, apply_overrides(data, overrides or []))


def load_dict(model: type[_Model], data: object) -> _Model:
    """Validate already-parsed data; any failure becomes one ``ConfigError``."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise _format_error(err) from None


def to_toml(config: BaseModel) -> str:
    """Serialise a config as TOML (for the resolved config saved in every run directory)."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []

    def scalar(value: Any) -> str:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, str):
            return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(value, (list, tuple)):
            return "[" + ", ".join(scalar(v) for v in value) + "]"
        if isinstance(value, dict):
            items = (f"{k} = {scalar(v)}" for k, v in value.items() if v is not None)
            return "{" + ", ".join(items) + "}"
        return repr(value)

    for key, value in config.model_dump().items():
        if isinstance(value, dict):
            tables.append((key, value))
        elif value is not None:
            lines.append(f"{key} = {scalar(value)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        lines.extend(f"{k} = {scalar(v)}" for k, v in table.items() if v is not None)
    return "\n".join(lines).lstrip("\n") + "\n"


#: Every job's config model, told apart by its ``family`` field.
FAMILIES = (
    SimulateConfig,
    ForceTrackingConfig,
    OneLinkConfig,
    TwoLinkConfig,
    ForceConfig,
    TrackingConfig,
)
