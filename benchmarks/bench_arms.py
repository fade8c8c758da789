"""Batched ``armrl.sim.arms`` against MuJoCo's ``mj_step`` on the same arm file, same machine.

    python benchmarks/bench_arms.py [--arms 1024] [--steps 1000] [--mujoco-steps 2000]
                                    [--integrator rk4]

For each arm in configs/arms/ (zero torque from random states, 1 ms steps): armrl's
``forward_dynamics`` on ``--arms`` arms at once, batch axis last (``armrl.sim.arms.lanes``:
states of shape (n, arms)), in one compiled ``lax.scan`` (RK4, or semi-implicit Euler:
dq += dt ddq, q += dt dq), against MuJoCo stepping one arm on one thread
with the same integrator (``RK4``, or ``Euler``: semi-implicit, the damping implicit), in a C
loop (``mujoco.rollout`` with one ``MjData``, one thread) and from a Python loop of
``mj_step``. MuJoCo's constraints are switched off (armrl's dynamics have none; joint limits
would cost MuJoCo a little). armrl computes in JAX's default float type (float32 unless
``JAX_ENABLE_X64=1``) with armrl's polynomial sin/cos; MuJoCo in float64. Goal: the batch at
>= 10x MuJoCo's single-thread arm-steps/s for every arm.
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

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl.sim import arms
from armrl.sim.arms import lanes
from armrl.sim.trig import sincos

ARMS = Path(__file__).resolve().parents[1] / "configs" / "arms"
FILES = {"paper-two-link.xml": "tip", "planar3.xml": "tip", "ur5e.xml": "flange",
         "panda.xml": "flange"}  # fmt: skip
DT = 1e-3  #: [s] step


def best(f, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


@functools.partial(jax.jit, static_argnames=("steps", "integrator"))
def simulate(arm: arms.Arm, q, dq, steps: int, integrator: str):
    """``steps`` zero-torque steps of every arm in the batch (q, dq: (n, arms))."""

    def accel(q, dq):
        return lanes.forward_dynamics(arm, q, dq, jnp.zeros_like(q), sincos=sincos)

    def euler(y, _):
        q, dq = y
        dq = dq + DT * accel(q, dq)
        return (q + DT * dq, dq), None

    def rk4(y, _):
        q, dq = y
        k1q, k1v = dq, accel(q, dq)
        k2q, k2v = dq + 0.5 * DT * k1v, accel(q + 0.5 * DT * k1q, dq + 0.5 * DT * k1v)
        k3q, k3v = dq + 0.5 * DT * k2v, accel(q + 0.5 * DT * k2q, dq + 0.5 * DT * k2v)
        k4q, k4v = dq + DT * k3v, accel(q + DT * k3q, dq + DT * k3v)
        q = q + DT / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        return (q, dq + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)), None

    body = rk4 if integrator == "rk4" else euler
    return jax.lax.scan(body, (q, dq), None, length=steps)[0]


def bench_arm(name: str, tip: str, n_arms: int, steps: int, mj_steps: int, integrator: str):
    import mujoco
    from mujoco import rollout

    arm = arms.load(ARMS / name, tip=tip)
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-1.0, 1.0, (n_arms, arm.dof))
    dq0 = rng.uniform(-1.0, 1.0, (n_arms, arm.dof))
    q, dq = jnp.asarray(q0.T), jnp.asarray(dq0.T)
    t0 = time.perf_counter()
    jax.block_until_ready(simulate(arm, q, dq, steps, integrator))
    compile_s = time.perf_counter() - t0
    t_jax = best(lambda: jax.block_until_ready(simulate(arm, q, dq, steps, integrator)))
    final = np.asarray(simulate(arm, q, dq, steps, integrator)[0])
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
    t_c = best(lambda: rollout.rollout(model, one, initial, control))
    t_py = best(python_loop)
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
    args = parser.parse_args()
    dtype = jnp.zeros(()).dtype
    print(
        f"jax {jax.__version__}, mujoco {mujoco.__version__}, {platform.processor() or '?'}, "
        f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}; {args.integrator} at 1 ms, "
        f"{args.steps} steps (MuJoCo {args.mujoco_steps}), armrl in {dtype}, {args.arms} arms",
        flush=True,
    )
    head = (f"{'arm':24s} {'armrl batch':>14s} {'mujoco C loop':>14s} {'mj_step Python':>15s} "
            f"{'x C loop':>9s} {'x Python':>9s} {'compile':>8s}")  # fmt: skip
    print(head)
    print(f"{'':24s} {'arm-steps/s':>14s} {'steps/s':>14s} {'steps/s':>15s}")
    for name, tip in FILES.items():
        r = bench_arm(name, tip, args.arms, args.steps, args.mujoco_steps, args.integrator)
        print(
            f"{r['arm']:24s} {r['armrl'] / 1e6:12.2f} M {r['mujoco_c'] / 1e6:12.3f} M "
            f"{r['mujoco_py'] / 1e6:13.3f} M {r['armrl'] / r['mujoco_c']:9.1f} "
            f"{r['armrl'] / r['mujoco_py']:9.1f} {r['compile']:7.1f}s",
            flush=True,
        )


if __name__ == "__main__":
    main()
