"""A force policy trained on an arm from a file, one 1 ms step at a time, in JAX.

A run on an arm from a file (``[task.arm] model = PATH``) leaves a TD compensator on the
task-space force/motion controller (``armrl.control.task_space``; with ``base = "none"`` its
servo layer ``ServoParams``, no force or speed loop): every control block of
``period_steps`` physics steps the actor reads the inputs of ``armrl.tasks.force_features`` in
the contact frame and returns a tip force a = (a_n, a_t) [N], held over the block; every step
the joint torques are

    tau = ts.act(q, dq, F) + J^T (a_n n + a_t t)                     [N·m]

with n, t the contact frame at the tip (``armrl.sim.surfaces3d.contact_frame``). ``step`` is
that rule per step, from the joint angles q [rad], rates dq [rad/s] and the sensed normal
force F [N]: the training engine's blocks (``armrl.tasks.force_blocks``) and
``armrl.mujoco.arm.policy_trial`` run the same pieces (tests/realtime/test_realtime_arm.py
holds it equal to the engine's blocks on the plant). ``model_terms`` are the arm model's
quantities a real-time loop reads from the robot (``armrl.realtime.arm``), here from
``armrl.sim.arms``.

The loop's state (``ArmPolicyState``): the step count k, the held action, ∫eF dt (eF = Fd - F,
F read at each step after the first), F at the last decision (for dF/dt) and the task-space
controller's two integrals.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.control import task_space as ts
from armrl.learn import td
from armrl.learn.networks import MLPParams
from armrl.sim import arms
from armrl.sim import surfaces3d as s3
from armrl.tasks import force_features as ff


class ArmPolicySpec(NamedTuple):
    """The static part (hashable)."""

    period_steps: int  #: [-] physics steps per learner decision
    dt: float  #: [s] physics step
    desired_force: float  #: [N] Fd
    desired_speed: float  #: [cm/s] Vd
    action_scale: tuple[float, ...]  #: [N] a_max per output (along n, t)
    options: ff.FeatureOptions  #: the learner's inputs (contact frame)
    base: ts.TaskSpaceParams  #: the task-space controller under the learner


class ArmPolicyModel(NamedTuple):
    """The arrays: the arm, the surface and the posture the controller holds."""

    arm: arms.Arm
    surface: s3.Surface3D
    posture: Array  #: [rad] (n,) the reset angles q0


class ArmPolicyState(NamedTuple):
    k: Array  #: int32 physics steps since the start
    action: Array  #: [N] (2,) the learner's tip force held over the block
    force_error_integral: Array  #: [N·s] ∫(Fd - F) dt since the start
    decision_force: Array  #: [N] F at the last decision (for dF/dt)
    base: ts.TaskSpaceState  #: the task-space controller's integrals


class ModelTerms(NamedTuple):
    """What the arm's model gives at (q, dq): what a robot's model interface reads out."""

    tip: Array  #: [m] (3,) tip position p
    tool_axis: Array  #: [-] (3,) the tip body's z axis a
    jacobian: Array  #: [m] (3, n) translational tip Jacobian J
    rotational_jacobian: Array  #: [-] (3, n) the tip body's rotational Jacobian J_w
    bias: Array  #: [N·m] (n,) c(q, dq) + g(q)


def init_state(spec: ArmPolicySpec) -> ArmPolicyState:
    zero = jnp.zeros(())
    return ArmPolicyState(
        jnp.zeros((), jnp.int32),
        jnp.zeros(len(spec.action_scale)),
        zero,
        zero,
        ts.init(spec.base),
    )


def model_terms(arm: arms.Arm, q: Array, dq: Array) -> ModelTerms:
    """p, a, J, J_w (``armrl.control.task_space.tool_frame``) and c + g at (q, dq)."""
    tip = arms.tip_position(arm, q)
    jac = arms.tip_jacobian(arm, q)
    rot, jac_w = ts.tool_frame(arm, q, jac, tip)
    return ModelTerms(tip, rot[..., 2], jac, jac_w, arms.bias_torques(arm, q, dq))


def features(
    spec: ArmPolicySpec, model: ArmPolicyModel, state: ArmPolicyState, q, dq, force
) -> Array:
    """The learner's inputs at this step (what ``step`` feeds the actor at a decision)."""
    integral = _integral(spec, state, force)
    return _features(spec, model, state, q, dq, force, integral)


def _integral(spec: ArmPolicySpec, state: ArmPolicyState, force) -> Array:
    return state.force_error_integral + jnp.where(
        state.k > 0, spec.dt * (spec.desired_force - force), 0.0
    )


def _features(spec, model, state, q, dq, force, integral) -> Array:
    p = arms.tip_position(model.arm, q)
    v = arms.tip_jacobian(model.arm, q) @ dq
    _, n, t = s3.contact_frame(model.surface, p)
    block = spec.period_steps * spec.dt
    m = ff.Measurements(
        desired_force=jnp.asarray(spec.desired_force),
        desired_speed=jnp.asarray(spec.desired_speed),
        force=force,
        tangential_velocity=jnp.sum(v * t),
        q=q,
        q0=model.posture,
        dq=dq,
        force_error_integral=integral,
        force_rate=jnp.where(state.k > 0, (force - state.decision_force) / block, 0.0),
        time=state.k * spec.dt,
        desired_force_ahead=jnp.asarray(spec.desired_force),
        desired_speed_ahead=jnp.asarray(spec.desired_speed),
        normal_velocity=jnp.sum(v * n),
    )
    return ff.features(jnp, m, spec.options)


def step(
    spec: ArmPolicySpec,
    model: ArmPolicyModel,
    weights: MLPParams,
    state: ArmPolicyState,
    q: Array,
    dq: Array,
    force: Array,
) -> tuple[Array, ArmPolicyState]:
    """One physics step: ``(tau [N·m] (n,), state)`` (the module docstring's rule)."""
    integral = _integral(spec, state, force)
    decide = state.k % spec.period_steps == 0
    x = _features(spec, model, state, q, dq, force, integral)
    mu = td.policy_mean(td.TDConfig(action_scale=spec.action_scale), weights, x)
    action = jnp.where(decide, mu, state.action)
    p = arms.tip_position(model.arm, q)
    _, n, t = s3.contact_frame(model.surface, p)
    tip_force = action[0] * n + action[1] * t
    tau, base = ts.act(spec.base, state.base, model.arm, model.surface, q, dq, force, model.posture)
    tau = tau + arms.tip_jacobian(model.arm, q).T @ tip_force
    return tau, ArmPolicyState(
        state.k + 1, action, integral, jnp.where(decide, force, state.decision_force), base
    )


def is_file_arm(header: dict[str, Any]) -> bool:
    """Whether a policy header's arm is a file (its path and sha256)."""
    return "sha256" in header.get("arm", {})


def from_header(header: dict[str, Any], model: str | None = None):
    """``(spec, model)`` of a policy trained on an arm from a file, from its header, on the
    arm file ``model`` (none: the header's); a ``ConfigError`` naming ``task.arm.model``
    unless that file is the trained one (joint count and sha256) or the policy is no TD
    policy on a file arm."""
    from armrl.errors import ConfigError
    from armrl.train import evaluate as ev

    if not is_file_arm(header):
        raise ConfigError("policy", header.get("kind"), "was trained on the paper's arm, no file")
    if header.get("kind") != "td-force":
        raise ConfigError("policy", header.get("kind"), "an arm file's policy is td-force")
    if model is not None:  # the file first: another arm's task would fail on its own fields
        from armrl.policy.header import check_file_arm

        check_file_arm(header["arm"], model, header["arm"]["joints"])
    overrides = [] if model is None else [f"arm.model={model}"]
    task_cfg = ev.task_config(header, overrides)
    setup = ev.file_arm_setup(header, task_cfg)
    bt = setup.task
    task = bt.task
    spec = ArmPolicySpec(
        period_steps=int(setup.period_steps),
        dt=float(task.plant.dt),
        desired_force=float(task.desired_force),
        desired_speed=float(task.desired_speed),
        action_scale=tuple(float(a) for a in setup.learner.action_scale),
        options=ff.options_of(bt),
        base=bt.base,
    )
    posture = jnp.asarray(task.q0, jnp.result_type(float))
    return spec, ArmPolicyModel(task.plant.arm, task.plant.surface, posture)
