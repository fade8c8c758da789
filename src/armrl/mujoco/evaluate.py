"""Saved force policies judged in MuJoCo: ``armrl evaluate RUN --plant mujoco``.

The loop is a real controller's: every 1 ms the policy (``armrl.realtime.policy``, the same
numbers as ``armrl.policy``) reads the encoders and the tip's force sensor of the MuJoCo arm,
returns a torque, and MuJoCo steps. The task's rules are armrl's (eq. 17's r = 1, contact loss,
non-finite state, joint and workspace limits), and the metrics row is that of
``armrl.train.evaluate.force_trial``: survival [s], mean |F - Fd| [N], mean |V - Vd| [cm/s],
contact fraction, end code.
"""

from __future__ import annotations

import numpy as np

from armrl.errors import ConfigError
from armrl.mujoco.model import SurfaceModel
from armrl.mujoco.plant import MujocoArm
from armrl.tasks import force_tracking as ft

#: ``--set mujoco.KEY=VALUE``: the fields of ``SurfaceModel`` an evaluation can change.
MODEL_FIELDS = ("mass", "damping", "friction", "timeconst", "impedance")


def surface_model(overrides: list[str]) -> tuple[SurfaceModel, list[str]]:
    """The ``mujoco.*`` overrides as a ``SurfaceModel``, and the other overrides."""
    from armrl.config import parse_value

    fields, rest = {}, []
    for item in overrides:
        key, _, text = item.partition("=")
        if not key.strip().startswith("mujoco."):
            rest.append(item)
            continue
        name = key.strip().removeprefix("mujoco.")
        if name not in MODEL_FIELDS:
            raise ConfigError(
                key.strip(), text, f"allowed: mujoco.{', mujoco.'.join(MODEL_FIELDS)}"
            )
        value = parse_value(text.strip())
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key.strip(), value, "must be a number")
        fields[name] = float(value)
    return SurfaceModel(**fields), rest


def force_trial(policy, task: ft.ForceTrackingParams, steps: int, model=SurfaceModel()):  # noqa: B008
    """One deterministic run of ``policy`` (an ``armrl.policy`` force policy) on ``task``'s
    arm and surface in MuJoCo, stepped by the task's own rules (``ft.step`` on the MuJoCo
    plant); returns the metrics row (see the module docstring)."""
    from armrl.policy import ForceObservation
    from armrl.realtime.policy import RealtimePolicy, pack_observation

    controller = RealtimePolicy(policy)
    controller.reset()
    arm = MujocoArm(task.plant, model)
    plant = arm.interface()
    state, _ = ft.reset(task, plant=plant)
    reading = plant.observe(task.plant, state.plant).contact
    sums = np.zeros(4)
    reason = int(ft.TrialEnd.NONE)
    for _ in range(steps):
        obs = ForceObservation.from_reading(state.plant.q, state.plant.dq, reading)
        state, _, _, _, info = ft.step(task, state, controller.act(pack_observation(obs)), plant)
        reason = int(info.reason)
        if arm.diverged:  # no readings to judge; the step counts as lived (below)
            break
        reading = plant.observe(task.plant, state.plant).contact
        force, speed = float(info.force), float(info.speed)
        fd, vd = float(info.desired_force), float(info.desired_speed)
        sums += (1.0, abs(fd - force), abs(vd - speed), float(force >= task.contact_loss_threshold))
        if reason != ft.TrialEnd.NONE:
            break
    n = max(sums[0], 1.0)
    survival = (sums[0] + arm.diverged) * float(task.plant.dt)
    return np.array([survival, sums[1] / n, sums[2] / n, sums[3] / n, float(reason)])


def tracking_errors(policy, task, compensate: bool = True) -> np.ndarray:
    """One deterministic run of a tracking policy (``armrl.policy.tracking``) on ``task``'s
    plant in MuJoCo: e(k) = theta_d(k) - theta(k) [deg] per step, recorded before each step as
    ``armrl.policy.tracking.rollout`` does. ``compensate=False``: the controller alone."""
    from armrl.realtime.tracking import RealtimeTrackingPolicy

    controller = RealtimeTrackingPolicy(policy, compensate=compensate)
    controller.reset()
    arm = MujocoArm(task.plant)
    arm.reset(np.asarray(task.q0, float))
    theta_d = np.asarray(task.theta_d, float)
    errors = np.empty_like(theta_d)
    for k in range(theta_d.shape[0]):
        q = arm.q
        errors[k] = theta_d[k] - np.degrees(q)
        arm.step(controller.act(q, arm.dq))
    return errors


def file_arm_trial(setup, actor, task_cfg) -> np.ndarray:
    """A compensator trained on an arm from a file, judged in MuJoCo on the same file
    (``armrl.mujoco.arm.policy_trial``; the surface is armrl's law there, a table with mass
    a sprung body with MuJoCo's default ``SurfaceModel`` contact, so the ``mujoco.*``
    surface fields do not apply): the metrics row."""
    from armrl.mujoco.arm import MujocoArmPlant, policy_trial

    mj = MujocoArmPlant(task_cfg.arm.model, task_cfg.arm.tip, setup.task.task.plant)
    return policy_trial(mj, setup, actor)
