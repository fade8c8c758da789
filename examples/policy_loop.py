"""A 1 kHz control loop around a trained policy file, with the simulator as the plant: the TD
force policy of `armrl train --config force-td` pressing 1 N on the 8 cm bore.

    armrl train --config force-td --out runs/force-td          # or any run with policies/
    export XLA_FLAGS=--xla_cpu_multi_thread_eigen=false
    taskset -c 1 python examples/policy_loop.py runs/force-td/policies/k100/seed0.policy

On hardware, replace `read_sensors` and `apply_torque` with your drivers; everything else stays.
The policy needs the joint angles and rates, the normal force and the surface frame at the tip
(the 11 numbers of `armrl.realtime.policy`).
"""

from __future__ import annotations

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from armrl.policy import ForceObservation
from armrl.realtime.policy import RealtimePolicy, pack_observation
from armrl.tasks import force_tracking as ft
from armrl.train import evaluate as ev

PERIOD = 1e-3  # [s] one physics step of the policy's training


def main(path: str, seconds: float = 10.0) -> float:
    controller = RealtimePolicy.load(path)
    controller.warmup()  # compile before the loop
    header = controller.policy.header
    task = ev.force_task(header, ev.task_config(header))  # the simulated plant: the trained task
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a))
    sensors = jax.jit(lambda s: ForceObservation.of_task(task, s))  # the simulated readings
    state, _ = ft.reset(task)
    jax.block_until_ready(plant_step(state, jnp.zeros(2)))

    def read_sensors() -> np.ndarray:  # hardware: encoders and the force sensor
        return pack_observation(sensors(state))

    errors, late = [], 0
    next_tick = time.perf_counter()
    for _ in range(round(seconds / PERIOD)):
        torque = controller.act(read_sensors())
        # hardware: apply_torque(torque); here the simulator advances one step
        state, _, _, failed, info = plant_step(state, jnp.asarray(torque))
        errors.append(abs(float(info.force) - task.desired_force))
        if bool(failed):
            print(f"the run ended after {len(errors) * PERIOD:.3f} s")
            break
        next_tick += PERIOD
        if time.perf_counter() > next_tick:
            late += 1
        # Sleep most of the slack, then spin: time.sleep alone overshoots by ~100 us here.
        slack = next_tick - time.perf_counter()
        if slack > 3e-4:
            time.sleep(slack - 3e-4)
        while time.perf_counter() < next_tick:
            pass
    mean = float(np.mean(errors))
    print(
        f"{len(errors)} steps, {late} late; mean |F - Fd| {mean:.4f} N "
        f"(Fd = {task.desired_force} N)"
    )
    return mean


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 10.0)
