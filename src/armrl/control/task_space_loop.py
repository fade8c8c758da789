"""Closed loop of the task-space controller (``armrl.control.task_space``) on an arm read from
a file (``armrl.sim.arm_plant``): one ``lax.scan`` over control periods, each one controller
action (from the state at the start of the period and the force read there) held over one
``arm_plant.step``; and the trial's tracking errors.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.control import task_space as ts
from armrl.sim import arm_plant
from armrl.sim.plants import PlantState


class ArmTrace(NamedTuple):
    """Per-step record of a trial (leading axis: control period; the state after it)."""

    q: Array  #: [rad] joint angles
    tip: Array  #: [m] (steps, 3) tip position
    force: Array  #: [N] normal force F
    tangential_velocity: Array  #: [m/s] V = v . t
    path_error: Array  #: [m] the tip's distance from the path along b
    torque: Array  #: [N·m] the commanded torque over the period


def trial(
    params: ts.TaskSpaceParams,
    plant: arm_plant.ArmPlant,
    q0: Array,
    steps: int,
    posture: Array | None = None,
) -> ArmTrace:
    """``steps`` control periods from rest at ``q0`` [rad] (posture default: q0)."""
    state0 = arm_plant.initial_state(plant, q0)
    posture = state0.q if posture is None else jnp.asarray(posture, state0.q.dtype)

    def body(
        carry: tuple[PlantState, ts.TaskSpaceState], _: None
    ) -> tuple[tuple[PlantState, ts.TaskSpaceState], ArmTrace]:
        state, ctrl = carry
        force = arm_plant.true_force(plant, state)
        tau, ctrl = ts.act(
            params, ctrl, plant.arm, plant.surface, state.q, state.dq, force, posture
        )
        state = arm_plant.step(plant, state, tau)
        obs = arm_plant.observe(plant, state)
        e_path, _ = arm_plant.s3.path_frame(plant.surface, obs.tip)
        record = ArmTrace(
            state.q, obs.tip, obs.contact.force, obs.contact.tangential_velocity, e_path, tau
        )
        return (state, ctrl), record

    ctrl0 = ts.init(params)
    ctrl0 = jax.tree.map(lambda x: x.astype(state0.q.dtype), ctrl0)
    _, trace = jax.lax.scan(body, (state0, ctrl0), None, length=steps)
    return trace


class TrackingErrors(NamedTuple):
    force: float  #: [N] mean |F - Fd|
    speed: float  #: [m/s] mean |V - Vd|
    path: float  #: [m] mean |e| off the path
    contact_lost: bool  #: F = 0 at some step


def tracking_errors(
    params: ts.TaskSpaceParams, force: Array, speed: Array, path: Array, skip: int = 0
) -> TrackingErrors:
    """Mean errors over the steps from ``skip`` on (NumPy, for either plant's trace)."""
    force, speed, path = (np.asarray(x, float)[skip:] for x in (force, speed, path))
    return TrackingErrors(
        float(np.mean(np.abs(force - params.desired_force))),
        float(np.mean(np.abs(speed - params.desired_speed))),
        float(np.mean(np.abs(path))),
        bool(np.any(force <= 0.0)),
    )


def from_task(task, stiffness: float | None = None, dt: float = 1e-3):
    """The arm plant, start posture [rad] and controller set points of a force task's config
    (``armrl.config.ForceTask``) whose ``[task.arm]`` names a file (``model``, ``tip``,
    ``q0_deg``): ``surface = "line"`` is a table under the tip (push -z) with the path along
    +x (``direction = "cw"``: -x), ``"circle"``/``"bore"`` a bore about the vertical axis
    through the base (the tip pushing outward, away from the base) and ``"disc"`` the pipe
    there (pushing toward the base), both of ``radius``; stiffness, Fd, Vd and the surface's
    mass, damping and friction from the task (constant set points only)."""
    from armrl.errors import ConfigError
    from armrl.sim import arms
    from armrl.sim import surfaces3d as s3

    if task.arm.model is None:
        raise ConfigError("task.arm.model", None, "names no file: the paper's arm is TwoLinkPlant")
    for name in ("desired_force", "desired_speed"):
        if not isinstance(getattr(task, name), (int, float)):
            raise ConfigError(f"task.{name}", "a profile", "an arm from a file takes a number")
    contact = task.contact.model()
    arm = task.arm.file_arm()
    q0 = arm.qpos0 if task.arm.q0_deg is None else np.radians(np.asarray(task.arm.q0_deg))
    q0 = jnp.asarray(q0, jnp.result_type(float))
    tip = arms.tip_position(arm, q0)
    k = float(task.stiffness if stiffness is None else stiffness)
    fd, sign = float(task.desired_force), task.direction_sign
    if task.surface == "line":
        surface = s3.place_plane(tip, stiffness=k, desired_force=fd, direction=sign)
    else:
        side = -1.0 if task.surface == "disc" else 1.0
        outward = jnp.asarray([tip[0], tip[1], 0.0])
        surface = s3.place_cylinder(
            tip,
            push=side * outward,
            radius=task.radius,
            stiffness=k,
            desired_force=fd,
            side=side,
            direction=sign,
        )
    params = ts.TaskSpaceParams(
        desired_force=fd, desired_speed=float(task.desired_speed) / 100.0, dt=dt
    )
    return arm_plant.ArmPlant(arm, surface, contact, dt=dt), q0, params
