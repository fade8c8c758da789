"""The numba kernel of a force policy on an arm from a file (``armrl.realtime.arm``): one call
per 1 ms step, from the robot's measurements and its model's quantities to joint torques.

The observation (float64, 9 n + 7 numbers for n joints, ``OBSERVATION_FIELDS`` in order):
q (n) [rad], dq (n) [rad/s], F [N], the tip position p (3) [m], the tool axis a (3) [-] (the tip
body's z axis), the tip Jacobian J (3 x n, row-major) [m], the tip body's rotational Jacobian
J_w (3 x n, row-major) [-] and the bias torques c(q, dq) + g(q) (n) [N·m]. The kernel computes
the rest: v = J dq, the contact frame n, t, b and the path error e from p and the surface
(``armrl.sim.surfaces3d``, written here on scalars), the learner's inputs and MLP, and the
task-space law of ``armrl.control.task_space`` with the learner's tip force added through J^T
(``armrl.policy.file_arm``; tests/realtime/test_realtime_arm.py holds the two equal).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from armrl.realtime.policy import KERNEL_SOURCES as POLICY_SOURCES
from armrl.realtime.policy import _mlp, later_inputs

#: The files this file's cached kernels compile in (``armrl.realtime.policy``'s
#: ``KERNEL_SOURCES``: why) and their digest.
KERNEL_SOURCES = (*POLICY_SOURCES, "realtime/policy.py")
KERNEL_DIGEST = "590e5972e0b7327d814c44e4731c658bc93e0e0cebfda8a450e80b3b8da674e1"

TD = 0  #: ``armrl.realtime.policy``'s code for the TD actor's activations
_TINY = 1e-12  #: ``armrl.sim.surfaces3d._TINY``

#: Surface kinds, and the packed surface's layout (``pack_surface``).
PLANE, CYLINDER, SPHERE = 0.0, 1.0, 2.0
S_KIND, S_ORIGIN, S_AXIS, S_TANGENT, S_A, S_B, S_C, S_D = 0, 1, 4, 7, 10, 11, 12, 13
N_SURFACE = 14

PARAM_FIELDS: tuple[str, ...] = (
    "joints",  # [-] n
    "period_steps",  # [-] physics steps per learner decision
    "dt",  # [s] physics step
    "desired_force",  # [N] Fd
    "desired_speed",  # [cm/s] Vd
    "force_rate_scale",  # [N/s]
    "force_rate_asinh",  # 0/1
    "time_feature",  # [s] (0: none)
    "set_point_lookahead",  # [s] (0: no set-point features)
    "orientation",  # 0/1: the orientation term (n >= 6)
    "base_desired_force",  # [N]
    "base_desired_speed",  # [m/s]
    "kp_force",
    "ki_force",
    "kd_normal",
    "kp_speed",
    "ki_speed",
    "kp_path",
    "kd_path",
    "kp_orient",
    "kd_orient",
    "kp_posture",
    "kd_posture",
    "damping_ls",  # [m]
    "base_dt",  # [s]
    "force_loops",  # 0/1: 0 the servo layer (``task_space.ServoParams``: fn = ft = 0)
)  # then the posture q_p (n) [rad]
N_PARAMS = len(PARAM_FIELDS)
_AT = {name: i for i, name in enumerate(PARAM_FIELDS)}
P_N, P_PERIOD, P_DT, P_FD, P_VD = (_AT[k] for k in PARAM_FIELDS[:5])
P_RATE_SCALE, P_RATE_ASINH, P_TIME, P_LOOKAHEAD, P_ORIENT = (_AT[k] for k in PARAM_FIELDS[5:10])
P_BFD, P_BVD, P_KPF, P_KIF, P_KDN = (_AT[k] for k in PARAM_FIELDS[10:15])
P_KPV, P_KIV, P_KPB, P_KDB, P_KPO = (_AT[k] for k in PARAM_FIELDS[15:20])
P_KDO, P_KPQ, P_KDQ, P_LAM, P_BDT = (_AT[k] for k in PARAM_FIELDS[20:25])
P_FORCE_LOOPS = _AT["force_loops"]

STATE_FIELDS: tuple[str, ...] = (
    "k",  # [-] physics steps since the start
    "action_n",  # [N] the learner's tip force along n, held over the block
    "action_t",  # [N] along t
    "force_error_integral",  # [N·s]
    "decision_force",  # [N] F at the last decision
    "base_force_error_integral",  # [N·s]
    "base_speed_error_integral",  # [m]
)

#: The safety layer's packed limits (then tau_max (n), r (n)) and state (then tau_prev (n)).
SAFETY_FIELDS = ("force_limit", "force_gain", "force_damping", "contact_threshold",
                 "contact_grace", "retreat_damping")  # fmt: skip
SAFETY_STATE_FIELDS = ("out_of_contact", "touched", "retreating", "push")


def observation_fields(n: int) -> tuple[tuple[str, int], ...]:
    """(name, size) of the observation's fields, in order, for an arm of ``n`` joints."""
    return (("q", n), ("dq", n), ("force", 1), ("tip", 3), ("tool_axis", 3),
            ("jacobian", 3 * n), ("rotational_jacobian", 3 * n), ("bias", n))  # fmt: skip


def observation_size(n: int) -> int:
    return 9 * n + 7


def pack_surface(surface) -> np.ndarray:
    """A ``Plane``, ``Cylinder`` or ``Sphere`` as the kernel's float64 vector (module layout:
    kind, origin (point or centre), axis (normal or axis), tangent, then the scalars: plane
    path_radius, direction; cylinder radius, side, direction; sphere radius, height, side,
    direction)."""
    from armrl.sim import surfaces3d as s3

    out = np.zeros(N_SURFACE)
    if isinstance(surface, s3.Plane):
        out[S_KIND] = PLANE
        out[S_ORIGIN : S_ORIGIN + 3] = np.asarray(surface.point, float)
        out[S_AXIS : S_AXIS + 3] = np.asarray(surface.normal, float)
        out[S_TANGENT : S_TANGENT + 3] = np.asarray(surface.tangent, float)
        out[S_A], out[S_B] = float(surface.path_radius), float(surface.direction)
    elif isinstance(surface, s3.Cylinder):
        out[S_KIND] = CYLINDER
        out[S_ORIGIN : S_ORIGIN + 3] = np.asarray(surface.center, float)
        out[S_AXIS : S_AXIS + 3] = np.asarray(surface.axis, float)
        out[S_A], out[S_B] = float(surface.radius), float(surface.side)
        out[S_C] = float(surface.direction)
    elif isinstance(surface, s3.Sphere):
        out[S_KIND] = SPHERE
        out[S_ORIGIN : S_ORIGIN + 3] = np.asarray(surface.center, float)
        out[S_AXIS : S_AXIS + 3] = np.asarray(surface.axis, float)
        out[S_A], out[S_B] = float(surface.radius), float(surface.height)
        out[S_C], out[S_D] = float(surface.side), float(surface.direction)
    else:
        raise TypeError(f"surface: expected Plane, Cylinder or Sphere, got {type(surface)}")
    return out


@njit(cache=True, fastmath=False)
def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, fastmath=False)
def _cross3(a, b, out):
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0], out[1], out[2] = x, y, z


@njit(cache=True, fastmath=False)
def frames(surf, p, n, t, b, tmp):
    """``surfaces3d.contact_frame`` and ``path_frame`` at the tip ``p``: writes n, t, b = n x t
    (tmp: 3 scratch numbers) and returns the path error e [m]."""
    kind = surf[S_KIND]
    origin = surf[S_ORIGIN : S_ORIGIN + 3]
    axis = surf[S_AXIS : S_AXIS + 3]
    for i in range(3):
        tmp[i] = p[i] - origin[i]
    along_axis = _dot3(tmp, axis)
    if kind == PLANE:
        for i in range(3):
            n[i] = axis[i]
        face = tmp  # the offset less its part along n
        for i in range(3):
            face[i] = face[i] - along_axis * n[i]
        r = math.sqrt(_dot3(face, face) + _TINY)
        radius, direction = surf[S_A], surf[S_B]
        if radius > 0:
            for i in range(3):
                b[i] = -n[i]
                t[i] = face[i] / r
            _cross3(b, t, t)  # (-n) x u
            for i in range(3):
                t[i] = direction * t[i]
        else:
            for i in range(3):
                t[i] = direction * surf[S_TANGENT + i]
        _cross3(n, t, b)
        if radius > 0:
            return (radius - r) * (face[0] / r * b[0] + face[1] / r * b[1] + face[2] / r * b[2])
        offset_b = 0.0
        for i in range(3):
            offset_b += (p[i] - origin[i]) * b[i]
        return -offset_b
    if kind == CYLINDER:
        for i in range(3):
            tmp[i] = tmp[i] - along_axis * axis[i]
        r = math.sqrt(_dot3(tmp, tmp) + _TINY)
        side, direction, height = surf[S_B], surf[S_C], 0.0
        for i in range(3):
            tmp[i] = tmp[i] / r
        _cross3(axis, tmp, t)
        for i in range(3):
            t[i] = direction * t[i]
            n[i] = side * tmp[i]
    else:
        dist = math.sqrt(_dot3(tmp, tmp) + _TINY)
        side, direction, height = surf[S_C], surf[S_D], surf[S_B]
        for i in range(3):
            tmp[i] = tmp[i] / dist
        _cross3(axis, tmp, t)
        norm = math.sqrt(_dot3(t, t) + _TINY)
        for i in range(3):
            t[i] = direction * (t[i] / norm)
            n[i] = side * tmp[i]
    _cross3(n, t, b)
    along = _dot3(b, axis)
    if not abs(along) > 1e-6:
        along = 1e-6
    return (height - along_axis) / along


@njit(cache=True, fastmath=False)
def _cholesky_solve(a, m, x):
    """Solves A y = x in place for the symmetric positive definite m x m ``a`` (overwritten
    by its Cholesky factor L, A = L L^T)."""
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        a[j, j] = math.sqrt(s)
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / a[j, j]
    for i in range(m):
        s = x[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s / a[i, i]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, m):
            s -= a[k, i] * x[k]
        x[i] = s / a[i, i]


@njit(cache=True, fastmath=False)
def step(weights, sizes, scale, params, surf, state, obs, torque, feats, acts, vec, task, gram):
    """One physics step (``armrl.policy.file_arm.step``): writes the torques [N·m] (n,) and
    advances ``state`` (``STATE_FIELDS``). ``vec``: (6, 3) scratch (v, n, t, b, a x a_d and
    one more), ``task``: (6, n), ``gram``: (6, 6) and 6 more rows of scratch."""
    n = int(params[P_N])
    k, dt, period = state[0], params[P_DT], params[P_PERIOD]
    q, dq, force = obs[0:n], obs[n : 2 * n], obs[2 * n]
    p, a = obs[2 * n + 1 : 2 * n + 4], obs[2 * n + 4 : 2 * n + 7]
    jac0, jacw0, bias0 = 2 * n + 7, 5 * n + 7, 8 * n + 7
    v, nn, tt, bb, tmp = vec[0], vec[1], vec[2], vec[3], vec[4]
    for i in range(3):
        s = 0.0
        for j in range(n):
            s += obs[jac0 + i * n + j] * dq[j]
        v[i] = s
    e_path = frames(surf, p, nn, tt, bb, tmp)
    vt, vn, vb = _dot3(v, tt), _dot3(v, nn), _dot3(v, bb)
    fd, vd = params[P_FD], params[P_VD]
    integral = state[3]
    if k > 0:
        integral += dt * (fd - force)
    if (k % period) == 0:  # the learner's decision (``armrl.tasks.force_features``)
        rate = 0.0
        if k > 0:
            rate = (force - state[4]) / (period * dt)
        feats[0] = fd - force
        feats[1] = (vd - 100.0 * vt) / 5.0
        feats[2] = 100.0 * vn
        later_inputs(  # constant set points: no change ahead
            feats, 3, integral, rate, params[P_RATE_SCALE], params[P_RATE_ASINH], k * dt,
            params[P_TIME], params[P_LOOKAHEAD], fd, fd, vd, vd, 0.0, 0.0,
        )  # fmt: skip
        _mlp(weights, sizes, TD, scale, feats, acts, state[1:3])
        state[4] = force
    state[3] = integral
    # the task-space law (armrl.control.task_space.act)
    f_n, f_t = 0.0, 0.0
    if params[P_FORCE_LOOPS] > 0:
        base_fd, base_vd, bdt = params[P_BFD], params[P_BVD], params[P_BDT]
        e_force, e_speed = base_fd - force, base_vd - vt
        state[5] += bdt * e_force
        state[6] += bdt * e_speed
        f_n = base_fd + params[P_KPF] * e_force + params[P_KIF] * state[5] - params[P_KDN] * vn
        f_t = params[P_KPV] * e_speed + params[P_KIV] * state[6]
    f_b = params[P_KPB] * e_path - params[P_KDB] * vb
    f_n += state[1]  # the learner's tip force along n, t
    f_t += state[2]
    for j in range(n):
        s = obs[bias0 + j]
        for i in range(3):
            s += obs[jac0 + i * n + j] * (f_n * nn[i] + f_t * tt[i] + f_b * bb[i])
        torque[j] = s
    rows = 3
    for i in range(3):
        for j in range(n):
            task[i, j] = obs[jac0 + i * n + j]
    if params[P_ORIENT] > 0:
        # P J_w with P = I - a a^T; w = P J_w dq; m = kp_o (a x a_d) - kd_o w
        target = tmp
        sign = 1.0
        if surf[S_KIND] == CYLINDER:
            sign = 1.0 if _dot3(a, surf[S_AXIS : S_AXIS + 3]) >= 0 else -1.0
            for i in range(3):
                target[i] = sign * surf[S_AXIS + i]
        else:
            for i in range(3):
                target[i] = nn[i]
        moment = vec[5]
        _cross3(a, target, moment)
        for j in range(n):
            aw = a[0] * obs[jacw0 + j] + a[1] * obs[jacw0 + n + j] + a[2] * obs[jacw0 + 2 * n + j]
            for i in range(3):
                task[3 + i, j] = obs[jacw0 + i * n + j] - a[i] * aw
        for i in range(3):
            w = 0.0
            for j in range(n):
                w += task[3 + i, j] * dq[j]
            moment[i] = params[P_KPO] * moment[i] - params[P_KDO] * w
        for j in range(n):
            for i in range(3):
                torque[j] += task[3 + i, j] * moment[i]
        rows = 6
    # the posture in the null space: tau += tau_p - J_a^T (J_a J_a^T + lambda² I)^-1 J_a tau_p
    lam2 = params[P_LAM] * params[P_LAM]
    tau_p = gram[6]
    rhs = gram[7]
    for j in range(n):
        tau_p[j] = params[P_KPQ] * (params[N_PARAMS + j] - q[j]) - params[P_KDQ] * dq[j]
    for i in range(rows):
        s = 0.0
        for j in range(n):
            s += task[i, j] * tau_p[j]
        rhs[i] = s
        for r in range(rows):
            s = 0.0
            for j in range(n):
                s += task[i, j] * task[r, j]
            gram[i, r] = s + (lam2 if i == r else 0.0)
    _cholesky_solve(gram, rows, rhs)
    for j in range(n):
        s = tau_p[j]
        for i in range(rows):
            s -= task[i, j] * rhs[i]
        torque[j] += s
    state[0] = k + 1.0
    return f_n, vn


@njit(cache=True, fastmath=False)
def safety(limits, layer, obs, torque, push, vn, nn, v, dt, n):
    """The safety layer on an arm of n joints, in place (``armrl.realtime.arm``'s docstring):
    contact memory, the push along n capped, the retreat holding c + g, then the torque rate
    and torque clips. ``limits``: ``SAFETY_FIELDS``, tau_max (n), r (n); ``layer``:
    ``SAFETY_STATE_FIELDS``, then the last output (n)."""
    fmax, kf, cn, threshold = limits[0], limits[1], limits[2], limits[3]
    grace, damping = limits[4], limits[5]
    force = obs[2 * n]
    jac0, bias0 = 2 * n + 7, 8 * n + 7
    if force >= threshold:
        layer[1] = 1.0
        layer[0] = 0.0
    else:
        layer[0] += dt
    if layer[1] > 0.5 and layer[0] > grace:
        layer[2] = 1.0
    cap = (1.0 + kf) * fmax - kf * force - cn * vn
    cut = max(push - cap, 0.0)
    layer[3] = push
    back = layer[2] > 0.5
    for j in range(n):
        jn, jv = 0.0, 0.0
        for i in range(3):
            jn += obs[jac0 + i * n + j] * nn[i]
            jv += obs[jac0 + i * n + j] * v[i]
        tau = torque[j] - cut * jn
        if back:
            tau = obs[bias0 + j] - damping * jv
        prev = layer[4 + j]
        rate = limits[6 + n + j] * dt
        tau = min(max(tau, prev - rate), prev + rate)
        tau = min(max(tau, -limits[6 + j]), limits[6 + j])
        torque[j] = tau
        layer[4 + j] = tau


@njit(cache=True, fastmath=False)
def act_step(weights, sizes, scale, params, surf, state, obs, torque, feats, acts, vec, task,
             gram, limits, layer):  # fmt: skip
    """``step`` (and with ``limits`` of nonzero length the safety layer) if every number of
    ``obs`` is finite (returns True); otherwise touches nothing and returns False."""
    for i in range(obs.shape[0]):
        if not math.isfinite(obs[i]):
            return False
    push, vn = step(weights, sizes, scale, params, surf, state, obs, torque, feats, acts, vec,
                    task, gram)  # fmt: skip
    if limits.shape[0] > 0:
        n = int(params[P_N])
        safety(limits, layer, obs, torque, push, vn, vec[1], vec[0], params[P_DT], n)
    return True
