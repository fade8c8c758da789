"""The config models of the learners trained inside one compiled program (PPO, SAC) and of
their force-tracking job families (``force-ppo``, ``force-sac``), on shared bases: the network
and env copies of ``CompiledLearnerConfig``, the task, draws, budget and records of
``CompiledForceConfig``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from armrl.config.base import FieldError, _Model
from armrl.config.distribution import DistributionConfig, check_one_draw
from armrl.config.tasks import (
    ContactFrame,
    ForceTrainingRules,
    RandomStepsConfig,
    SpeedIntegral,
    Stiffness,
    TimeFeature,
    TipForceAction,
    Torque,
    TrainingForceTask,
)

Units = Annotated[int, Field(ge=1, le=1024)]


class CompiledLearnerConfig(_Model):
    """What the compiled learners' configs share: the networks, the action scale, the env
    copies."""

    hidden: list[Units] = Field(
        [64, 64], min_length=1, max_length=4, description="[-] tanh units per hidden layer"
    )
    torque_scale: list[Torque] = Field(
        [1.0, 0.5], min_length=2, max_length=2, description="[N·m] torque of action 1 per joint"
    )
    num_envs: int = Field(8, ge=1, le=4096, description="[-] env copies stepped together per seed")


class CompiledForceConfig(ForceTrainingRules):
    """What the compiled learners' force-tracking configs share: contact loss on, judged by the
    success criterion (each family sets its ``family``, budget, chunk and learner)."""

    family: str = Field(description="which job this config runs")

    task: TrainingForceTask = Field(
        TrainingForceTask(), description="the task trained on and judged (Fd: the judged one)"
    )
    unseen_stiffness: list[Stiffness] = Field(
        [50.0, 300.0, 1000.0], description="[N/m] judge the learned policy here, untrained"
    )
    train_stiffness_range: list[Stiffness] | None = Field(
        None,
        min_length=2,
        max_length=2,
        description="[N/m] draw each training trial's k log-uniformly here (none: train at k)",
    )
    train_desired_force: RandomStepsConfig | None = Field(
        None, description="draw each training trial's Fd as random steps (none: desired_force)"
    )
    train_distribution: DistributionConfig | None = Field(
        None,
        description="draw each training trial's task from these ranges and lists (none: the "
        "[task]; armrl.config.distribution)",
    )
    set_point_lookahead: float = Field(
        0.0, ge=0, le=10, description="[s] > 0: the policy also sees Fd, Vd and their change"
    )
    time_feature: TimeFeature = 0.0
    contact_frame: ContactFrame = False
    tip_force_action: TipForceAction = False
    speed_integral: SpeedIntegral = False
    seeds: int = Field(10, ge=1, le=1000, description="[-] seeds 0..N-1")
    seeds_per_group: int = Field(
        0,
        ge=0,
        le=1000,
        description="[-] > 0: train the seeds in equal groups of at most this many, run "
        "concurrently on the CPU's cores (0: one group); a seed's numbers depend on it",
    )
    simulated_seconds: float = Field(
        6000.0, gt=0, le=1e7, description="[s] learning budget per seed, all its env copies"
    )
    control_period: float = Field(0.02, ge=1e-3, le=0.2, description="[s] block length")
    max_trials: int = Field(4000, ge=1, le=1_000_000, description="[-] trials recorded per seed")
    null_control: bool = Field(
        False, description="also run the null control (the policy's steps, random signs)"
    )

    @model_validator(mode="after")
    def _one_draw(self):
        check_one_draw(self)
        return self


class PPOLearnerConfig(CompiledLearnerConfig):
    """PPO (``armrl.learn.ppo``; defaults: Stable-Baselines3's PPO, its 2,048 steps per update
    cut into 8 copies of 256)."""

    rollout_steps: int = Field(
        256, ge=1, le=100_000, description="[blocks] control blocks per copy per update"
    )
    epochs: int = Field(10, ge=1, le=1000, description="[-] passes over each rollout")
    minibatches: int = Field(
        32, ge=1, le=100_000, description="[-] minibatches per pass (dividing the rollout)"
    )
    learning_rate: float = Field(3e-4, gt=0, le=1, description="[-] Adam step")
    gamma: float = Field(0.99, gt=0, lt=1, description="[-] discount per control block")
    gae_lambda: float = Field(0.95, ge=0, le=1, description="[-] GAE lambda")
    clip_range: float = Field(0.2, gt=0, le=10, description="[-] eps of the clipped ratio")
    entropy_coef: float = Field(0.0, ge=0, le=10, description="[-] weight of the entropy bonus")
    value_coef: float = Field(0.5, ge=0, le=100, description="[-] weight of the value loss")
    max_grad_norm: float = Field(0.5, gt=0, le=1e6, description="[-] global gradient norm bound")
    log_std_init: float = Field(
        0.0, ge=-10, le=5, description="[-] initial log std of the exploration (action units)"
    )
    learning_rate_decay: Literal["constant", "linear"] = Field(
        "constant",
        description="the Adam step: constant (SB3's), or falling linearly to 0 over the run's "
        "updates (PureJaxRL's anneal_lr)",
    )

    @model_validator(mode="after")
    def _minibatches_divide(self):
        batch = self.num_envs * self.rollout_steps
        if batch % self.minibatches:
            raise FieldError(
                "minibatches",
                self.minibatches,
                f"must divide num_envs x rollout_steps = {batch}",
            )
        return self

    def ppo_config(self, n_inputs: int):
        """The learner's constants (``decay_updates``: 0; the run sets it from its budget)."""
        from armrl.learn import ppo

        exclude = {"torque_scale", "num_envs", "rollout_steps", "learning_rate_decay"}
        values = self.model_dump(exclude=exclude)
        values["hidden"] = tuple(values["hidden"])
        return ppo.PPOConfig(n_inputs=n_inputs, n_actions=len(self.torque_scale), **values)


class PPOForceConfig(CompiledForceConfig):
    """PPO alone on force tracking, contact loss on, judged by the success criterion."""

    family: Literal["force-ppo"] = Field("force-ppo", description="which job this config runs")

    simulated_seconds: float = Field(
        6000.0, gt=0, le=1e7, description="[s] learning budget per seed, all its env copies"
    )
    chunk_updates: int = Field(
        10,
        ge=1,
        le=1_000_000,
        description="[-] updates per compiled chunk: progress and a checkpoint between chunks "
        "(the numbers do not depend on it)",
    )
    final_policy: Literal["last", "best"] = Field(
        "last",
        description="the actor a seed keeps: last, the learner's last; best, of the actors after "
        "each of the last 20 updates, the one whose deterministic run on the trained task "
        "passes with the least mean |F - Fd|",
    )
    learner: PPOLearnerConfig = PPOLearnerConfig()


class SACLearnerConfig(CompiledLearnerConfig):
    """SAC (``armrl.learn.sac``; defaults: Stable-Baselines3's SAC, its buffer capped at the
    budget's transitions)."""

    num_envs: int = Field(1, ge=1, le=4096, description="[-] env copies stepped together per seed")
    buffer_size: int = Field(
        1_000_000,
        ge=1,
        le=10_000_000,
        description="[-] replay buffer transitions (capped at the budget's transitions)",
    )
    batch_size: int = Field(256, ge=1, le=100_000, description="[-] transitions per minibatch")
    learning_starts: int = Field(
        100, ge=0, le=10_000_000, description="[-] env steps of uniform actions before learning"
    )
    gradient_steps: int = Field(
        1, ge=1, le=64, description="[-] updates per step of every env copy"
    )
    learning_rate: float = Field(3e-4, gt=0, le=1, description="[-] Adam step")
    gamma: float = Field(0.99, gt=0, lt=1, description="[-] discount per control block")
    tau: float = Field(0.005, gt=0, le=1, description="[-] Polyak step of the target critics")
    alpha_init: float = Field(1.0, gt=0, le=100, description="[-] initial entropy temperature")
    target_entropy: float | None = Field(
        None, ge=-100, le=100, description="[-] entropy the temperature tunes to (none: -2)"
    )

    def sac_config(self, n_inputs: int):
        from armrl.learn import sac

        values = self.model_dump(
            exclude={"torque_scale", "num_envs", "buffer_size", "learning_starts", "gradient_steps"}
        )
        values["hidden"] = tuple(values["hidden"])
        return sac.SACConfig(n_inputs=n_inputs, n_actions=len(self.torque_scale), **values)


class SACForceConfig(CompiledForceConfig):
    """SAC alone on force tracking, contact loss on, judged by the success criterion."""

    family: Literal["force-sac"] = Field("force-sac", description="which job this config runs")

    simulated_seconds: float = Field(
        2000.0, gt=0, le=1e7, description="[s] learning budget per seed, all its env copies"
    )
    chunk_iterations: int = Field(
        5000,
        ge=1,
        le=10_000_000,
        description="[-] iterations (a step of every env copy and its updates) per compiled "
        "chunk: progress and a checkpoint between chunks (the numbers do not depend on it)",
    )
    learner: SACLearnerConfig = SACLearnerConfig()
