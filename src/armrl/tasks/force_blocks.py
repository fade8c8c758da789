"""Force tracking at a control period over the 1 ms physics (armrl mode; docs/paper-readings.md,
"What made learning work").

Description
    The task of ``armrl.tasks.force_tracking`` (same plant, surface, eq. 17 and end rules), but
    the learner acts once per control *block* of ``period_steps`` physics steps and its torque is
    held (zero-order hold). An optional conventional force controller
    (``armrl.control.force``, through J^T) runs inside the block at every 1 ms step, so the
    action is a compensator torque added to it (the hybrid of the paper's own conclusion).

Action
    Joint torque [N·m], shape (2,), held for the block; the caller scales it (``torque_scale``).

    idx   quantity                             scaling
    ====  ===================================  =========================
    0     force error eF = Fd - F              N
    1     velocity error (Vd - V) / 5          (cm/s)/5
    2, 3  theta - theta0                       / 0.5 rad
    4, 5  dtheta                               / 0.3 rad/s
    6     ∫eF dt over the trial                / 0.5 N·s, clipped to ±5
    7     dF/dt over the last block            / force_rate_scale (20 N/s), ±5
                                               (or asinh of that, ``force_rate_asinh``)
    8     only with ``time_feature`` > 0:      exp(-t / time_feature), t [s]
          the time since the trial's start
    +4    only with ``set_point_lookahead``    Fd - 1, Fd(t + h) - Fd(t) [N],
          h > 0: the set points and their      (Vd - 5) / 5, (Vd(t + h) - Vd(t)) / 5
          change over the next h seconds       [cm/s]
    ====  ===================================  =========================
=======
Features
    ``armrl.tasks.force_features``: the table of named inputs (8 to 13: the inputs of
    docs/paper-readings.md, "Force tracking, model-free", plus dF/dt, ∫eF, optionally the time
    and the set points), its options fields of ``BlockTask``.

Set points
    Fd and Vd are constants or ``armrl.tasks.profile`` profiles of the time in the trial; every
    error above, the cost and the conventional controller use their values at each 1 ms step.

Cost of a block
    The mean of eq. (17)'s r over the block's steps, a step after a failure counting r = 1.

Termination
    As the per-step task (r = 1, contact loss where on, plant failure); the block stops at the
    failing step and the state freezes there.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.control import force as force_control
from armrl.control import task_space as ts
from armrl.errors import ConfigError
from armrl.sim import arm_plant, plants
from armrl.sim.surfaces import ContactReading
from armrl.tasks import force_features as ff
from armrl.tasks import force_tracking as ft

N_FEATURES = ff.n_features()  #: the input size with the default options


def n_features(
    time_feature: float = 0.0,
    set_point_lookahead: float = 0.0,
    contact_frame: bool = False,
    speed_integral: bool = False,
) -> int:
    """The learner's input size (``armrl.tasks.force_features.n_features``)."""
    return ff.n_features(
        ff.FeatureOptions(
            time_feature=time_feature,
            set_point_lookahead=set_point_lookahead,
            contact_frame=contact_frame,
            speed_integral=speed_integral,
        )
    )


class BlockTask(NamedTuple):
    """A block task; on an arm from a file (``task.plant`` an ``armrl.sim.arm_plant.ArmPlant``)
    the conventional controller is the task-space one (``armrl.control.task_space``, its
    posture the reset angles) and the action a tip force (``tip_force_action``)."""

    task: ft.ForceTrackingParams
    #: conventional controller, or none
    base: force_control.ForceControlParams | ts.TaskSpaceParams | None = None
    force_rate_scale: float = 20.0  #: [N/s] dF/dt feature scaling
    tip_force_action: bool = False  #: the action is a tip force [N] (along n, t) through J^T
    force_rate_asinh: bool = False  #: dF/dt feature asinh(dF/dt / scale): fine near 0, log past it
    time_feature: float = 0.0  #: [s] > 0: a 9th input exp(-t / this), t the time in the trial
    set_point_lookahead: float = 0.0  #: [s] > 0: Fd, Vd and their change over this horizon
    contact_frame: bool = False  #: the inputs in the contact frame (``force_features``)
    #: the action schedules the conventional controller's force-loop gains
    #: (``armrl.control.force.scheduled``) in place of adding a torque
    gain_action: bool = False
    #: the input ∫(Vd - V) dt (``force_features``; the state keeps it only where set)
    speed_integral: bool = False


class BlockState(NamedTuple):
    task: ft.TaskState
    base: force_control.ForceControlState  #: the conventional controller's integrals
    reading: ContactReading  #: contact at the current state
    force_error_integral: Array  #: [N·s] ∫eF dt since the reset (a learner feature)
    block_start_force: Array  #: [N] F at the start of the last block (for dF/dt)
    #: [cm] ∫(Vd - V) dt since the reset (a learner feature; None without ``speed_integral``)
    speed_error_integral: Array | None = None


class BlockInfo(NamedTuple):
    abs_force_error: Array  #: [N] mean |Fd - F| over the block's live steps
    abs_speed_error: Array  #: [cm/s] mean |Vd - V| over the block's live steps
    contact: Array  #: [-] fraction of live steps with F >= the contact threshold
    live_steps: Array  #: [-] physics steps before the failure (the block length if none)
    reason: Array  #: int32 ``TrialEnd`` code (NONE while running)
    force: Array  #: [N] F at the end of the block
    speed: Array  #: [cm/s] V at the end of the block


def block_task(
    base: str,
    task: ft.ForceTrackingParams,
    force_rate_scale: float = 20.0,
    tip_force_action: bool = False,
    force_rate_asinh: bool = False,
    time_feature: float = 0.0,
    set_point_lookahead: float = 0.0,
    contact_frame: bool = False,
    gain_action: bool = False,
    base_gains: dict[str, float] | None = None,
    speed_integral: bool = False,
) -> BlockTask:
    """The block task of ``task`` under the conventional controller ``base``
    (``base_controller``), as the training engine and the Gymnasium envs run it: on an arm from
    a file (``is_file_arm``) the action a tip force along n and t and the inputs in the contact
    frame, whatever the options say (on the paper's arm, the inputs there with
    ``contact_frame``); ``gain_action``: the action schedules the damped PID's force-loop gains
    (the paper's arm, ``base`` "pi" or "pid"); ``base_gains``: that controller's gains where
    not its design's (``ForceControlParams`` field names)."""
    if gain_action and (base not in ("pi", "pid") or tip_force_action or is_file_arm(task)):
        raise ConfigError(
            "gain_action",
            True,
            "schedules the gains of base = pi or pid on the paper's arm, "
            "with joint-torque actions off (tip_force_action = false)",
        )
    if base_gains and (base not in ("pi", "pid") or is_file_arm(task)):
        raise ConfigError(
            "base_gains", base_gains, "sets the gains of base = pi or pid on the paper's arm"
        )
    file_arm = is_file_arm(task)
    if speed_integral and file_arm:
        raise ConfigError(
            "speed_integral", True, "is an input of the paper's arm's policies, not a file arm's"
        )
    controller = base_controller(base, task)
    if base_gains:
        controller = controller._replace(**base_gains)
    return BlockTask(
        task,
        controller,
        force_rate_scale,
        tip_force_action or file_arm,
        force_rate_asinh,
        time_feature,
        set_point_lookahead,
        contact_frame=file_arm or contact_frame,
        gain_action=gain_action,
        speed_integral=speed_integral,
    )


def reset(
    bt: BlockTask, plant: plants.PlantInterface = plants.SIMULATED, key: Array | None = None
) -> tuple[BlockState, Array]:
    """The paper's reset (theta = theta0 at rest); integrals and the controller state zeroed;
    ``key`` starts the plant's sensor and actuator noise (``ft.reset``)."""
    xp = plant.xp
    task_state, _ = ft.reset(bt.task, key, plant=plant)
    reading = plant.observe(bt.task.plant, task_state.plant).contact
    zero = xp.zeros(())
    state = BlockState(
        task_state,
        force_control.ForceControlState(zero, zero),
        reading,
        zero,
        reading.force,
        zero if bt.speed_integral else None,
    )
    return state, features(bt, state, 1.0, xp)


def features(bt: BlockTask, state: BlockState, block_seconds: float, xp=jnp) -> Array:
    """The normalised learner inputs (``armrl.tasks.force_features``) of a block state."""
    options = ff.options_of(bt)
    t = plants.elapsed(bt.task.plant, state.task.plant)
    p = ft.at_time(bt.task, t, xp)
    r = state.reading
    ahead = p
    if ff.uses_set_points_ahead(options):
        ahead = ft.at_time(bt.task, t + bt.set_point_lookahead, xp)
    m = ff.Measurements(
        desired_force=p.desired_force,
        desired_speed=p.desired_speed,
        force=r.force,
        tangential_velocity=r.tangential_velocity,
        q=state.task.plant.q,
        q0=xp.asarray(p.q0),
        dq=state.task.plant.dq,
        force_error_integral=state.force_error_integral,
        force_rate=(r.force - state.block_start_force) / block_seconds,
        time=t,
        desired_force_ahead=ahead.desired_force,
        desired_speed_ahead=ahead.desired_speed,
        normal_velocity=r.normal_velocity,
        speed_error_integral=state.speed_error_integral,
    )
    return ff.features(xp, m, options)


def _physics_step(bt: BlockTask, state: BlockState, torque: Array, plant: plants.PlantInterface):
    xp = plant.xp
    p = bt.task
    profiled = p.force_profile is not None or p.speed_profile is not None
    base = state.base
    jac = None
    if bt.tip_force_action or bt.base is not None:
        jac = plant.jacobian(p.plant, state.task.plant)
    if bt.tip_force_action:
        r = state.reading
        tip = torque[..., :1] * r.normal + torque[..., 1:2] * r.tangent
        tau = xp.einsum("...ji,...j->...i", jac, tip)
    elif bt.gain_action:
        tau = xp.zeros_like(torque)
    else:
        tau = torque
    if bt.base is not None:
        set_points = bt.base
        if profiled:
            before = ft.at_time(p, plants.elapsed(p.plant, state.task.plant), xp)
            set_points = bt.base._replace(
                desired_force=before.desired_force, desired_speed=before.desired_speed / 100.0
            )
        if isinstance(bt.base, force_control.ForceControlParams):
            set_points = force_control.ramped(
                set_points, plants.elapsed(p.plant, state.task.plant), xp
            )
        if bt.gain_action:
            set_points = force_control.scheduled(set_points, torque, xp)
        if isinstance(bt.base, ts.TaskSpaceParams):
            extra, base = _task_space(set_points, state, p, xp)
        else:
            extra, base = force_control.update(set_points, state.base, state.reading, jac, xp)
        tau = tau + extra
    plant_state = plant.step(p.plant, state.task.plant, tau)
    if profiled:
        p = ft.at_time(p, plants.elapsed(p.plant, plant_state), xp)
    obs = plant.observe(p.plant, plant_state)
    reading = obs.contact
    speed = 100.0 * reading.tangential_velocity
    cost = ft.reinforcement(p, reading.force, speed, xp)
    out = ft.out_of_contact(p, reading.force, state.task.out_of_contact, xp)
    reason = ft.end_reason(p, cost, out, obs.failure, xp)
    cost = xp.where(xp.isfinite(cost), cost, 1.0)
    speed_integral = state.speed_error_integral
    if speed_integral is not None:
        speed_integral = speed_integral + p.plant.dt * (p.desired_speed - speed)
    new = BlockState(
        ft.TaskState(plant_state, out),
        base,
        reading,
        state.force_error_integral + p.plant.dt * (p.desired_force - reading.force),
        state.block_start_force,
        speed_integral,
    )
    # The metrics judge the true force; the learner and the controller see the sensor's.
    force = reading.force if obs.true_force is None else obs.true_force
    return new, cost, reason, force, speed, p.desired_force, p.desired_speed


#: ``ts.act`` compiled once, for a host plant (``armrl.mujoco``) that steps in a Python loop
_host_act = jax.jit(ts.act)


def _task_space(params: ts.TaskSpaceParams, state: BlockState, task: ft.ForceTrackingParams, xp):
    """The task-space controller's torque on a file arm (posture: the reset angles) from the
    sensed normal force, its integrals kept in the block state's ``base``; on a host plant
    (``xp`` NumPy) the compiled ``ts.act``, its torque NumPy."""
    plant_state = state.task.plant
    ctrl = ts.TaskSpaceState(*state.base)
    act = ts.act if xp is jnp else _host_act
    tau, ctrl = act(
        params,
        ctrl,
        task.plant.arm,
        task.plant.surface,
        plant_state.q,
        plant_state.dq,
        state.reading.force,
        xp.asarray(task.q0, plant_state.q.dtype),
    )
    if xp is not jnp:
        tau = xp.asarray(tau)  # the integrals stay on the device, as the next call takes them
    return tau, force_control.ForceControlState(*ctrl)


def _step_sums(xp, threshold, cost, force, speed, fd, vd):
    """A live step's row of the block sums: r, |eF|, |eV|, in contact, 1 (a step after the
    failure adds ``_DEAD``: r = 1)."""
    e_force = xp.abs(fd - force)
    e_speed = xp.abs(vd - speed)
    in_contact = xp.asarray(force >= threshold).astype(e_force.dtype)
    return xp.stack([cost, e_force, e_speed, in_contact, xp.ones_like(cost)])


_DEAD = (1.0, 0.0, 0.0, 0.0, 0.0)


def step(
    bt: BlockTask,
    state: BlockState,
    torque: Array,
    period_steps: int,
    plant: plants.PlantInterface = plants.SIMULATED,
) -> tuple[BlockState, Array, Array, Array, BlockInfo]:
    """One control block: ``(state, features, block cost, failed, info)``.

    ``period_steps`` (static) physics steps with ``torque`` [N·m] held; the state stops changing
    at the first failing step and the steps after it cost 1. On armrl's plants a ``lax.scan``;
    on a host plant (NumPy, ``armrl.mujoco``) the same step in a Python loop, which stops
    stepping the plant at the failure.
    """
    xp = plant.xp
    p = bt.task
    start_force = state.reading.force
    threshold = p.contact_loss_threshold

    if xp is jnp:

        def body(carry, _):
            s, reason, sums = carry
            new, cost, new_reason, force, speed, fd, vd = _physics_step(bt, s, torque, plant)
            live = reason == ft.TrialEnd.NONE
            s = jax.tree.map(lambda a, b: jnp.where(live, a, b), new, s)
            add = _step_sums(jnp, threshold, cost, force, speed, fd, vd)
            sums = sums + jnp.where(live, add, jnp.array(_DEAD))
            reason = jnp.where(live, new_reason, reason)
            return (s, reason, sums), None

        init = (state, jnp.asarray(ft.TrialEnd.NONE, jnp.int32), jnp.zeros(5))
        (state, reason, sums), _ = jax.lax.scan(body, init, None, length=period_steps)
    else:
        reason, sums = int(ft.TrialEnd.NONE), xp.zeros(5)
        for _ in range(period_steps):
            if reason != ft.TrialEnd.NONE:
                sums = sums + xp.asarray(_DEAD)
                continue
            state, cost, reason, force, speed, fd, vd = _physics_step(bt, state, torque, plant)
            reason = int(reason)
            sums = sums + _step_sums(xp, threshold, cost, force, speed, fd, vd)
        reason = xp.asarray(reason, xp.int32)
    live = xp.maximum(sums[4], 1.0)
    seconds = period_steps * p.plant.dt
    state = state._replace(block_start_force=start_force)
    info = BlockInfo(
        sums[1] / live,
        sums[2] / live,
        sums[3] / live,
        sums[4],
        reason,
        state.reading.force,
        100.0 * state.reading.tangential_velocity,
    )
    return state, features(bt, state, seconds, xp), sums[0] / period_steps, reason != 0, info


BASES = ("none", "pi", "pid")


#: [N·m/rad, N·m·s/rad] the task-space controller's posture gains on an arm from a file. The
#: damping torque is held over the 1 ms period, so it is stable on a joint of inertia M_jj only
#: while kd dt / M_jj < 2: the UR5e's wrist 3 (M_66 = 2.6e-4 kg·m²) spins past its range in
#: 0.33 s at the default kd = 2 (a ratio of 7.7); kd = 0.2 gives 0.78.
FILE_ARM_POSTURE = (1.0, 0.2)


def is_file_arm(task: ft.ForceTrackingParams) -> bool:
    """Whether the task's plant is an arm from a file (``armrl.sim.arm_plant.ArmPlant``)."""
    return isinstance(task.plant, arm_plant.ArmPlant)


def plant_interface(task: ft.ForceTrackingParams) -> plants.PlantInterface:
    """The ``PlantInterface`` armrl simulates the task's plant with: the file arm's
    (``arm_plant.INTERFACE``) or the paper arm's (``plants.SIMULATED``)."""
    return arm_plant.INTERFACE if is_file_arm(task) else plants.SIMULATED


def base_controller(
    base: str, task: ft.ForceTrackingParams | None = None
) -> force_control.ForceControlParams | None:
    """``none``; ``pid``: the damped design (docs/paper-readings.md, "Force tracking,
    conventional"); ``pi``: its PI-only variant (no -80 v_n); its set points the ``task``'s
    Fd(0), Vd(0) where given (a profile's are read each step). On an arm from a file the
    task-space controller (``armrl.control.task_space``, ``pi``: no -kd_n v_n; ``none``: its
    servo layer ``ServoParams``, gravity compensation and posture without a force or speed
    loop: the learner presses and drives alone)."""
    if task is not None and is_file_arm(task):
        if base not in BASES:
            raise ValueError(f"base: {base!r} is not one of {', '.join(BASES)}")
        params = (ts.ServoParams if base == "none" else ts.TaskSpaceParams)(
            desired_force=task.desired_force,
            desired_speed=task.desired_speed / 100.0,
            kp_posture=FILE_ARM_POSTURE[0],
            kd_posture=FILE_ARM_POSTURE[1],
            dt=task.plant.dt,
        )
        return params._replace(kd_normal=0.0) if base == "pi" else params
    if base == "none":
        return None
    if base == "pid":
        params = force_control.ForceControlParams()
    elif base == "pi":
        params = force_control.ForceControlParams(kd_normal=0.0, ki_force=0.5)
    else:
        raise ValueError(f"base: {base!r} is not one of {', '.join(BASES)}")
    if task is not None:
        params = params._replace(
            desired_force=task.desired_force, desired_speed=task.desired_speed / 100.0
        )
    return params
