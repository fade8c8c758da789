"""A conventional task-space force/motion controller for a serial arm of n joints
(``armrl.sim.arms``) on a 3D surface (``armrl.sim.surfaces3d``), through J^T.

The controller knows the arm's model (to compute the tip's position p, velocity v = J dq and the
gravity and Coriolis torques) and the surface's geometry (its frame n, t, b = n x t at the tip
and the path), not the surface's stiffness; it reads the normal force F from a force sensor.
With eF = Fd - F [N], eV = Vd - v . t [m/s] and e the tip's distance from the path along b
(``surfaces3d.path_frame``), it commands the tip force

    fn = Fd + kp_f eF + ki_f ∫eF dt - kd_n (v . n)         (press along n)
    ft = kp_v eV + ki_v ∫eV dt                              (travel along t at Vd)
    fb = kp_b e - kd_b (v . b)                              (stay on the path)
    f  = fn n + ft t + fb b

(fn and ft: ``armrl.control.force.push_and_drive``, the planar controller's law; both zero in
the servo layer ``ServoParams``) and the joint
torques

    tau = J^T f + J_w^T m + c(q, dq) + g(q) + (I - J_a^T J_a^+T) tau_p

    c + g   = arms.bias_torques(arm, q, dq)                 (gravity and Coriolis from the model)
    m       = kp_o (a x a_d) - kd_o P w                     (orientation, arms of >= 6 joints)
    tau_p   = kp_q (q_p - q) - kd_q dq                      (posture, in the null space)

Orientation: on an arm of six or more joints the tool axis a (the tip body's z axis) is turned
toward a_d: the push direction n on a plane or a sphere (the tool perpendicular to the face),
the axis on a cylinder (the tool along the bore or pipe, its side on the wall; the sense of
the axis nearer a). The rotation about a is left free: ``w = J_w dq`` is the tip body's
angular velocity and P = I - a a^T, so the moment m acts only across a. J_w is the tip body's
rotational Jacobian, from the translational Jacobians of three points of the tip body
(``arms.tip_jacobian`` with the tip moved by a unit along each body axis r_i): v_i - v = w x r_i,
so J_w = ½ sum_i [r_i]x (J_i - J). On fewer joints there is no orientation term (a planar arm
cannot hold one while it moves on a path).

Posture: J_a stacks the rows the task uses (J; and P J_w with orientation), J_a^+ = J_a^T
(J_a J_a^T + lambda² I)^-1 its damped pseudo-inverse, so the posture torque acts in the
(kinematic) null space of the task: it keeps the redundant joints near ``q_p`` without
pushing on the surface. Parameters are defaults chosen for a stiff table (k = 5 kN/m, Fd = 10 N,
Vd = 5 cm/s) at 1 ms; tests/control/test_task_space.py measures them on the shipped arms.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from armrl.control import force as force_control
from armrl.sim import arms
from armrl.sim import surfaces3d as s3


class TaskSpaceParams(NamedTuple):
    desired_force: float = 10.0  #: [N] Fd
    desired_speed: float = 0.05  #: [m/s] Vd along the path
    kp_force: float = 0.5  #: [-] proportional gain on the force error
    ki_force: float = 30.0  #: [1/s] integral gain on the force error
    kd_normal: float = 150.0  #: [N·s/m] damping on the normal tip velocity
    kp_speed: float = 300.0  #: [N·s/m] proportional gain on the speed error
    ki_speed: float = 1000.0  #: [N/m] integral gain on the speed error
    kp_path: float = 2000.0  #: [N/m] stiffness toward the path, along b
    kd_path: float = 100.0  #: [N·s/m] damping along b
    kp_orient: float = 5.0  #: [N·m/rad] stiffness turning the tool axis toward a_d
    kd_orient: float = 1.0  #: [N·m·s/rad] angular damping across the tool axis
    kp_posture: float = 10.0  #: [N·m/rad] posture stiffness (null space)
    kd_posture: float = 2.0  #: [N·m·s/rad] posture damping (null space)
    damping_ls: float = 0.01  #: [m] lambda of the damped pseudo-inverse
    dt: float = 1e-3  #: [s] control period


class ServoParams(TaskSpaceParams):
    """The task-space controller without its force and speed loops (fn = ft = 0): gravity and
    Coriolis compensation, the path hold along b, orientation and posture, what a robot's own
    servo layer gives a learner that presses and drives by itself (``base = "none"`` on an arm
    from a file). Its set points and force and speed gains are not read."""

    __slots__ = ()


class TaskSpaceState(NamedTuple):
    force_error_integral: Array  #: [N·s] ∫eF dt
    speed_error_integral: Array  #: [m] ∫eV dt


def init(params: TaskSpaceParams, batch_shape: tuple[int, ...] = ()) -> TaskSpaceState:
    del params
    zero = jnp.zeros(batch_shape, jnp.result_type(float))
    return TaskSpaceState(zero, zero)


#: Arms with at least this many joints get the orientation term.
ORIENTATION_JOINTS = 6


def _skew(r: Array) -> Array:
    zero = jnp.zeros_like(r[..., 0])
    return jnp.stack(
        [
            jnp.stack([zero, -r[..., 2], r[..., 1]], -1),
            jnp.stack([r[..., 2], zero, -r[..., 0]], -1),
            jnp.stack([-r[..., 1], r[..., 0], zero], -1),
        ],
        -2,
    )


def tool_frame(arm: arms.Arm, q: Array, jac: Array, tip: Array) -> tuple[Array, Array]:
    """The tip body's axes as columns R [-] (..., 3, 3) and its rotational Jacobian J_w
    (..., 3, n) (the module docstring)."""
    rows, cols = [], []
    for axis in jnp.eye(3, dtype=jac.dtype):
        moved = arm._replace(tip_offset=jnp.asarray(arm.tip_offset, jac.dtype) + axis)
        rows.append(arms.tip_position(moved, q) - tip)
        cols.append(arms.tip_jacobian(moved, q) - jac)
    jac_w = 0.5 * sum(_skew(r) @ d for r, d in zip(rows, cols, strict=True))
    return jnp.stack(rows, -1), jac_w


def act(
    params: TaskSpaceParams,
    state: TaskSpaceState,
    arm: arms.Arm,
    surface: s3.Surface3D,
    q: Array,
    dq: Array,
    force: Array,
    posture: Array,
) -> tuple[Array, TaskSpaceState]:
    """One control period: joint torques [N·m] from the joint state (q, dq) [rad, rad/s], the
    sensed normal force ``force`` [N] and the posture ``posture`` [rad] (the equations of the
    module docstring)."""
    p = arms.tip_position(arm, q)
    jac = arms.tip_jacobian(arm, q)
    v = jnp.einsum("...ij,...j->...i", jac, dq)
    _, n, t = s3.contact_frame(surface, p)
    e_path, b = s3.path_frame(surface, p)
    if isinstance(params, ServoParams):
        f_n = f_t = jnp.zeros_like(jnp.asarray(force, v.dtype))
    else:
        f_n, f_t, state = force_control.push_and_drive(
            params, state, force, jnp.sum(v * t, -1), jnp.sum(v * n, -1)
        )
    f_b = params.kp_path * e_path - params.kd_path * jnp.sum(v * b, -1)
    f_tip = f_n[..., None] * n + f_t[..., None] * t + f_b[..., None] * b
    tau = jnp.einsum("...ji,...j->...i", jac, f_tip) + arms.bias_torques(arm, q, dq)
    task = jac
    if arm.dof >= ORIENTATION_JOINTS:
        rot, jac_w = tool_frame(arm, q, jac, p)
        a = rot[..., 2]
        across = jnp.eye(3, dtype=jac.dtype) - a[..., :, None] * a[..., None, :]
        jac_across = across @ jac_w
        w = jnp.einsum("...ij,...j->...i", jac_across, dq)
        target = n
        if isinstance(surface, s3.Cylinder):  # along the axis, the sense nearest the tool's
            axis = jnp.asarray(surface.axis, jac.dtype)
            target = jnp.where(jnp.sum(a * axis, -1, keepdims=True) >= 0, axis, -axis)
        moment = params.kp_orient * jnp.cross(a, target) - params.kd_orient * w
        tau = tau + jnp.einsum("...ji,...j->...i", jac_across, moment)
        task = jnp.concatenate([jac, jac_across], -2)
    lam = params.damping_ls
    gram = task @ jnp.swapaxes(task, -1, -2) + lam * lam * jnp.eye(task.shape[-2], dtype=jac.dtype)
    # (I - J_a^T J_a^+T) tau_p with J_a^+T = (J_a J_a^T + lambda² I)^-1 J_a
    tau_p = params.kp_posture * (posture - q) - params.kd_posture * dq
    inner = jnp.linalg.solve(gram, jnp.einsum("...ij,...j->...i", task, tau_p)[..., None])
    tau = tau + tau_p - jnp.einsum("...ji,...j->...i", task, inner[..., 0])
    return tau, state
