"""Rigid-body dynamics of a serial ``Arm`` with the batch axis last: Featherstone's CRBA and
RNEA in ``jax.numpy`` on states shaped ``(n, B)``. ``armrl.sim.arms.dynamics`` (batch axes
first: the public functions) moves its batch axes last and calls these.

Layout. A state is ``q`` of shape ``(n, B)``: joint first, ``B`` arms last. Inside the
recursions every scalar of one joint is a ``(B,)`` array, a 3-vector a tuple of three of them, a
3x3 matrix a tuple of nine (row-major), a symmetric one six ``(xx, yy, zz, xy, xz, yz)``, and the
small products (``_cross``, ``_mv``, ``_mm``) are written out component by component. Each
operation then runs over ``B`` contiguous lanes, which XLA's CPU backend vectorises (it does not
vectorise the small trailing axes of a function written for one state and vmapped). Each
recursion over the joints is a ``lax.scan``: its body, one joint, is compiled once whatever the
number of joints, and what one joint passes to the next is stored once (fused straight-line code
would recompute a body pose once per use along the chain). A large batch runs faster in groups
of about 128 arms, one after another (``lax.map`` over ``(groups, n, 128)``): one group's
per-joint arrays stay in the core's cache, 1024 lanes' do not (benchmarks/bench_arms.py).

Conventions are MuJoCo's. Every quantity is in the world frame, spatial vectors at the world
origin, motion ``(w, v)`` (angular velocity, velocity of the body point at the origin) and force
``(n, f)`` (moment about the origin, force). Joint ``i`` with position ``q_i`` moves body ``i``:

    R_i = R_p B_i Rot(a_i, h_i (q_i - q0_i))                   h_i = 1 hinge, 0 slide
    p_i = p_p + R_p b_i + R_p B_i (h_i (r_i - Rot r_i) + (1 - h_i) a_i (q_i - q0_i))

(``B, b``: ``body_rot, body_pos``; ``a, r``: axis and anchor in the body frame; ``p``: the parent
body; ``Rot(a, phi) = 1 + sin(phi) [a]x + (1 - cos(phi)) (a aᵀ - 1)``, Rodrigues.) In the world
the joint's axis is ``z_i = R_i a_i`` through ``o_i = p_i + R_i r_i``, and its motion subspace is
``S_i = (h z_i, h o_i x z_i + (1 - h) z_i)``. Link ``i`` (mass ``m``, centre ``c = p_i + R_i
com_i``, inertia ``I_c = R_i inertia_i R_iᵀ``) has the spatial inertia at the origin ``(m, h = m
c, I_O = I_c + m (|c|² 1 - c cᵀ))``, acting on a motion as

    I (w, v) = (I_O w + h x v,  m v + w x h).

Every function takes one arm (fields without batch axes; a batch of arms is ``jax.vmap`` over the
``Arm``) and states with the batch axis last; all are pure and work under ``jit``, ``vmap`` and
``grad``. ``sincos`` evaluates the joint rotations' trigonometry (``armrl.sim.trig``: XLA's, or
the polynomial ``sincos`` that vectorises on CPU).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.sim.arms.model import Arm
from armrl.sim.trig import SinCos, xla_sincos

#: Joint counts up to this solve M x = r by a Cholesky factorisation unrolled over the joints
#: (arithmetic over the lanes, no LAPACK call per arm); larger ones by ``jnp.linalg.solve``.
UNROLLED_SOLVE_MAX = 12

Vec = tuple[Array, Array, Array]


# ---- 3-vectors (3 arrays), 3x3 matrices (9, row-major), symmetric 3x3 (6), by component ----


def _add(a: tuple, b: tuple) -> tuple:
    return tuple(x + y for x, y in zip(a, b, strict=True))


def _scale(s: Array, a: tuple) -> tuple:
    return tuple(s * x for x in a)


def _cross(a: Vec, b: Vec) -> Vec:
    """a x b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: tuple, b: tuple) -> Array:
    """a . b (3- or 6-vectors)."""
    total = a[0] * b[0]
    for x, y in zip(a[1:], b[1:], strict=True):
        total = total + x * y
    return total


def _mv(m: tuple, v: Vec) -> Vec:
    """m v, m row-major."""
    return tuple(m[3 * r] * v[0] + m[3 * r + 1] * v[1] + m[3 * r + 2] * v[2] for r in range(3))


def _mm(a: tuple, b: tuple) -> tuple:
    """a b, both row-major."""
    return tuple(
        a[3 * r] * b[k] + a[3 * r + 1] * b[3 + k] + a[3 * r + 2] * b[6 + k]
        for r in range(3)
        for k in range(3)
    )


_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  #: the six entries of a symmetric 3x3
_FULL = ((0, 3, 4), (3, 1, 5), (4, 5, 2))  #: row-major 3x3 -> index into the six


def _sym_mv(s: tuple, v: Vec) -> Vec:
    """S v for S symmetric, given by its six entries."""
    return tuple(s[i] * v[0] + s[j] * v[1] + s[k] * v[2] for i, j, k in _FULL)


def _apply(m: Array, h: Vec, i_o: tuple, w: Vec, v: Vec) -> tuple[Vec, Vec]:
    """I (w, v) = (I_O w + h x v, m v + w x h)."""
    return _add(_sym_mv(i_o, w), _cross(h, v)), _add(_scale(m, v), _cross(w, h))


def _unstack(x: Array) -> tuple:
    """(k, ...) -> k arrays."""
    return tuple(x[i] for i in range(x.shape[0]))


class Chain(NamedTuple):
    """Forward kinematics and link inertias, stacked over joints: tuples of (n, B) arrays."""

    z: Vec  #: joint axis z_i in the world
    o: Vec  #: joint anchor o_i in the world
    s: tuple  #: motion subspace S_i = (h z_i, h o_i x z_i + (1 - h) z_i), six components
    m: Array  #: (n, B) link mass
    h: Vec  #: m c, c the link's centre of mass in the world
    i_o: tuple  #: I_O, the link's rotational inertia about the world origin, six entries
    rot: tuple  #: (B,) x 9: the last body's orientation R_n
    pos: Vec  #: (B,) x 3: the last body's origin p_n


def chain(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Chain:
    """Forward kinematics and link inertias (module docstring) for the states ``q`` (n, B): the
    joints' rotations, ``R_i = R_p (B_i Rot_i)``, ``p_i = p_p + R_p (b_i + B_i d_i)``, one joint
    per step of a scan."""
    dtype = q.dtype
    n = q.shape[0]
    field = {
        name: jnp.asarray(getattr(arm, name), dtype).reshape(n, -1)
        for name in (
            "hinge", "qpos0", "axis", "anchor", "body_pos", "body_rot", "mass", "com", "inertia"
        )
    }  # fmt: skip

    def joint(carry, x):
        rot_p, pos_p = carry
        qi, c = x
        hinge, a, r = c["hinge"][0], _unstack(c["axis"]), _unstack(c["anchor"])
        disp = qi - c["qpos0"][0]
        sin, cos = sincos(hinge * disp)
        vers = 1.0 - cos
        skew = (0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
        rodrigues = tuple(
            vers * (a[r_] * a[k] - float(r_ == k)) + float(r_ == k) + sin * skew[3 * r_ + k]
            for r_ in range(3)
            for k in range(3)
        )
        rot_r = _mv(rodrigues, r)
        d = tuple(hinge * (r[k] - rot_r[k]) + (1.0 - hinge) * a[k] * disp for k in range(3))
        body_rot = _unstack(c["body_rot"])
        local_rot = _mm(body_rot, rodrigues)
        local_pos = _add(_unstack(c["body_pos"]), _mv(body_rot, d))
        rot = _mm(rot_p, local_rot)
        pos = _add(pos_p, _mv(rot_p, local_pos))
        z = _mv(rot, a)
        o = _add(pos, _mv(rot, r))
        s = _scale(hinge, z) + _add(_scale(hinge, _cross(o, z)), _scale(1.0 - hinge, z))
        m = c["mass"][0]
        com = _add(pos, _mv(rot, _unstack(c["com"])))
        ri = _mm(rot, _unstack(c["inertia"]))  # R inertia, then (R inertia) Rᵀ
        cc = _dot(com, com)
        i_o = tuple(
            ri[3 * i] * rot[3 * j] + ri[3 * i + 1] * rot[3 * j + 1] + ri[3 * i + 2] * rot[3 * j + 2]
            + m * ((cc if i == j else 0.0) - com[i] * com[j])
            for i, j in _SYM
        )  # fmt: skip
        out = (z, o, s, jnp.broadcast_to(m, qi.shape), _scale(m, com), i_o)
        return (rot, pos), out

    one, zero = jnp.ones_like(q[0]), jnp.zeros_like(q[0])
    start = ((one, zero, zero, zero, one, zero, zero, zero, one), (zero, zero, zero))
    (rot, pos), (z, o, s, m, h, i_o) = jax.lax.scan(joint, start, (q, field))
    return Chain(z, o, s, m, h, i_o, rot, pos)


def _per_joint(ch: Chain) -> dict:
    return {"s": ch.s, "m": ch.m, "h": ch.h, "i_o": ch.i_o}


def mass_columns(ch: Chain) -> tuple:
    """F_j = I^c_j S_j, I^c_j = sum_{k >= j} I_k (composite inertias), six (n, B) components: a
    scan from the tip."""

    def joint(composite, x):
        composite = _add(composite, (x["m"], *x["h"], *x["i_o"]))
        m, h, i_o = composite[0], composite[1:4], composite[4:]
        f_n, f_f = _apply(m, h, i_o, x["s"][:3], x["s"][3:])
        return composite, f_n + f_f

    zero = jnp.zeros_like(ch.m[0])
    return jax.lax.scan(joint, (zero,) * 10, _per_joint(ch), reverse=True)[1]


def crba(arm: Arm, ch: Chain) -> Array:
    """CRBA: M_ij = S_iᵀ I^c_j S_j (i <= j) plus diag(armature); shape (n, n, B)."""
    f = mass_columns(ch)
    proj = _dot(tuple(x[:, None] for x in ch.s), tuple(x[None, :] for x in f))  # S_i . F_j
    n = proj.shape[0]
    rows = jnp.arange(n)
    upper = (rows[:, None] <= rows[None, :])[..., None]
    mass = jnp.where(upper, proj, jnp.swapaxes(proj, 0, 1))
    armature = jnp.asarray(arm.armature, mass.dtype)
    return mass + (jnp.eye(n, dtype=mass.dtype) * armature)[..., None]


def rnea(arm: Arm, ch: Chain, dq: Array, ddq: Array) -> Array:
    """RNEA: tau = M(q) ddq + c(q, dq) + g(q) (no armature, damping or springs), shape (n, B).

        v_i = v_p + S_i dq_i                 a_0 = (0, -gravity)
        a_i = a_p + S_i ddq_i + v_i x (S_i dq_i)
        f_i = I_i a_i + v_i x* (I_i v_i),    tau_i = S_iᵀ sum_{k >= i} f_k

    In world coordinates each recursion is a running sum along the chain: one scan from the base
    (velocities, accelerations, forces) and one from the tip (the transmitted force)."""

    def outward(carry, x):
        w, v, alpha, acc = carry
        s_w, s_v = x["s"][:3], x["s"][3:]
        jw, jv = _scale(x["dq"], s_w), _scale(x["dq"], s_v)  # S_i dq_i
        w, v = _add(w, jw), _add(v, jv)
        alpha = _add(alpha, _add(_scale(x["ddq"], s_w), _cross(w, jw)))
        acc = _add(acc, _add(_scale(x["ddq"], s_v), _add(_cross(w, jv), _cross(v, jw))))
        a_n, a_f = _apply(x["m"], x["h"], x["i_o"], alpha, acc)
        p_n, p_f = _apply(x["m"], x["h"], x["i_o"], w, v)
        f_n = _add(a_n, _add(_cross(w, p_n), _cross(v, p_f)))
        f_f = _add(a_f, _cross(w, p_f))
        return (w, v, alpha, acc), f_n + f_f

    zero = jnp.zeros_like(dq[0])
    g = jnp.asarray(arm.gravity, dq.dtype)
    start = ((zero,) * 3, (zero,) * 3, (zero,) * 3, tuple(zero - g[k] for k in range(3)))
    xs = _per_joint(ch) | {"dq": dq, "ddq": ddq}
    forces = jax.lax.scan(outward, start, xs)[1]

    def inward(total, x):
        total = _add(total, x["f"])
        return total, _dot(x["s"], total)

    return jax.lax.scan(inward, (zero,) * 6, {"s": ch.s, "f": forces}, reverse=True)[1]


def solve_spd(mass: Array, rhs: Array) -> Array:
    """x = M⁻¹ r for symmetric positive definite M (n, n, B), r (n, B): Cholesky M = L Lᵀ column
    by column, L_ij = (M_ij - sum_k<j L_ik L_jk) / L_jj, then L y = r and Lᵀ x = y by
    substitution; unrolled over the joints up to ``UNROLLED_SOLVE_MAX`` joints, larger ones by
    ``jnp.linalg.solve``."""
    n = rhs.shape[0]
    if n > UNROLLED_SOLVE_MAX:
        x = jnp.linalg.solve(jnp.moveaxis(mass, -1, 0), jnp.moveaxis(rhs, -1, 0)[..., None])
        return jnp.moveaxis(x[..., 0], 0, -1)
    low: dict[tuple[int, int], Array] = {}  # L_ij, i >= j
    for j in range(n):
        for i in range(j, n):
            acc = mass[i, j]
            for k in range(j):
                acc = acc - low[i, k] * low[j, k]
            low[i, j] = jnp.sqrt(acc) if i == j else acc / low[j, j]
    y: list[Array] = []
    for i in range(n):  # L y = r
        acc = rhs[i]
        for k in range(i):
            acc = acc - low[i, k] * y[k]
        y.append(acc / low[i, i])
    x: list = [None] * n
    for i in reversed(range(n)):  # Lᵀ x = y
        acc = y[i]
        for r in range(i + 1, n):
            acc = acc - low[r, i] * x[r]
        x[i] = acc / low[i, i]
    return jnp.stack(x)


def passive_torques(arm: Arm, q: Array, dq: Array) -> Array:
    """Joint damping and springs, -b dq - k (q - q_spring), shape (n, B)."""
    fields = (arm.damping, arm.stiffness, arm.spring_ref)
    b, k, ref = (jnp.asarray(x, q.dtype)[:, None] for x in fields)
    return -b * dq - k * (q - ref)


def mass_matrix(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """M(q) + diag(armature), (n, n, B), for q (n, B)."""
    return crba(arm, chain(arm, q, sincos))


def bias_torques(arm: Arm, q: Array, dq: Array, sincos: SinCos = xla_sincos) -> Array:
    """c(q, dq) + g(q), (n, B): the RNEA's tau at ddq = 0."""
    return rnea(arm, chain(arm, q, sincos), dq, jnp.zeros_like(dq))


def forward_dynamics(
    arm: Arm, q: Array, dq: Array, tau: Array, sincos: SinCos = xla_sincos
) -> Array:
    """ddq = (M + diag(armature))⁻¹ (tau - c - g - b dq - k (q - q_spring)), (n, B)."""
    ch = chain(arm, q, sincos)
    rhs = tau - rnea(arm, ch, dq, jnp.zeros_like(dq)) + passive_torques(arm, q, dq)
    return solve_spd(crba(arm, ch), rhs)


def inverse_dynamics(
    arm: Arm, q: Array, dq: Array, ddq: Array, sincos: SinCos = xla_sincos
) -> Array:
    """tau = (M + diag(armature)) ddq + c + g - passive, (n, B)."""
    armature = jnp.asarray(arm.armature, q.dtype)[:, None] * ddq
    return rnea(arm, chain(arm, q, sincos), dq, ddq) + armature - passive_torques(arm, q, dq)


def tip(arm: Arm, ch: Chain) -> Vec:
    """x = p_n + R_n tip_offset, three (B,) arrays."""
    offset = jnp.asarray(arm.tip_offset, ch.m.dtype)
    return _add(ch.pos, _mv(ch.rot, tuple(offset[k] for k in range(3))))


def tip_position(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """The tip in the world [m], (3, B)."""
    return jnp.stack(tip(arm, chain(arm, q, sincos)))


def tip_jacobian(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """dx/dq, column i = h z_i x (x - o_i) + (1 - h) z_i, (3, n, B)."""
    ch = chain(arm, q, sincos)
    h = jnp.asarray(arm.hinge, q.dtype)[:, None]
    x = tip(arm, ch)
    lever = tuple(x[k][None] - ch.o[k] for k in range(3))
    return jnp.stack(_add(_scale(h, _cross(ch.z, lever)), _scale(1.0 - h, ch.z)))


def kinetic_energy(arm: Arm, q: Array, dq: Array, sincos: SinCos = xla_sincos) -> Array:
    """½ dqᵀ (M + diag(armature)) dq [J], (B,)."""
    mass = mass_matrix(arm, q, sincos)
    return 0.5 * (dq[:, None] * mass * dq[None, :]).sum((0, 1))


def potential_energy(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """-sum_i m_i gravity . c_i + ½ k (q - q_spring)² [J], (B,)."""
    ch = chain(arm, q, sincos)
    g = jnp.asarray(arm.gravity, q.dtype)
    k, ref = (jnp.asarray(x, q.dtype)[:, None] for x in (arm.stiffness, arm.spring_ref))
    gravity = -(ch.h[0] * g[0] + ch.h[1] * g[1] + ch.h[2] * g[2]).sum(0)
    return gravity + 0.5 * (k * (q - ref) ** 2).sum(0)
