"""Fixed-step integrators for second-order systems ddq = accel(q, dq), as pure step functions.

An integrator maps ``(accel, q, dq, dt) -> (q, dq)``. ``integrate`` applies one of them over
``substeps`` equal sub-steps of a control period ``dt`` with the inputs held (zero-order hold).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
from jax import Array

Accel = Callable[[Array, Array], Array]


def semi_implicit_euler(accel: Accel, q: Array, dq: Array, dt: float) -> tuple[Array, Array]:
    """Symplectic (semi-implicit) Euler: dq' = dq + dt·a(q, dq), then q' = q + dt·dq'."""
    dq_next = dq + dt * accel(q, dq)
    return q + dt * dq_next, dq_next


def rk4(accel: Accel, q: Array, dq: Array, dt: float) -> tuple[Array, Array]:
    """Classical fourth-order Runge-Kutta on the state (q, dq)."""
    half = 0.5 * dt
    a1 = accel(q, dq)
    q2, v2 = q + half * dq, dq + half * a1
    a2 = accel(q2, v2)
    q3, v3 = q + half * v2, dq + half * a2
    a3 = accel(q3, v3)
    q4, v4 = q + dt * v3, dq + dt * a3
    a4 = accel(q4, v4)
    sixth = dt / 6.0
    return (
        q + sixth * (dq + 2.0 * v2 + 2.0 * v3 + v4),
        dq + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
    )


INTEGRATORS: dict[str, Callable[..., tuple[Array, Array]]] = {
    "semi_implicit_euler": semi_implicit_euler,
    "rk4": rk4,
}

#: Sub-step counts up to this are unrolled (fewer, fatter XLA ops); more use a fori_loop.
_MAX_UNROLL = 8


def integrate(
    accel: Accel,
    q: Array,
    dq: Array,
    dt: float,
    substeps: int = 1,
    method: str = "semi_implicit_euler",
) -> tuple[Array, Array]:
    """Advance (q, dq) by ``dt`` in ``substeps`` steps of ``method`` (a key of ``INTEGRATORS``)."""
    try:
        step = INTEGRATORS[method]
    except KeyError:
        raise ValueError(
            f"integrator: unknown method {method!r}; allowed: {sorted(INTEGRATORS)}"
        ) from None
    if substeps < 1:
        raise ValueError(f"substeps: must be >= 1, got {substeps}")
    h = dt / substeps
    if substeps <= _MAX_UNROLL:
        for _ in range(substeps):
            q, dq = step(accel, q, dq, h)
        return q, dq
    return jax.lax.fori_loop(0, substeps, lambda _, s: step(accel, *s, h), (q, dq))
