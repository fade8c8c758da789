"""The tables a job is built from: the arm, the plant, the force controller's gains, the
force task, and the trajectory tables of the tracking jobs."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, field_validator, model_validator

from armrl.config.base import _FLOAT32_MAX, _check_times, _Model
from armrl.config.profiles import ProfileField, profile_range, read_csv_rows, set_point
from armrl.sim.dynamics import ArmParams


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
    inside it (SPEC.md placement)."""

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
