"""A safety layer between a force controller and the motors of the two-link arm: a normal-force
limit, torque and torque-rate limits, and a retreat when contact is lost.

Every step the layer takes the commanded joint torques tau_c [N·m] and what the loop measures
(joint angles q and rates dq, the normal force F, the tip's velocity along the push direction
v_n and the push direction n) and returns the torques sent to the motors:

1. Contact memory. The tip has touched once F >= F_c; ``out`` [s] is the time F has been
   below F_c since it was last above. Once the tip has touched and out > T_grace, the layer
   retreats, and keeps retreating until ``init`` starts a new run.
2. Normal-force limit. The commanded tip force f = J^-T tau_c (J the tip Jacobian, eq. 16's)
   pushes along n by p = n . f. The push allowed is

       p_max = F_max + k_f (F_max - F) - c_n v_n

   and the excess push is taken out along n: tau = tau_c - max(p - p_max, 0) J^T n. Below the
   cap nothing changes; where it binds, the push is F_max, less k_f times the force over the
   limit, less a damping c_n on the tip's speed into the surface (which keeps a stiff wall
   from ringing up to twice the push). Quasi-statically F = p, so F settles at F_max.
   Near the outstretched arm (|det J| < ``SINGULAR``) 1/det J is replaced by
   det J / SINGULAR^2 (continuous, zero at the singularity).
3. Retreat. While retreating, tau = -J^T D J dq: a task-space damping D that stops the tip.
4. Torque rate, then torque: tau_i is clipped to tau_prev,i ± r_i dt, then to ±tau_max,i
   (tau_prev: the last step's output, 0 at the start). The result lies within both, because
   tau_prev does.

The tip's momentum is beyond the force limit's reach: a tip of effective mass Lambda_n = 1 /
(n^T J M^-1 J^T n) [kg] that meets a wall of stiffness k at speed v presses on it with
v sqrt(k Lambda_n) where nothing else acts (the paper's arm at its start pose, v = 5 cm/s,
k = 1e5 N/m: 53 N). The damping c_n takes some of that off; keep ``force_limit`` above it, or
approach slower.

The rule is written once (``_rule``, on scalars) and bound twice: to scalar helpers for numba
(``armrl.realtime.safety.rule_numba``, in the real-time kernels) and to ``jax.numpy`` (``step``:
a policy's JAX ``act`` and ``step``). With every limit at its default the layer returns the
commanded torques unchanged.
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.errors import ConfigError

SINGULAR = 1e-3  #: [m²] |det J| below which J^-T is regularised (q2 within ~0.5° of 0 here)


class SafetyLimits(NamedTuple):
    """What the layer allows (see the module docstring); every default leaves torques as
    commanded."""

    force_limit: float = math.inf  #: [N] F_max, the largest normal force
    torque_limit: tuple[float, float] = (math.inf, math.inf)  #: [N·m] tau_max per joint
    torque_rate_limit: tuple[float, float] = (math.inf, math.inf)  #: [N·m/s] r per joint
    force_gain: float = 1.0  #: [-] k_f, push taken off per newton over F_max
    force_damping: float = 2000.0  #: [N·s/m] c_n, damping on v_n while the force limit binds
    contact_threshold: float = 0.1  #: [N] F_c, F below this counts as out of contact
    contact_grace: float = math.inf  #: [s] T_grace out of contact before the retreat (inf: none)
    retreat_damping: float = 200.0  #: [N·s/m] D, task-space damping of the retreat


#: The limits as the kernels take them, one float64 each, in this order.
PACKED_FIELDS: tuple[str, ...] = (
    "force_limit",
    "force_gain",
    "force_damping",
    "contact_threshold",
    "contact_grace",
    "retreat_damping",
    "torque_limit_1",
    "torque_limit_2",
    "torque_rate_limit_1",
    "torque_rate_limit_2",
)

#: The layer's state as the kernels keep it (float64 each, zero at the start).
STATE_FIELDS: tuple[str, ...] = (
    "torque_1",  # [N·m] the last output
    "torque_2",
    "out_of_contact",  # [s]
    "touched",  # 0/1
    "retreating",  # 0/1
)

# May be infinite: the limit is off. The others must be finite.
_MAY_BE_INF = ("force_limit", "torque_limit", "torque_rate_limit", "contact_grace")


class SafetyState(NamedTuple):
    torque: Array  #: [N·m] the last output, (2,)
    out_of_contact: Array  #: [s] time F has been below the threshold
    touched: Array  #: 1.0 once F has reached the threshold
    retreating: Array  #: 1.0 once the retreat has started


def init() -> SafetyState:
    """The state at the start of a run: no torque, not touched, not retreating."""
    zero = jnp.zeros(())
    return SafetyState(jnp.zeros(2), zero, zero, zero)


def _check(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"safety.{name}", value, "must be a number")
    if math.isnan(value) or value < 0:
        raise ConfigError(f"safety.{name}", value, "must be >= 0")
    if math.isinf(value) and name.split("[")[0] not in _MAY_BE_INF:
        raise ConfigError(f"safety.{name}", value, "must be finite")
    return float(value)


def limits_of(
    value: SafetyLimits | Mapping[str, Any] | None, joints: int = 2
) -> SafetyLimits | None:
    """Checked limits from ``SafetyLimits``, a table of its fields (a per-joint field may be one
    number for every joint) or None (no layer); ``joints``: the arm's joint count (the two-link
    arm's 2; an arm from a file's n, ``armrl.realtime.arm``). A negative or NaN value, a wrong
    count or an unknown field raises ``ConfigError`` naming the field (exit status 2)."""
    if value is None:
        return None
    table = value._asdict() if isinstance(value, SafetyLimits) else dict(value)
    for name in table:
        if name not in SafetyLimits._fields:
            raise ConfigError(f"safety.{name}", table[name], f"one of {SafetyLimits._fields}")
    out = {}
    for name, raw in table.items():
        if name in ("torque_limit", "torque_rate_limit"):
            pair = (raw,) * joints if isinstance(raw, (int, float)) else tuple(raw)
            if len(pair) != joints:
                raise ConfigError(f"safety.{name}", raw, f"one number or one per joint ({joints})")
            out[name] = tuple(_check(f"{name}[{i}]", v) for i, v in enumerate(pair))
        else:
            out[name] = _check(name, raw)
    return SafetyLimits(**out)


def pack(limits: SafetyLimits) -> np.ndarray:
    """The limits as the kernels' float64 vector (``PACKED_FIELDS``)."""
    return np.asarray(_scalars(limits), np.float64)


def _scalars(limits: SafetyLimits) -> tuple[float, ...]:
    return (
        limits.force_limit,
        limits.force_gain,
        limits.force_damping,
        limits.contact_threshold,
        limits.contact_grace,
        limits.retreat_damping,
        *limits.torque_limit,
        *limits.torque_rate_limit,
    )


# The rule's scalar helpers, jax.numpy's here; ``bind`` gives the rule other ones.
_where, _maximum, _clip, _sin, _cos = jnp.where, jnp.maximum, jnp.clip, jnp.sin, jnp.cos


def _rule(fmax, kf, cn, threshold, grace, damping, tmax1, tmax2, rmax1, rmax2,
          dt, l1, l2, tau1, tau2, q1, q2, dq1, dq2, force, vn, nx, ny,
          prev1, prev2, out, touched, retreating):  # fmt: skip
    """The layer's step on scalars (module docstring, 1-4): ``(tau1, tau2, out, touched,
    retreating)``. Its helpers (``_where``, ``_maximum``, ``_clip``, ``_sin``, ``_cos``) are
    module globals: jax.numpy's, or a backend's through ``bind``."""
    s1, c1 = _sin(q1), _cos(q1)
    s12, c12 = _sin(q1 + q2), _cos(q1 + q2)
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    # 1. contact memory
    in_contact = force >= threshold
    touched = _where(in_contact, 1.0, touched)
    out = _where(in_contact, 0.0, out + dt)
    retreating = _where((touched > 0.5) & (out > grace), 1.0, retreating)
    # 2. normal-force limit: p = n . J^-T tau_c, cut to p_max along n
    det = j00 * j11 - j01 * j10
    inv = det / _maximum(det * det, SINGULAR * SINGULAR)
    fx = (j11 * tau1 - j10 * tau2) * inv
    fy = (j00 * tau2 - j01 * tau1) * inv
    push = nx * fx + ny * fy
    cap = (1.0 + kf) * fmax - kf * force - cn * vn
    cut = _maximum(push - cap, 0.0)
    t1 = tau1 - cut * (j00 * nx + j10 * ny)
    t2 = tau2 - cut * (j01 * nx + j11 * ny)
    # 3. retreat: tau = -J^T D J dq
    vx = j00 * dq1 + j01 * dq2
    vy = j10 * dq1 + j11 * dq2
    back = retreating > 0.5
    t1 = _where(back, -damping * (j00 * vx + j10 * vy), t1)
    t2 = _where(back, -damping * (j01 * vx + j11 * vy), t2)
    # 4. torque rate, then torque
    t1 = _clip(_clip(t1, prev1 - rmax1 * dt, prev1 + rmax1 * dt), -tmax1, tmax1)
    t2 = _clip(_clip(t2, prev2 - rmax2 * dt, prev2 + rmax2 * dt), -tmax2, tmax2)
    return t1, t2, out, touched, retreating


def bind(**helpers) -> types.FunctionType:
    """``_rule`` with its helpers bound: the same code object with other globals (the numba
    kernels bind scalar helpers, ``armrl.realtime.safety.rule_numba``)."""
    scope = {**_rule.__globals__, **helpers}
    return types.FunctionType(_rule.__code__, scope, "_rule", _rule.__defaults__)


def step(
    limits: SafetyLimits,
    state: SafetyState,
    torque: Array,
    q: Array,
    dq: Array,
    force: Array,
    normal_velocity: Array,
    normal: Array,
    l1: float,
    l2: float,
    dt: float,
) -> tuple[Array, SafetyState]:
    """One step of the layer in JAX: ``(torque [N·m], state)`` from the commanded ``torque``,
    q [rad], dq [rad/s], F [N], v_n [m/s] and n, for links ``l1``, ``l2`` [m] and the control
    period ``dt`` [s]."""
    t1, t2, out, touched, back = _rule(
        *_scalars(limits), dt, l1, l2, torque[0], torque[1], q[0], q[1], dq[0], dq[1],
        force, normal_velocity, normal[0], normal[1],
        state.torque[0], state.torque[1], state.out_of_contact, state.touched, state.retreating,
    )  # fmt: skip
    out_torque = jnp.stack([t1, t2])
    return out_torque, SafetyState(out_torque, out, touched, back)
