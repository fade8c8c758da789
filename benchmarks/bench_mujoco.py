"""MuJoCo's step against armrl's, one arm and batched, in the same run.

    python benchmarks/bench_mujoco.py [--arms 1024] [--steps 2000]

The paper arm on the 8 cm bore at 100 N/m with RK4 at 1 ms, zero torque (the arm slides on the
spring surface). One arm: ``mj_step`` from Python (what ``armrl evaluate --plant mujoco``
calls, plus its reading) against a jitted ``armrl.sim.plants.step`` called from Python and the
same step scanned in one compiled loop. Batched: ``mujoco.rollout`` (MuJoCo's threaded C
rollout, one thread per core) against armrl's vmapped scan, ``--arms`` arms each.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl.sim import plants
from armrl.sim.plants import TwoLinkPlant
from armrl.tasks import force_tracking as ft


def best(f, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    import mujoco
    from mujoco import rollout

    from armrl.mujoco.plant import MujocoArm

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    task = ft.make_params("circle", 100.0, plant=TwoLinkPlant(integrator="rk4"))
    plant = task.plant
    arm = MujocoArm(plant)
    arm.reset(np.asarray(task.q0))
    zero = np.zeros(2)
    steps = args.steps

    def mujoco_loop():
        for _ in range(steps):
            arm.step(zero)

    def mujoco_loop_reading():
        for _ in range(steps):
            arm.step(zero)
            arm.reading()

    def mujoco_raw():
        for _ in range(steps):
            mujoco.mj_step(arm.model, arm.data)

    state0 = plants.initial_state(plant, task.q0)
    one = jax.jit(lambda s: plants.step(plant, s, jnp.zeros(2)))
    one(state0).q.block_until_ready()

    def armrl_calls():
        s = state0
        for _ in range(steps):
            s = one(s)
        s.q.block_until_ready()

    scan = jax.jit(
        lambda s: jax.lax.scan(lambda c, _: (plants.step(plant, c, jnp.zeros(2)), None), s,
                               None, length=steps)[0]
    )  # fmt: skip
    scan(state0).q.block_until_ready()
    print(f"jax {jax.__version__}, mujoco {mujoco.__version__}, {os.cpu_count()} cpus; "
          f"RK4 at 1 ms on the bore, {steps} steps")  # fmt: skip
    rows = [
        ("mj_step from Python", best(mujoco_raw)),
        ("MujocoArm.step (mj_step + mj_forward)", best(mujoco_loop)),
        ("MujocoArm.step + reading()", best(mujoco_loop_reading)),
        ("armrl jitted step from Python", best(armrl_calls)),
        ("armrl scan (one compiled loop)", best(lambda: scan(state0).q.block_until_ready())),
    ]
    base = rows[0][1]
    print(f"{'one arm':40s} {'us/step':>9s} {'x mj_step':>10s}")
    for name, seconds in rows:
        print(f"{name:40s} {1e6 * seconds / steps:9.2f} {base / seconds:10.2f}")

    n = args.arms
    threads = os.cpu_count() or 1
    datas = [mujoco.MjData(arm.model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros(mujoco.mj_stateSize(arm.model, spec))
    mujoco.mj_getState(arm.model, arm.data, initial, spec)
    initial = np.tile(initial, (n, 1))
    control = np.zeros((n, steps, arm.model.nu))
    rollout.rollout(arm.model, datas, initial, control)  # warm the thread pool
    t_roll = best(lambda: rollout.rollout(arm.model, datas, initial, control), 2)
    states = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), state0)
    batched = jax.jit(jax.vmap(scan))
    batched(states).q.block_until_ready()
    t_vmap = best(lambda: batched(states).q.block_until_ready(), 2)
    print(f"{'batched, ' + str(n) + ' arms':40s} {'arm-steps/s':>12s} {'x mujoco':>9s}")
    print(f"{'mujoco.rollout (' + str(threads) + ' threads)':40s} "
          f"{n * steps / t_roll / 1e6:10.2f} M {1.0:9.2f}")  # fmt: skip
    print(f"{'armrl vmap + scan':40s} {n * steps / t_vmap / 1e6:10.2f} M {t_roll / t_vmap:9.2f}")


if __name__ == "__main__":
    main()
