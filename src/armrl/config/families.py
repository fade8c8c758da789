"""The config model of each job family (the ``family`` field tells them apart) and of the
learners they train."""

from __future__ import annotations

from typing import Annotated, Literal, get_args

from pydantic import Field, model_validator

from armrl.config.base import FieldError, _Model
from armrl.config.distribution import MIN_SUITE_SEED, DistributionConfig, check_one_draw
from armrl.config.rl import PPOForceConfig, SACForceConfig
from armrl.config.tasks import (
    ContactFrame,
    ForceControlConfig,
    ForceTask,
    ForceTrainingRules,
    PaperForceTask,
    PlantConfig,
    RandomStepsConfig,
    SpeedIntegral,
    Stiffness,
    TimeFeature,
    TipForceAction,
    Torque,
    TrainingForceTask,
    TrajectoryConfig,
    trajectory_joints,
)
from armrl.errors import ConfigError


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
    load: float = Field(3.0, ge=0, le=1e4, description="[kg] tip load (the disturbance)")
    friction: float = Field(2.0, ge=0, le=1e4, description="[N·m·s/rad] viscous friction")
    tau_max: float = Field(15.0, gt=0, le=1e6, description="[N·m] motor 2 torque limit")
    ka: float = Field(1.0, gt=0, description="[N·m/U] torque per controller unit")
    kp: float = Field(3.0, ge=0, description="[U/deg] Kp")
    ki: float = Field(0.005, ge=0, description="[U/deg] Ki' = Ki T")
    kd: float = Field(1.5, ge=0, description="[U/deg] Kd' = Kd / T")
    duration: float = Field(2.5, ge=0.01, le=60, description="[s] one iteration (>= 10 ms)")
    dt: float = Field(1e-3, ge=1e-4, le=0.02, description="[s] sampling period T")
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
    friction: float = Field(2.0, ge=0, le=1e4, description="[N·m·s/rad] viscous friction per joint")
    tau_max: tuple[Torque, Torque] = Field((150.0, 30.0), description="[N·m] torque limits")
    ka: tuple[float, float] = Field((10.0, 3.0), description="[N·m/U] torque per unit")
    kp: tuple[float, float] = Field((3.0, 1.0), description="[U/deg] Kp")
    kd: tuple[float, float] = Field((1.5, 0.5), description="[U/deg] Kd'")
    duration: float = Field(2.0, ge=0.01, le=60, description="[s] one iteration (>= 10 ms)")
    dt: float = Field(1e-3, ge=1e-4, le=0.02, description="[s] sampling period T")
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
    dt: float = Field(1e-3, ge=1e-4, le=0.02, description="[s] control period T")
    null_control: bool = Field(False, description="random-sign actor steps (control learner)")
    learner: SRVLearnerConfig = SRVLearnerConfig()


class TDLearnerConfig(_Model):
    """The TD actor-critic (``armrl.learn.td``; docs/paper-readings.md,
    "What made learning work")."""

    hidden: int = Field(16, ge=1, le=1024, description="[-] tanh units, actor and critic")
    torque_scale: list[Torque] = Field(
        [1.0, 0.5],
        min_length=2,
        max_length=2,
        description="[N·m] a_max per joint (mu = a_max tanh(...)); [N] along n, t for a tip "
        "force action; [-] bounds on the log gain factors for a gain action",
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


class ForceGainsConfig(_Model):
    """Gains of the conventional force controller (``armrl.control.force``) and its speed
    set point's soft start, in place of its design's; each one left out keeps the design's
    (``base = "pid"`` or ``"pi"``)."""

    kp_force: float | None = Field(None, ge=0, le=1e3, description="[-] on eF (design: 3)")
    ki_force: float | None = Field(
        None, ge=0, le=1e4, description="[1/s] on ∫eF dt (design: 20; pi: 0.5)"
    )
    kd_normal: float | None = Field(
        None, ge=0, le=1e5, description="[N·s/m] damping on v_n (design: 80; pi: 0)"
    )
    kp_speed: float | None = Field(None, ge=0, le=1e5, description="[N·s/m] on eV (design: 300)")
    ki_speed: float | None = Field(None, ge=0, le=1e6, description="[N/m] on ∫eV dt (design: 1000)")
    speed_ramp: float | None = Field(
        None, ge=0, le=10, description="[s] the speed set point's rise from 0 to Vd (design: 0)"
    )

    def values(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.model_dump().items() if v is not None}


class ForceConfig(ForceTrainingRules):
    """armrl mode, force tracking: the TD learner alone (``base = "none"``) or as the
    compensator of a conventional force controller (``"pi"``, ``"pid"``), contact loss on."""

    family: Literal["force"] = Field("force", description="which job this config runs")

    base: Literal["none", "pi", "pid"] = Field("none", description="conventional controller")
    base_gains: ForceGainsConfig = Field(
        ForceGainsConfig(),
        description="the conventional controller's gains where not its design's (each one "
        "left out: the design's; set only with base pi or pid on the paper's arm)",
    )
    task: TrainingForceTask = Field(
        TrainingForceTask(), description="the task trained on and judged (Fd: the judged one)"
    )
    unseen_stiffness: list[Stiffness] = Field(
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
    time_feature: TimeFeature = 0.0
    tip_force_action: TipForceAction = False
    gain_action: bool = Field(
        False,
        description="the learner's action schedules the conventional controller's force-loop "
        "gains, kp_force exp(a_1) and kd_normal exp(a_2) (a = 0: the design; "
        "learner.torque_scale bounds a_1, a_2), in place of adding a torque; base pi or pid",
    )
    contact_frame: ContactFrame = False
    speed_integral: SpeedIntegral = False
    train_stiffness_range: list[Stiffness] | None = Field(
        None,
        min_length=2,
        max_length=2,
        description="[N/m] draw each training trial's k log-uniformly here (none: train at k)",
    )
    train_distribution: DistributionConfig | None = Field(
        None,
        description="draw each training trial's task from these ranges and lists (none: the "
        "[task]; armrl.config.distribution)",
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
    final_policy: Literal["last", "best"] = Field(
        "last",
        description="the actor a seed keeps: last, the learner's last; best, of the last and "
        "the snapshots of the last 500 trials, the one whose deterministic run on the trained "
        "task passes with the least mean |F - Fd|",
    )
    chunk_blocks: int = Field(
        50_000,
        ge=1,
        le=10_000_000,
        description="[-] control blocks per compiled chunk: progress and a checkpoint between "
        "chunks (the numbers do not depend on it)",
    )
    learner: TDLearnerConfig = TDLearnerConfig()

    @model_validator(mode="after")
    def _one_draw(self):
        check_one_draw(self)
        return self


Factor = Annotated[float, Field(gt=0, le=1e3)]


class GainTuningConfig(_Model):
    """`armrl tune-gains`: the conventional force controller alone over drawn training tasks,
    its gains (the force loop's and the speed loop's) the design's times every combination of
    the factors below, with each soft start of its speed set point (``armrl.train.gain_tuning``)."""

    family: Literal["force-gains"] = Field("force-gains", description="which job this config runs")
    base: Literal["pi", "pid"] = Field("pid", description="the conventional controller tuned")
    task: TrainingForceTask = Field(
        TrainingForceTask(), description="the task the drawn fields replace (a force config's)"
    )
    train_distribution: DistributionConfig = Field(description="what each task draws")
    tasks: int = Field(100, ge=1, le=10_000, description="[-] drawn tasks")
    seed: int = Field(
        0, ge=0, lt=MIN_SUITE_SEED, description="[-] the draws' key: a training seed, not a suite's"
    )
    kp_force: list[Factor] = Field([1.0], min_length=1, description="[-] factors on kp_force")
    ki_force: list[Factor] = Field([1.0], min_length=1, description="[-] factors on ki_force")
    kd_normal: list[Factor] = Field([1.0], min_length=1, description="[-] factors on kd_normal")
    kp_speed: list[Factor] = Field([1.0], min_length=1, description="[-] factors on kp_speed")
    ki_speed: list[Factor] = Field([1.0], min_length=1, description="[-] factors on ki_speed")
    speed_ramp: list[Annotated[float, Field(ge=0, le=10)]] = Field(
        [0.0], min_length=1, description="[s] soft starts of the speed set point (0: a step)"
    )
    keep: Literal["pass", "survival"] = Field(
        "pass",
        description="the gains kept lose no task the design passes (pass: the success test) or "
        "end no trial early that the design runs for its 10 s (survival)",
    )

    @model_validator(mode="after")
    def _design_included(self):
        for name in ("kp_force", "ki_force", "kd_normal", "kp_speed", "ki_speed"):
            if 1.0 not in getattr(self, name):
                raise FieldError(name, getattr(self, name), "must list 1.0 (the design)")
        if 0.0 not in self.speed_ramp:
            raise FieldError("speed_ramp", self.speed_ramp, "must list 0.0 (the design)")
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
    td_torque_scale: list[Torque] | None = Field(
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
        None, ge=0.01, le=60, description="[s] of each run (none: 2.5 s in exp. 1, 2 s in 2)"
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


#: Every job's config model, told apart by its ``family`` field.
FAMILIES = (
    SimulateConfig,
    ForceTrackingConfig,
    OneLinkConfig,
    TwoLinkConfig,
    ForceConfig,
    GainTuningConfig,
    TrackingConfig,
    PPOForceConfig,
    SACForceConfig,
)


def family_model(family: str) -> type[_Model]:
    """The config model of a job family (the ``family`` field of every config)."""
    models = {m.model_fields["family"].default: m for m in FAMILIES}
    if family not in models:
        raise ConfigError("family", family, f"allowed: {', '.join(sorted(models))}")
    return models[family]
