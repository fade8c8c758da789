"""``armrl/MujocoForceTracking-v0``: ``armrl/ForceTracking-v0`` with MuJoCo as the plant.

Description
    The same task as ``armrl/ForceTracking-v0`` (hold Fd = 1 N on the surface while sliding at
    Vd = 5 cm/s, one action per control block over 1 ms physics), simulated by MuJoCo
    (``armrl.mujoco``: the arm from ``ArmParams``, the surface as a spring on a slider held
    by MuJoCo's soft constraint). Needs ``pip install 'armrl[mujoco]'``.

    An arm from a file (``task={"arm": {"model": "planar3.xml", "tip": "tip", ...}, "surface":
    "line", ...}``, as ``armrl/ForceTracking-v0`` takes it): the block task that env and the
    training engine build (``armrl.tasks.force_blocks.block_task``: the task-space controller
    ``armrl.control.task_space`` as the base, the tip-force action, the contact-frame inputs
    of ``armrl.tasks.force_features``, eq. 17 and the end rules), its reset and step run on
    the file compiled by MuJoCo as ``armrl evaluate --plant mujoco`` compiles it
    (``armrl.mujoco.arm.MujocoArmPlant`` behind its ``interface()``: RK4 ``mj_step`` at 1 ms,
    the torque a joint force, armrl's surface law at the tip in MuJoCo's passive-force
    callback; a table with mass a sprung body touched through a MuJoCo contact). A cylinder or
    sphere with mass is refused, one line naming ``task.contact.surface_mass``.

Action Space, Observation Space, Rewards, Starting State, Episode End, Info
    As ``armrl/ForceTracking-v0`` (the same keywords: ``task`` and the ``[task]`` fields,
    ``control_period``, ``torque_scale``, ``base``, ``reward``), with the force read from
    MuJoCo's constraint force at the tip (on an arm from a file: the surface law at MuJoCo's
    tip, or the table's contact force). ``surface_model``: an
    ``armrl.mujoco.model.SurfaceModel`` (surface mass, damping, friction, constraint softness;
    on an arm from a file the table with mass's contact softness). On an arm from a file the
    action is the tip force along n and t as a fraction of ``torque_scale`` [N] (default
    (2 Fd, Fd)), the observation the five contact-frame inputs, the reward 1 - c (or -c) of
    eq. 17 in N and cm/s, and the episode ends on r >= 1, contact loss, a non-finite state or
    a joint past its range, as in ``armrl/ForceTracking-v0``'s file-arm mode.

Rendering
    ``render_mode="rgb_array"``: MuJoCo's offscreen renderer where an OpenGL context can be made
    (a display, or ``MUJOCO_GL=egl`` / ``osmesa`` with that library installed), otherwise armrl's
    own matplotlib drawing of the arm, the surface and the tip force (``rendered_by`` says
    which after the first ``render()``). An arm from a file: armrl's 3D drawing
    (``armrl.report.scene3d.draw_frame``, as ``armrl animate`` draws it), whose surface
    MuJoCo's model does not hold.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from armrl.envs.base import OBS_BOUND, _check_reward
from armrl.envs.force_tracking import check_control_period, default_torque_scale, env_task
from armrl.tasks import force_blocks as fb


class MujocoForceTrackingEnv(gymnasium.Env):
    __doc__ = __doc__
    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: Any = None,
        control_period: float = 0.02,
        torque_scale: tuple[float, float] | None = None,
        base: str = "none",
        reward: str = "survival",
        render_mode: str | None = None,
        surface_model: Any = None,
        **task_fields: Any,
    ):
        from armrl.mujoco.model import SurfaceModel

        check_control_period(control_period)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        cfg = self.task_config = env_task(task, **task_fields)
        self.file_arm = cfg.arm.model is not None
        self.task = cfg.file_arm_params() if self.file_arm else cfg.params()
        self.period_steps = max(1, round(control_period / 1e-3))
        self.episode_blocks = round(cfg.duration / (self.period_steps * 1e-3))
        if torque_scale is None:
            torque_scale = default_torque_scale(cfg)
        self.torque_scale = np.asarray(torque_scale, float)
        self.block_task = fb.block_task(base, self.task)  # armrl/ForceTracking-v0's
        self.base = self.block_task.base
        self.reward_form = _check_reward(reward)
        self.render_mode = render_mode
        model = surface_model or SurfaceModel()
        if self.file_arm:
            from armrl.mujoco.arm import MujocoArmPlant

            self.arm = MujocoArmPlant(cfg.arm.model, cfg.arm.tip, self.task.plant, model)
        else:
            from armrl.mujoco.plant import MujocoArm

            self.arm = MujocoArm(self.task.plant, model)
        self.plant = self.arm.interface()
        n_obs = fb.n_features(contact_frame=self.file_arm)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (n_obs,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.state: fb.BlockState | None = None
        self.rendered_by: str | None = None
        self._renderer = None

    # -- the task: ``armrl.tasks.force_blocks`` on the MuJoCo plant ------------------------

    @staticmethod
    def _observation(features) -> np.ndarray:
        return np.clip(features, -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.state, features = fb.reset(self.block_task, self.plant)
        self.reading = self.state.reading
        self.blocks, self.reason = 0, 0
        return self._observation(features), {}

    def step(self, action):
        action = np.clip(np.asarray(action, float), -1.0, 1.0)
        self.state, features, cost, failed, info = fb.step(
            self.block_task, self.state, action * self.torque_scale, self.period_steps, self.plant
        )
        self.reading = self.state.reading
        self.blocks += 1
        self.reason = int(info.reason)
        c = float(cost)
        reward = 1.0 - c if self.reward_form == "survival" else -c
        terminated = bool(failed)
        truncated = not terminated and self.blocks >= self.episode_blocks
        out = {
            "abs_force_error": float(info.abs_force_error),
            "abs_speed_error": float(info.abs_speed_error),
            "contact": float(info.contact),
            "reason": self.reason,
            "live_steps": float(info.live_steps),
        }
        return self._observation(features), float(reward), terminated, truncated, out

    # -- rendering -----------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.file_arm:
            return None if self.state is None else self._draw_file_arm()
        if self._renderer is None and self.rendered_by is None:
            self.rendered_by = "armrl"
            # Without a display or a headless GL named by MUJOCO_GL, MuJoCo's renderer aborts
            # the process instead of raising: only try it where a context can exist.
            if os.environ.get("MUJOCO_GL") in ("egl", "osmesa") or os.environ.get("DISPLAY"):
                try:
                    import mujoco

                    self._renderer = mujoco.Renderer(self.arm.model, 240, 320)
                    self.rendered_by = "mujoco"
                except Exception:  # the GL library is missing or refuses the context
                    self._renderer = None
        if self._renderer is not None:
            self._renderer.update_scene(self.arm.data)
            return self._renderer.render()
        from armrl.envs.render import draw_force_tracking

        return draw_force_tracking(
            self.task, _Drawn(self.arm.q, self.reading, self.blocks * self.period_steps)
        )

    def _draw_file_arm(self) -> np.ndarray:
        from armrl.report.scene3d import draw_frame

        self.rendered_by = "armrl"
        plant = self.task.plant
        return draw_frame(
            plant.arm,
            plant.surface,
            self.state.task.plant.q,
            float(self.reading.force),
            float(self.task.desired_force),
            self.blocks * self.period_steps * float(plant.dt),
        )

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class _Drawn:
    """What armrl's drawing reads from a block state (joint angles, the reading, the step)."""

    def __init__(self, q, reading, k):
        from types import SimpleNamespace

        self.task = SimpleNamespace(plant=SimpleNamespace(q=q, k=k))
        self.reading = reading
