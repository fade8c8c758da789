"""Where the batched simulator's time goes: 1024 vmapped arms, 2000 steps at 1 ms, one core.

    taskset -c 0 python benchmarks/simulator_anatomy.py

Each row is ``forward_dynamics_with_tip_force`` (or free ``forward_dynamics``) under one
integrator and one sin/cos (``armrl.sim.trig``: XLA's, or the polynomial one), with a variant
of the bore's contact law: the law as armrl writes it
(``armrl.sim.surfaces.tip_force``: a square root and a division), the same law through one
reciprocal square root, and a zero force (the tip kinematics and J still computed). Ratios are
against the free arm with the same integrator, in the same run.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl.sim import dynamics, integrators
from armrl.sim.dynamics import ArmParams
from armrl.sim.surfaces import place_surface, start_tip, tip_force
from armrl.sim.trig import SINCOS

Q0 = (math.radians(45.0), math.radians(-45.0))
ARM = ArmParams()
BORE = place_surface("circle", start_tip(ARM, jnp.asarray(Q0)))
STEPS, ARMS = 2000, 1024


def rate(accel, method: str) -> float:
    """Arm-steps/s [M] of ARMS vmapped arms scanned STEPS steps."""

    def body(state, _):
        return integrators.integrate(accel, *state, 1e-3, 1, method), None

    run = jax.jit(jax.vmap(lambda q, dq: jax.lax.scan(body, (q, dq), None, length=STEPS)[0]))
    q, dq = jnp.tile(jnp.asarray(Q0), (ARMS, 1)), jnp.zeros((ARMS, 2))
    jax.block_until_ready(run(q, dq))
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        jax.block_until_ready(run(q, dq))
        best = min(best, time.perf_counter() - start)
    return ARMS * STEPS / best / 1e6


def bore_rsqrt(x, y):
    """The bore's law F = k max(d - R, 0) along the radius, through rsqrt(d²)."""
    ox, oy = x - BORE.center[0], y - BORE.center[1]
    inv = jax.lax.rsqrt(ox * ox + oy * oy + 1e-12)
    scale = -BORE.stiffness * jnp.maximum(1.0 - BORE.radius * inv, 0.0)
    return scale * ox, scale * oy


def main() -> None:
    tau = jnp.array([0.3, 0.1])
    laws = {
        "contact, sqrt and divide (armrl)": lambda x, y: tip_force(BORE, x, y),
        "contact, one rsqrt": bore_rsqrt,
        "contact, zero force": lambda x, y: (0.0 * x, 0.0 * y),
    }
    print(f"jax {jax.__version__}; {ARMS} arms x {STEPS} steps, one device")
    print(f"{'integrator':20s} {'trig':10s} {'variant':34s} {'arm-steps/s':>12s} {'x free':>7s}")
    for method in ("semi_implicit_euler", "rk4"):
        for trig_name, sincos in SINCOS.items():
            free = rate(
                lambda q, dq, sc=sincos: dynamics.forward_dynamics(ARM, q, dq, tau, sc), method
            )
            row = f"{method:20s} {trig_name:10s}"
            print(f"{row} {'free motion (2 sin/cos per stage)':34s} {free:10.1f} M {1:7.2f}")
            for name, law in laws.items():
                r = rate(
                    lambda q, dq, law=law, sc=sincos: dynamics.forward_dynamics_with_tip_force(
                        ARM, q, dq, tau, law, sc
                    ),
                    method,
                )
                print(f"{row} {name:34s} {r:10.1f} M {r / free:7.2f}")


if __name__ == "__main__":
    main()
