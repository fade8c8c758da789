"""``armrl/ForceTracking-v0``: hold 1 N on a stiffness surface while sliding at 5 cm/s.

Description
    The paper's two-link SCARA arm (Song & Sun eqs. 13-16) presses on a surface (default: the
    inside of an 8 cm bore, k = 100 N/m) and must hold the normal force Fd = 1 N while sliding
    along it at Vd = 5 cm/s (paper Sec. 4). The agent acts once per control period (default
    20 ms) over 1 ms physics with its torque held (``armrl.tasks.force_blocks``). With
    ``base="pi"`` or ``"pid"`` the action is added to a conventional force controller through
    J^T (``armrl.control.force``), the hybrid of the paper's conclusion.

    The task is the ``[task]`` table of armrl's configs (``armrl.config.ForceTask``): pass
    ``task={...}`` (or a ``ForceTask``) and/or its fields as keywords, e.g.
    ``gymnasium.make("armrl/ForceTracking-v0", surface="disc", stiffness=300.0,
    desired_force={"kind": "steps", "times": [0, 5], "values": [0.5, 1.5]})``; a bad field
    raises ``ConfigError`` (a ``ValueError``) naming it. Fd and Vd may be profiles: the
    observation and the reward read Fd(t), Vd(t).

    An arm from a file: ``task={"arm": {"model": "ur5e.xml", "tip": "flange", "q0_deg":
    [...]}, "surface": "line", ...}`` (an MJCF or URDF file, a bare name for one shipped with
    armrl) runs the block task the training engine builds for it
    (``armrl.tasks.force_blocks.block_task``) on its ``armrl.sim.arm_plant`` plant: the
    surface placed by ``armrl.control.task_space_loop.from_task`` (``"line"``: a table under
    the tip), the base the task-space controller (``armrl.control.task_space``) for the bases
    ``fb.base_controller`` takes on a file arm, Fd and Vd numbers. ``success`` is the
    criterion training judges it by: 10% of Fd and Vd (``ft.success_for``).

Action Space
    ``Box(-1, 1, (2,), float32)``: joint torques as a fraction of ``torque_scale`` [N·m]
    (default (1, 0.5) N·m; the torque needed is 0.3-0.7 N·m: docs/paper-readings.md,
    "Force tracking, model-free"). On an arm from a file the tip force along the surface's
    normal n (into it) and tangent t, applied as J^T f, as a fraction of ``torque_scale`` [N]
    (default (2 Fd, Fd): ``default_torque_scale``).

Observation Space
    ``Box(-10, 10, (8,), float32)``, clipped (on an arm from a file ``(5,)``, the contact
    frame's: rows 0, 1, then the tip's normal velocity v . n [cm/s], rows 6, 7):

    ===  ===============================  =================
    idx  quantity                         unit / scaling
    ===  ===============================  =================
    0    force error Fd - F               N
    1    velocity error (Vd - V) / 5      (cm/s) / 5
    2-3  theta - theta0                   rad / 0.5
    4-5  dtheta                           (rad/s) / 0.3
    6    ∫(Fd - F) dt                     N·s / 0.5, ±5
    7    dF/dt over the last block        (N/s) / 20, ±5
    ===  ===============================  =================

Rewards
    c = the block mean of eq. (17)'s r = min(1, ½(|Fd - F| + |(Vd - V)/5|)). ``reward="survival"``
    (default): 1 - c; ``reward="cost"``: -c. Measured: -c with termination on failure
    pays an agent to fail early, so survival is the default for RL agents. On an arm from a
    file the same r in N and cm/s, as training's: at Fd = 10 N an error of 2 N alone ends a run.

Starting State
    theta = ``q0_deg`` (45°, -45°) at rest, the tip Fd(0)/k inside the surface (deterministic);
    on an arm from a file ``arm.q0_deg`` (default: the file's qpos0).

Episode End
    Terminated: r >= ``failure_cost`` (default 1), a plant failure, or contact loss (F < 0.1 N
    for more than ``contact_loss_grace`` s; default 0.1 s, ``None`` turns it off as in paper
    mode; on an arm from a file also a joint past its range). Truncated: the task's
    ``duration`` (10 s; ``max_episode_steps`` = 500 at the default 20 ms period, so a longer
    duration also needs a larger ``max_episode_steps``).

Rendering
    ``render_mode="rgb_array"``: a drawing of the planar arm, the surface and the tip force; an
    arm from a file in 3D (``armrl.report.scene3d.draw_frame``, as ``armrl animate`` draws it).

Info
    ``abs_force_error`` [N], ``abs_speed_error`` [cm/s], ``contact`` [-] over the block, and
    ``reason`` (``armrl.tasks.force_tracking.TrialEnd`` code), ``live_steps`` [-] (physics
    steps of the block before a failure).

References
    Song & Sun, Sec. 4, eqs. 13-17; docs/paper-readings.md, "What made learning work".
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from armrl.envs.base import ArmEnv, ArmFuncEnv, ArmVectorEnv, _check_reward
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft
from armrl.tasks.force_blocks import base_controller  # noqa: F401 (armrl.envs.mujoco_force's)


def check_control_period(control_period: float) -> None:
    """``ValueError`` naming ``control_period`` unless it is a finite number >= 1 ms."""
    if not (control_period >= 1e-3 and math.isfinite(control_period)):
        raise ValueError(f"control_period: {control_period} must be >= 0.001 s")


def env_task(task=None, **fields: Any):
    """The task of a force-tracking env: ``task`` (an ``armrl.config.ForceTask``, or a dict of
    its fields, as a config's ``[task]`` table; default the paper's) with the keyword
    ``fields`` on top, validated (``ConfigError``, a ``ValueError``, naming the field)."""
    from armrl import config as cfg

    if isinstance(task, cfg.ForceTask):
        task = task.model_dump()
    return cfg.load_dict(cfg.ForceTask, {**(task or {}), **fields})


class ForceTrackingFuncEnv(ArmFuncEnv):
    """The functional form (see the module docstring); ``params`` is a ``BlockTask``."""

    n_obs = fb.N_FEATURES
    n_act = 2
    metric_names = ("abs_force_error", "abs_speed_error", "contact", "reason", "live_steps")

    def __init__(
        self,
        task: Any = None,
        control_period: float = 0.02,
        torque_scale: tuple[float, float] | None = None,
        base: str = "none",
        reward: str = "survival",
        **task_fields: Any,
    ):
        check_control_period(control_period)
        self.task_config = env_task(task, **task_fields)
        self.file_arm = self.task_config.arm.model is not None
        self.period_steps = max(1, round(control_period / 1e-3))
        self.episode_blocks = round(self.task_config.duration / (self.period_steps * 1e-3))
        if torque_scale is None:
            torque_scale = default_torque_scale(self.task_config)
        self.torque_scale = jnp.asarray(torque_scale, dtype=float)
        self.base_name = base  # checked when super().__init__() builds the default params
        self.reward_form = _check_reward(reward)
        if self.file_arm:
            self.n_obs = fb.n_features(contact_frame=True)
        super().__init__()

    def get_default_params(self, **kwargs: Any) -> fb.BlockTask:
        cfg = self.task_config
        task = cfg.file_arm_params() if self.file_arm else cfg.params()
        return fb.block_task(self.base_name, task)

    @property
    def success(self) -> ft.SuccessCriterion:
        """What a successful trial is, as training judges it: the paper's 0.1 N and 0.5 cm/s,
        on an arm from a file 10% of its Fd and Vd (``ft.success_for``)."""
        if not self.file_arm:
            return ft.SUCCESS
        task = self.default_params.task
        return ft.success_for(task.desired_force, task.desired_speed)

    def task_reset(self, params: fb.BlockTask, rng=None):
        """The paper's reset; ``rng`` starts the plant's sensor and actuator noise (used only
        where the plant has them)."""
        plant = params.task.plant
        noisy = getattr(plant, "sensor", None) is not None
        noisy = noisy or getattr(plant, "actuator", None) is not None
        return fb.reset(params, fb.plant_interface(params.task), key=rng if noisy else None)

    def task_step(self, params: fb.BlockTask, inner, action):
        inner, obs, cost, failed, info = fb.step(
            params,
            inner,
            action * self.torque_scale,
            self.period_steps,
            fb.plant_interface(params.task),
        )
        metrics = jnp.stack(
            [
                info.abs_force_error,
                info.abs_speed_error,
                info.contact,
                info.reason.astype(info.contact.dtype),
                info.live_steps,
            ]
        )
        return inner, obs, cost, failed, jnp.zeros((), bool), metrics

    def render_image(self, params: fb.BlockTask, inner: fb.BlockState) -> np.ndarray:
        if self.file_arm:  # the arm in 3D, as ``armrl animate`` draws it
            from armrl.report.scene3d import draw_frame
            from armrl.sim import plants

            task, plant_state = params.task, inner.task.plant
            return draw_frame(
                task.plant.arm,
                task.plant.surface,
                np.asarray(plant_state.q),
                float(inner.reading.force),
                float(task.desired_force),
                float(plants.elapsed(task.plant, plant_state)),
            )
        from armrl.envs.render import draw_force_tracking

        return draw_force_tracking(params.task, inner)


def default_torque_scale(task) -> tuple[float, float]:
    """The action's full scale of a task (an ``armrl.config.ForceTask``): on the paper's arm
    (1, 0.5) N·m at the joints; on an arm from a file (2 Fd, Fd) [N] along n and t, Fd the
    task's desired force: an action of 0.5 along n presses with Fd on its own (the servo
    layer of ``base="none"`` only carries the arm), and the range covers a compensator that
    cancels or doubles the controller's push, and a tangential push against Coulomb friction
    up to mu = 1."""
    if task.arm.model is None:
        return (1.0, 0.5)
    fd = float(task.desired_force)
    return (2.0 * fd, fd)


class ForceTrackingEnv(ArmEnv):
    __doc__ = __doc__

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        super().__init__(ForceTrackingFuncEnv(**kwargs), render_mode)

    @property
    def success(self) -> ft.SuccessCriterion:
        """The task's success criterion (``ForceTrackingFuncEnv.success``)."""
        return self.func_env.success


class ForceTrackingVectorEnv(ArmVectorEnv):
    """``num_envs`` ForceTracking-v0 copies under one ``vmap`` (``gymnasium.make_vec``)."""

    def __init__(self, num_envs: int = 1, **kwargs: Any):
        kwargs.pop("render_mode", None)
        limit = kwargs.pop("max_episode_steps", None)
        super().__init__(ForceTrackingFuncEnv(**kwargs), num_envs, limit)
