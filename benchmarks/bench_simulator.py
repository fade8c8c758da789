"""Simulator throughput: 10 s of simulated time at 1 ms, the arm on the 8 cm bore with contact.

Prints steps/s of one arm in a scanned loop, arm-steps/s of 1024 vmapped arms, and the ratio of
each against a straightforward NumPy per-step loop of the same model measured in the same run.
Goals: scanned single arm >= 100x the NumPy loop; 1024 arms >= 50M arm-steps/s with RK4.
Each integrator runs with XLA's sin/cos and with armrl's polynomial ones (``TwoLinkPlant.trig``);
the vmapped arms are compiled with XLA's default options ("vmap") and with 512-bit vectors
(``armrl.xla.wide_vectors()``, "wide").

    python benchmarks/bench_simulator.py [--arms 1024] [--seconds 10]

XLA settings are printed. ``--shard`` splits the vmapped arms over one XLA host device per core
(``--xla_force_host_platform_device_count``), so both cores work on the batch.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import platform
import sys
import time

if "--shard" in sys.argv:  # must precede the first jax import
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + f" --xla_force_host_platform_device_count={os.cpu_count()}"
    ).strip()

import jax
import jax.numpy as jnp
import numpy as np

import armrl.xla
from armrl.sim.dynamics import ArmParams
from armrl.sim.plants import TwoLinkPlant, initial_state, simulate, step
from armrl.sim.surfaces import place_surface, start_tip

Q0 = (math.radians(45.0), math.radians(-45.0))


def numpy_loop(steps: int, method: str, plant: TwoLinkPlant) -> tuple[float, np.ndarray]:
    """The baseline: the same arm, bore and integrator, one NumPy step at a time."""
    arm, bore = plant.arm, plant.surface
    l1, l2, m1, m2 = arm.l1, arm.l2, arm.m1, arm.m2
    center, radius, k = np.asarray(bore.center, float), float(bore.radius), float(bore.stiffness)
    tau = np.array([0.3, 0.1])

    def accel(q, dq):
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        mass = np.array(
            [
                [
                    l2 * l2 * m2 + 2 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2),
                    l2 * l2 * m2 + l1 * l2 * m2 * c2,
                ],
                [l2 * l2 * m2 + l1 * l2 * m2 * c2, l2 * l2 * m2],
            ]
        )
        h = m2 * l1 * l2 * s2
        bias = np.array([-h * dq[1] ** 2 - 2 * h * dq[0] * dq[1], h * dq[0] ** 2])
        a1, a12 = q[0], q[0] + q[1]
        tip = np.array(
            [l1 * math.cos(a1) + l2 * math.cos(a12), l1 * math.sin(a1) + l2 * math.sin(a12)]
        )
        jac = np.array(
            [
                [-l1 * math.sin(a1) - l2 * math.sin(a12), -l2 * math.sin(a12)],
                [l1 * math.cos(a1) + l2 * math.cos(a12), l2 * math.cos(a12)],
            ]
        )
        offset = tip - center
        dist = np.linalg.norm(offset)
        force = k * max(dist - radius, 0.0)
        contact = jac.T @ (-force * offset / dist)
        return np.linalg.solve(mass, tau + contact - bias)

    q, dq, dt = np.array(Q0), np.zeros(2), 1e-3
    start = time.perf_counter()
    for _ in range(steps):
        if method == "rk4":
            a1 = accel(q, dq)
            a2 = accel(q + 0.5 * dt * dq, dq + 0.5 * dt * a1)
            a3 = accel(q + 0.5 * dt * (dq + 0.5 * dt * a1), dq + 0.5 * dt * a2)
            a4 = accel(q + dt * (dq + 0.5 * dt * a2), dq + dt * a3)
            v2, v3, v4 = dq + 0.5 * dt * a1, dq + 0.5 * dt * a2, dq + dt * a3
            q = q + dt / 6 * (dq + 2 * v2 + 2 * v3 + v4)
            dq = dq + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        else:
            dq = dq + dt * accel(q, dq)
            q = q + dt * dq
    return (time.perf_counter() - start) / steps, q


def best_time(fn, repeats: int = 5) -> float:
    jax.block_until_ready(fn())  # compile and warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return min(times)


def measure_jax(plant: TwoLinkPlant, steps: int, arms: int) -> tuple[float, float, float]:
    """Seconds per step of one scanned arm, and arm-steps/s of ``arms`` vmapped arms compiled
    with XLA's default options and with ``armrl.xla.wide_vectors()``."""
    state = initial_state(plant, jnp.asarray(Q0))
    torques = jnp.tile(jnp.array([0.3, 0.1]), (steps, 1))
    single = jax.jit(lambda s, tau: simulate(plant, s, tau)[0])
    t_single = best_time(lambda: single(state, torques)) / steps
    batch_state = jax.tree.map(lambda x: jnp.broadcast_to(x, (arms, *jnp.shape(x))), state)
    if len(jax.devices()) > 1:
        mesh = jax.sharding.Mesh(jax.devices(), ("arms",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("arms"))
        batch_state = jax.device_put(batch_state, sharding)
    rates = []
    for options in ({}, armrl.xla.wide_vectors()):
        batch = jax.jit(
            jax.vmap(lambda s: simulate(plant, s, torques)[0]), compiler_options=options
        )
        rates.append(arms * steps / best_time(functools.partial(batch, batch_state), repeats=3))
    return t_single, *rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--numpy-steps", type=int, default=3000)
    parser.add_argument("--shard", action="store_true", help="one XLA device per core")
    args = parser.parse_args()
    steps = round(args.seconds / 1e-3)

    print(
        f"jax {jax.__version__}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cpus, x64={jax.config.jax_enable_x64}"
    )
    print(f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")
    print(f"{args.seconds:g} s at 1 ms = {steps} steps, two-link arm on the 8 cm bore, contact on")
    arm = ArmParams()
    surface = place_surface("circle", start_tip(arm, jnp.asarray(Q0)))
    header = f"{'integrator':<20} {'trig':<10} {'numpy us/step':>13} {'scan ns/step':>12}"
    header += f" {'scan x numpy':>12} {'vmap M/s':>9} {'vmap x numpy':>12}"
    header += f" {'wide M/s':>9} {'wide x numpy':>12}"
    print(header)
    for method in ("semi_implicit_euler", "rk4"):
        np_step, _ = numpy_loop(args.numpy_steps, method, TwoLinkPlant(arm=arm, surface=surface))
        for trig in ("xla", "polynomial"):
            plant = TwoLinkPlant(arm=arm, surface=surface, integrator=method, trig=trig)
            t_single, rate, wide = measure_jax(plant, steps, args.arms)
            print(
                f"{method:<20} {trig:<10} {np_step * 1e6:13.2f} {t_single * 1e9:12.1f}"
                f" {np_step / t_single:12.0f} {rate / 1e6:9.1f} {rate * np_step:12.0f}"
                f" {wide / 1e6:9.1f} {wide * np_step:12.0f}"
            )

    plant = TwoLinkPlant(arm=arm, surface=surface)

    one = jax.jit(lambda s, tau: step(plant, s, tau))
    s, tau = initial_state(plant, jnp.asarray(Q0)), jnp.array([0.3, 0.1])
    jax.block_until_ready(one(s, tau))
    calls = 2000
    start = time.perf_counter()
    for _ in range(calls):
        s = one(s, tau)
    jax.block_until_ready(s)
    per_call = (time.perf_counter() - start) / calls
    print(f"jitted single step called from Python: {per_call * 1e6:.1f} us/call")


if __name__ == "__main__":
    main()
