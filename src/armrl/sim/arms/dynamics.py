"""Rigid-body dynamics of a serial ``Arm``: Featherstone's CRBA and RNEA in ``jax.numpy``, on
states with any leading batch axes ``(..., n)``.

Implemented here rather than taken from a JAX rigid-body library: for a serial chain of hinge
and slide joints the recursions are short, the file is parsed by MuJoCo already, and a library
would bring its own model format and dependencies (MJX, MuJoCo's JAX port, is a separate package
that runs MuJoCo's whole pipeline, collisions and constraint solver included, on its own model).

The recursions, their equations and MuJoCo's conventions are in ``armrl.sim.arms.lanes``, which
computes with the batch axis last (``q`` of shape ``(n, B)``, a 3-vector per joint ``(n, 3, B)``)
so that XLA's CPU backend vectorises every operation over the batch. Each function here takes
``q``, ``dq``, ``tau`` of shape ``(..., n)`` (broadcast against each other), flattens the leading
axes into one batch ``B`` last, calls the same-named function of ``lanes`` and moves the batch
back in front: the same numbers, one rule. A batch of arms is ``jax.vmap`` over the ``Arm``. All
are pure and work under ``jit``, ``vmap`` and ``grad``. ``sincos`` evaluates the joint
rotations' trigonometry (``armrl.sim.trig``: XLA's, or the polynomial ``sincos`` that
vectorises on CPU).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from armrl.sim.arms import lanes
from armrl.sim.arms.model import Arm
from armrl.sim.trig import SinCos, xla_sincos


def _floats(*xs: Array) -> list[Array]:
    arrays = [jnp.asarray(x) for x in xs]
    dtype = jnp.result_type(*arrays, float)
    return list(jnp.broadcast_arrays(*(a.astype(dtype) for a in arrays)))


def _lanes(x: Array) -> Array:
    """(..., n) -> (n, B), B the product of the leading axes."""
    return x.reshape(-1, x.shape[-1]).T


def _unlanes(x: Array, batch: tuple[int, ...]) -> Array:
    """(k..., B) -> (..., k...)."""
    return jnp.moveaxis(x, -1, 0).reshape(batch + x.shape[:-1])


def mass_matrix(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """Joint-space inertia matrix with armature, M(q) + diag(armature), shape ``(..., n, n)``
    (MuJoCo's ``mj_fullM``): CRBA, M_ij = S_iᵀ (sum_{k >= max(i, j)} I_k) S_j."""
    (q,) = _floats(q)
    return _unlanes(lanes.mass_matrix(arm, _lanes(q), sincos), q.shape[:-1])


def bias_torques(arm: Arm, q: Array, dq: Array, sincos: SinCos = xla_sincos) -> Array:
    """Coriolis, centrifugal and gravity torques c(q, dq) + g(q), shape ``(..., n)`` (MuJoCo's
    ``qfrc_bias``): the RNEA's tau at ddq = 0."""
    q, dq = _floats(q, dq)
    return _unlanes(lanes.bias_torques(arm, _lanes(q), _lanes(dq), sincos), q.shape[:-1])


def passive_torques(arm: Arm, q: Array, dq: Array) -> Array:
    """Joint damping and springs, -b dq - k (q - q_spring), shape ``(..., n)`` (MuJoCo's
    ``qfrc_passive`` of the joints)."""
    q, dq = _floats(q, dq)
    return _unlanes(lanes.passive_torques(arm, _lanes(q), _lanes(dq)), q.shape[:-1])


def forward_dynamics(
    arm: Arm, q: Array, dq: Array, tau: Array, sincos: SinCos = xla_sincos
) -> Array:
    """Joint accelerations ddq = (M + diag(armature))⁻¹ (tau - c - g - b dq - k (q - q_spring)),
    shape ``(..., n)`` (MuJoCo's ``qacc`` from ``mj_forward`` with ``qfrc_applied = tau``, no
    constraint active). ``tau``: every joint torque (motors, J^T F of a contact force, ...)."""
    q, dq, tau = _floats(q, dq, tau)
    ddq = lanes.forward_dynamics(arm, _lanes(q), _lanes(dq), _lanes(tau), sincos)
    return _unlanes(ddq, q.shape[:-1])


def mass_solve(arm: Arm, q: Array, columns: Array, sincos: SinCos = xla_sincos) -> Array:
    """x = (M(q) + diag(armature))⁻¹ b for each column b of ``columns`` (..., n, k): the
    forward dynamics' own solve (Cholesky, unrolled over the joints), shape ``(..., n, k)``."""
    (q,) = _floats(q)
    columns = jnp.asarray(columns, q.dtype)
    batch = q.shape[:-1]
    mass = lanes.mass_matrix(arm, _lanes(q), sincos)
    out = [
        _unlanes(lanes.solve_spd(mass, _lanes(columns[..., j])), batch)
        for j in range(columns.shape[-1])
    ]
    return jnp.stack(out, axis=-1)


def inverse_dynamics(
    arm: Arm, q: Array, dq: Array, ddq: Array, sincos: SinCos = xla_sincos
) -> Array:
    """Joint torques for the accelerations ``ddq``: tau = (M + diag(armature)) ddq + c + g
    - passive, shape ``(..., n)`` (MuJoCo's ``qfrc_inverse`` without constraints)."""
    q, dq, ddq = _floats(q, dq, ddq)
    tau = lanes.inverse_dynamics(arm, _lanes(q), _lanes(dq), _lanes(ddq), sincos)
    return _unlanes(tau, q.shape[:-1])


def tip_position(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """The tip in the world, x = p_n + R_n tip_offset [m], shape ``(..., 3)`` (MuJoCo's
    ``site_xpos``, or ``xpos`` of a tip body)."""
    (q,) = _floats(q)
    return _unlanes(lanes.tip_position(arm, _lanes(q), sincos), q.shape[:-1])


def joint_positions(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """The joint anchors in the world, o_i = p_i + R_i anchor_i [m], shape ``(..., n, 3)``
    (MuJoCo's ``xanchor``): with ``tip_position``, the points a drawing of the arm joins."""
    (q,) = _floats(q)
    o = jnp.stack(lanes.chain(arm, _lanes(q), sincos).o, axis=1)  # (n, 3, B)
    return _unlanes(o, q.shape[:-1])


def tip_jacobian(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """Translational tip Jacobian dx/dq, column i = h z_i x (x - o_i) + (1 - h) z_i, shape
    ``(..., 3, n)`` (MuJoCo's ``mj_jacSite``, or ``mj_jacBody`` of a tip body)."""
    (q,) = _floats(q)
    return _unlanes(lanes.tip_jacobian(arm, _lanes(q), sincos), q.shape[:-1])


def kinetic_energy(arm: Arm, q: Array, dq: Array, sincos: SinCos = xla_sincos) -> Array:
    """½ dqᵀ (M + diag(armature)) dq [J], shape ``(...)``."""
    q, dq = _floats(q, dq)
    return _unlanes(lanes.kinetic_energy(arm, _lanes(q), _lanes(dq), sincos), q.shape[:-1])


def potential_energy(arm: Arm, q: Array, sincos: SinCos = xla_sincos) -> Array:
    """Gravity's potential -sum_i m_i gravity . c_i [J] (c_i: link centres of mass in the world)
    plus the joint springs' ½ k (q - q_spring)², shape ``(...)``."""
    (q,) = _floats(q)
    return _unlanes(lanes.potential_energy(arm, _lanes(q), sincos), q.shape[:-1])
