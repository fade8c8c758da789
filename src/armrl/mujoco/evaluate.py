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


def _end_code(plant, arm: MujocoArm) -> int:
    q, dq = arm.q, arm.dq
    if not (np.isfinite(q).all() and np.isfinite(dq).all()):
        return int(ft.TrialEnd.NON_FINITE)
    if np.any(q < np.asarray(plant.q_lower)) or np.any(q > np.asarray(plant.q_upper)):
        return int(ft.TrialEnd.JOINT_LIMIT)
    reach = float(np.linalg.norm(arm.tip()))
    if not plant.reach_min <= reach <= plant.reach_max:
        return int(ft.TrialEnd.WORKSPACE)
    return int(ft.TrialEnd.NONE)


def judge_step(
    task: ft.ForceTrackingParams, arm: MujocoArm, reading, out_of_contact: float, set_points=None
):
    """armrl's rules after one MuJoCo step (``armrl.tasks.force_tracking.step``): eq. 17's cost
    r, the time out of contact [s], and the ``TrialEnd`` code (a plant failure, then contact
    loss, then r = 1). ``set_points``: (Fd [N], Vd [cm/s]) at this step (none: the task's
    constants)."""
    fd, vd = (task.desired_force, task.desired_speed) if set_points is None else set_points
    speed = 100.0 * reading.tangential_velocity
    error = abs(fd - reading.force) + abs(vd - speed) / 5.0
    cost = min(1.0, 0.5 * error)
    below = reading.force < task.contact_loss_threshold
    out_of_contact = out_of_contact + float(task.plant.dt) if below else 0.0
    reason = _end_code(task.plant, arm)
    if reason == ft.TrialEnd.NONE and out_of_contact > task.contact_loss_grace:
        reason = int(ft.TrialEnd.CONTACT_LOSS)
    if reason == ft.TrialEnd.NONE and cost >= task.failure_cost:
        reason = int(ft.TrialEnd.REINFORCEMENT)
    return cost, out_of_contact, reason


def force_trial(policy, task: ft.ForceTrackingParams, steps: int, model=SurfaceModel()):  # noqa: B008
    """One deterministic run of ``policy`` (an ``armrl.policy`` force policy) on ``task``'s
    arm and surface in MuJoCo; returns the metrics row (see the module docstring)."""
    from armrl.policy import ForceObservation
    from armrl.realtime.policy import RealtimePolicy, pack_observation

    plant = task.plant
    controller = RealtimePolicy(policy)
    controller.reset()
    arm = MujocoArm(plant, model)
    arm.reset(np.asarray(task.q0, float))
    dt = float(plant.dt)
    reading = arm.reading()
    sums = np.zeros(4)
    out_of_contact, reason = 0.0, int(ft.TrialEnd.NONE)
    # Fd(t) and Vd(t) after each step, computed once (the task's profiles where it has them)
    now = ft.at_time(task, dt * np.arange(1, steps + 1))
    fds = np.broadcast_to(np.asarray(now.desired_force, float), (steps,))
    vds = np.broadcast_to(np.asarray(now.desired_speed, float), (steps,))
    for k in range(steps):
        obs = ForceObservation.from_reading(arm.q, arm.dq, reading)
        arm.step(controller.act(pack_observation(obs)))
        if arm.diverged:  # no readings to judge; the step counts as lived (below)
            reason = int(ft.TrialEnd.NON_FINITE)
            break
        reading = arm.reading()
        fd, vd = float(fds[k]), float(vds[k])
        _, out_of_contact, reason = judge_step(task, arm, reading, out_of_contact, (fd, vd))
        force, speed = reading.force, 100.0 * reading.tangential_velocity
        sums += (1.0, abs(fd - force), abs(vd - speed), float(force >= task.contact_loss_threshold))
        if reason != ft.TrialEnd.NONE:
            break
    n = max(sums[0], 1.0)
    survival = (sums[0] + arm.diverged) * dt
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
