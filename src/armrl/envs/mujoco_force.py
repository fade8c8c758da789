"""``armrl/MujocoForceTracking-v0``: ``armrl/ForceTracking-v0`` with MuJoCo as the plant.

Description
    The same task as ``armrl/ForceTracking-v0`` (hold Fd = 1 N on the surface while sliding at
    Vd = 5 cm/s, one action per control block over 1 ms physics), simulated by MuJoCo
    (``armrl.mujoco``: the arm from ``ArmParams``, the surface as a spring on a slider held
    by MuJoCo's soft constraint). Needs ``pip install 'armrl[mujoco]'``.

Action Space, Observation Space, Rewards, Starting State, Episode End, Info
    As ``armrl/ForceTracking-v0`` (the same keywords: ``task`` and the ``[task]`` fields,
    ``control_period``, ``torque_scale``, ``base``, ``reward``), with the force read from
    MuJoCo's constraint force at the tip. ``surface_model``: an
    ``armrl.mujoco.model.SurfaceModel`` (surface mass, damping, friction, constraint softness).

Rendering
    ``render_mode="rgb_array"``: MuJoCo's offscreen renderer where an OpenGL context can be made
    (a display, or ``MUJOCO_GL=egl`` / ``osmesa`` with that library installed), otherwise armrl's
    own matplotlib drawing of the arm, the surface and the tip force (``rendered_by`` says
    which after the first ``render()``).
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from armrl.envs.base import OBS_BOUND, _check_reward
from armrl.envs.force_tracking import base_controller, check_control_period, env_task
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft


class MujocoForceTrackingEnv(gymnasium.Env):
    __doc__ = __doc__
    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: Any = None,
        control_period: float = 0.02,
        torque_scale: tuple[float, float] = (1.0, 0.5),
        base: str = "none",
        reward: str = "survival",
        render_mode: str | None = None,
        surface_model: Any = None,
        **task_fields: Any,
    ):
        from armrl.mujoco.model import SurfaceModel
        from armrl.mujoco.plant import MujocoArm

        check_control_period(control_period)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        self.task_config = env_task(task, **task_fields)
        self.task = self.task_config.params()
        self.period_steps = max(1, round(control_period / 1e-3))
        self.episode_blocks = round(self.task_config.duration / (self.period_steps * 1e-3))
        # Fd(t), Vd(t) at every physics step of an episode, computed once
        n = self.episode_blocks * self.period_steps + 1
        now = ft.at_time(self.task, float(self.task.plant.dt) * np.arange(n))
        self._fd = np.broadcast_to(np.asarray(now.desired_force, float), (n,))
        self._vd = np.broadcast_to(np.asarray(now.desired_speed, float), (n,))
        self.torque_scale = np.asarray(torque_scale, float)
        self.base = base_controller(base, self.task)
        self.reward_form = _check_reward(reward)
        self.render_mode = render_mode
        self.arm = MujocoArm(self.task.plant, surface_model or SurfaceModel())
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (fb.N_FEATURES,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.rendered_by: str | None = None
        self._renderer = None
        self._base_step = None
        if self.base is not None:
            import jax

            from armrl.control import force as force_control

            def base_step(state, reading, jac, fd, vd):
                gains = self.base._replace(desired_force=fd, desired_speed=vd / 100.0)
                return force_control.update(gains, state, reading, jac)

            self._base_step = jax.jit(base_step)
            self._base_zero = force_control.ForceControlState(np.zeros(()), np.zeros(()))

    def _set_points(self) -> tuple[float, float]:
        """(Fd [N], Vd [cm/s]) now (held after the episode's last step)."""
        k = min(self.steps, len(self._fd) - 1)
        return float(self._fd[k]), float(self._vd[k])

    # -- the task ------------------------------------------------------------------------

    def _features(self) -> np.ndarray:
        p, r = self.task, self.reading
        fd, vd = self._set_points()
        block_seconds = self.period_steps * float(p.plant.dt) if self.blocks else 1.0
        rate = (r.force - self.block_start_force) / block_seconds / 20.0
        q0 = np.asarray(p.q0, float)
        obs = np.concatenate(
            [
                [fd - r.force, (vd - 100.0 * r.tangential_velocity) / 5],
                (self.arm.q - q0) / 0.5,
                self.arm.dq / 0.3,
                np.clip([self.force_error_integral / 0.5, rate], -5.0, 5.0),
            ]
        )
        return np.clip(obs, -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.arm.reset(np.asarray(self.task.q0, float))
        self.reading = self.arm.reading()
        self.force_error_integral, self.out_of_contact = 0.0, 0.0
        self.block_start_force, self.blocks, self.reason = self.reading.force, 0, 0
        self.steps = 0
        self.base_state = None if self.base is None else self._base_zero
        return self._features(), {}

    def _physics_step(self, torque: np.ndarray) -> tuple[float, int]:
        p = self.task
        tau = torque
        if self.base is not None:
            extra, self.base_state = self._base_step(
                self.base_state, self.reading, self.arm.tip_jacobian(), *self._set_points()
            )
            tau = tau + np.asarray(extra, float)
        self.arm.step(tau)
        self.reading = r = self.arm.reading()
        self.steps += 1
        fd, vd = self._set_points()
        self.force_error_integral += float(p.plant.dt) * (fd - r.force)
        from armrl.mujoco.evaluate import judge_step

        cost, self.out_of_contact, reason = judge_step(
            p, self.arm, r, self.out_of_contact, (fd, vd)
        )
        return (cost if math.isfinite(cost) else 1.0), reason

    def step(self, action):
        action = np.clip(np.asarray(action, float), -1.0, 1.0)
        torque = action * self.torque_scale
        start = self.reading.force
        sums = np.zeros(4)
        live = 0
        for _ in range(self.period_steps):
            cost, reason = self._physics_step(torque)
            live += 1
            r = self.reading
            fd, vd = self._set_points()
            sums += (
                cost,
                abs(fd - r.force),
                abs(vd - 100.0 * r.tangential_velocity),
                float(r.force >= 0.1),
            )
            if reason:
                sums[0] += self.period_steps - live  # the steps after a failure cost 1
                break
        self.blocks += 1
        self.block_start_force = start
        self.reason = reason
        c = sums[0] / self.period_steps
        reward = 1.0 - c if self.reward_form == "survival" else -c
        terminated = bool(reason)
        truncated = not terminated and self.blocks >= self.episode_blocks
        info = {
            "abs_force_error": sums[1] / live,
            "abs_speed_error": sums[2] / live,
            "contact": sums[3] / live,
            "reason": reason,
        }
        return self._features(), float(reward), terminated, truncated, info

    # -- rendering -----------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None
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
