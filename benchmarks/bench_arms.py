"""Batched ``armrl.sim.arms`` against MuJoCo's ``mj_step`` on the same arm file, same machine.

    python benchmarks/bench_arms.py [--arms 1024] [--steps 1000] [--mujoco-steps 2000]
                                    [--integrator rk4] [--group 128]

For each arm in configs/arms/ (zero torque from random states, 1 ms steps): armrl's
``forward_dynamics`` on ``--arms`` arms, batch axis last (``armrl.sim.arms.lanes``: states of
shape (n, group)), ``--group`` arms at a time, each group in one compiled ``lax.scan`` (RK4, its
four stages a scan of their own, or semi-implicit Euler: dq += dt ddq, q += dt dq), against
MuJoCo stepping one arm on one thread with the same integrator (``RK4``, or ``Euler``:
semi-implicit, the damping implicit), in a C loop (``mujoco.rollout`` with one ``MjData``, one
thread) and from a Python loop of ``mj_step``. armrl's program is compiled with
``armrl.xla.wide_vectors()`` (AVX-512 where the CPU has it); "compile" is the first call's
seconds (tracing and XLA). The three are timed in turns, best of ``ROUNDS``. MuJoCo's
constraints are switched off (armrl's dynamics have none; joint limits would cost MuJoCo a
little). armrl computes in JAX's default float type (float32 unless ``JAX_ENABLE_X64=1``) with
armrl's polynomial sin/cos; MuJoCo in float64. Goal: the batch at >= 10x MuJoCo's single-thread
arm-steps/s for every arm.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import armrl.xla  # armrl's XLA option before JAX starts; wide_vectors
from armrl.sim import arms
from armrl.sim.arms import lanes
from armrl.sim.trig import sincos

ARMS = Path(__file__).resolve().parents[1] / "configs" / "arms"
FILES = {"paper-two-link.xml": "tip", "planar3.xml": "tip", "ur5e.xml": "flange",
         "panda.xml": "flange"}  # fmt: skip
DT = 1e-3  #: [s] step
#: Arms per group: the batch is stepped in groups of this many lanes, one group after another, so
#: that one group's arrays stay in the core's cache (1024 lanes at once spill it: the Panda ran
#: about 2.7x slower as one group of 1024 than as eight of 128, A/B in one process).
GROUP = 128
ROUNDS = 5  #: timed rounds, each of armrl, MuJoCo's C loop and mj_step from Python; best kept
RK4 = ((0.0, 1 / 6), (0.5, 2 / 6), (0.5, 2 / 6), (1.0, 1 / 6))  #: (c_i, b_i) of classical RK4


def best(f, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def simulate(arm: arms.Arm, q, dq, steps: int, integrator: str):
    """``steps`` zero-torque steps of every arm in the batch (q, dq: (n, arms))."""

    def accel(q, dq):
        return lanes.forward_dynamics(arm, q, dq, jnp.zeros_like(q), sincos=sincos)

    def euler(y, _):
        q, dq = y
        dq = dq + DT * accel(q, dq)
        return (q + DT * dq, dq), None

    def rk4(y, _):  # the four stages k = f(y + c dt k_prev) as a scan: f compiled once
        def stage(carry, tableau):
            (total_q, total_v), (k_q, k_v) = carry
            at, weight = tableau[0], tableau[1]
            q, dq = y[0] + at * DT * k_q, y[1] + at * DT * k_v
            k_q, k_v = dq, accel(q, dq)
            return ((total_q + weight * k_q, total_v + weight * k_v), (k_q, k_v)), None

        zeros = (jnp.zeros_like(y[0]), jnp.zeros_like(y[1]))
        (total, _), _ = jax.lax.scan(stage, (zeros, zeros), jnp.asarray(RK4, y[0].dtype))
        return (y[0] + DT * total[0], y[1] + DT * total[1]), None

    body = rk4 if integrator == "rk4" else euler
    return jax.lax.scan(body, (q, dq), None, length=steps)[0]


def grouped(arm: arms.Arm, q, dq, steps: int, integrator: str, group: int):
    """``simulate`` on the arms in groups of ``group`` lanes, one group after another
    (``lax.map``): states (n, arms) -> (arms / group, n, group) and back."""
    n, total = q.shape

    def split(x):
        return x.reshape(n, total // group, group).swapaxes(0, 1)

    def one(y):
        return simulate(arm, y[0], y[1], steps, integrator)

    out = jax.lax.map(one, (split(q), split(dq)))
    return tuple(x.swapaxes(0, 1).reshape(n, total) for x in out)


def bench_arm(
    name: str, tip: str, n_arms: int, steps: int, mj_steps: int, integrator: str, group: int
):
    import mujoco
    from mujoco import rollout

    arm = arms.load(ARMS / name, tip=tip)
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-1.0, 1.0, (n_arms, arm.dof))
    dq0 = rng.uniform(-1.0, 1.0, (n_arms, arm.dof))
    q, dq = jnp.asarray(q0.T), jnp.asarray(dq0.T)
    run = jax.jit(
        functools.partial(grouped, steps=steps, integrator=integrator, group=group),
        compiler_options=armrl.xla.wide_vectors(),
    )
    t0 = time.perf_counter()
    final = np.asarray(jax.block_until_ready(run(arm, q, dq))[0])
    compile_s = time.perf_counter() - t0
    assert np.isfinite(final).all()

    model = arms.compile_file(ARMS / name)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    model.opt.timestep = DT
    model.opt.integrator = (
        mujoco.mjtIntegrator.mjINT_RK4 if integrator == "rk4" else mujoco.mjtIntegrator.mjINT_EULER
    )
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q0[0], dq0[0]

    def python_loop():
        for _ in range(mj_steps):
            mujoco.mj_step(model, data)

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros((1, mujoco.mj_stateSize(model, spec)))
    mujoco.mj_getState(model, data, initial[0], spec)
    control = np.zeros((1, mj_steps, model.nu))
    one = [mujoco.MjData(model)]
    rollout.rollout(model, one, initial, control)
    times: dict[str, list[float]] = {"jax": [], "c": [], "py": []}
    for _ in range(ROUNDS):  # interleaved, so that a change of the machine's load hits all three
        times["jax"].append(best(lambda: jax.block_until_ready(run(arm, q, dq)), 1))
        times["c"].append(best(lambda: rollout.rollout(model, one, initial, control), 1))
        times["py"].append(best(python_loop, 1))
    t_jax, t_c, t_py = (min(times[k]) for k in ("jax", "c", "py"))
    return {
        "arm": f"{name} (n={arm.dof})",
        "armrl": n_arms * steps / t_jax,
        "mujoco_c": mj_steps / t_c,
        "mujoco_py": mj_steps / t_py,
        "compile": compile_s,
    }


def main() -> None:
    import mujoco

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--mujoco-steps", type=int, default=2000)
    parser.add_argument("--integrator", choices=("rk4", "euler"), default="rk4")
    parser.add_argument("--group", type=int, default=GROUP, help="lanes per group (see GROUP)")
    args = parser.parse_args()
    if args.group < 1 or args.arms % args.group:
        parser.error(f"--group {args.group}: must be >= 1 and divide --arms {args.arms}")
    dtype = jnp.zeros(()).dtype
    print(
        f"jax {jax.__version__}, mujoco {mujoco.__version__}, {platform.processor() or '?'}, "
        f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}; {args.integrator} at 1 ms, "
        f"{args.steps} steps (MuJoCo {args.mujoco_steps}), armrl in {dtype}, {args.arms} arms "
        f"in groups of {args.group}",
        flush=True,
    )
    head = (f"{'arm':24s} {'armrl batch':>14s} {'mujoco C loop':>14s} {'mj_step Python':>15s} "
            f"{'x C loop':>9s} {'x Python':>9s} {'compile':>8s}")  # fmt: skip
    print(head)
    print(f"{'':24s} {'arm-steps/s':>14s} {'steps/s':>14s} {'steps/s':>15s}")
    for name, tip in FILES.items():
        r = bench_arm(
            name, tip, args.arms, args.steps, args.mujoco_steps, args.integrator, args.group
        )
        print(
            f"{r['arm']:24s} {r['armrl'] / 1e6:12.3f} M {r['mujoco_c'] / 1e6:12.3f} M "
            f"{r['mujoco_py'] / 1e6:13.3f} M {r['armrl'] / r['mujoco_c']:9.1f} "
            f"{r['armrl'] / r['mujoco_py']:9.1f} {r['compile']:7.1f}s",
            flush=True,
        )


if __name__ == "__main__":
    main()
