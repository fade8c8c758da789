"""A 1 kHz control loop around `armrl.realtime.RealtimeSRV`, with the simulator as the plant.

    armrl force-tracking --seeds 1 --trials 200 --out runs/rt     # something to load
    export XLA_FLAGS=--xla_cpu_multi_thread_eigen=false
    taskset -c 1 python examples/realtime_loop.py runs/rt

On hardware, replace `read_sensors` and `apply_torque` with your drivers; everything else stays.
"""

from __future__ import annotations

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from armrl import config as cfg
from armrl.experiments.paper_force import build_section4
from armrl.realtime import RealtimeSRV
from armrl.tasks import force_tracking as ft

PERIOD = 1e-3  # [s] the paper's 1 kHz loop


def main(run: str, seconds: float = 2.0) -> int:
    learner = RealtimeSRV.from_checkpoint(run, seed=0)
    learner.warmup()  # compile before the loop
    task, _, _ = build_section4(cfg.load(cfg.ForceTrackingConfig, f"{run}/config.toml"))
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a))  # the plant, as a constant
    plant_reset = jax.jit(lambda: ft.reset(task))
    state, obs = plant_reset()
    # Compile the simulator too, for the torque type the learner returns (float64 NumPy).
    jax.block_until_ready(plant_step(state, jnp.asarray(np.zeros(2))))

    def read_sensors():  # hardware: force sensor and encoders -> the six learner inputs
        return np.asarray(obs, np.float32)

    reward, late = 0.0, 0
    next_tick = time.perf_counter()
    for _ in range(round(seconds / PERIOD)):
        torque = learner.step(read_sensors(), reward)  # learn from r(k), act for period k
        # hardware: apply_torque(torque); here the simulator advances one period
        state, obs, r, failed, _ = plant_step(state, jnp.asarray(torque))
        reward = float(r)
        if bool(failed) or learner.failed:  # eq. 17's failure: reset the arm, keep the weights
            state, obs = plant_reset()
            reward = 0.0
            learner.reset()
        next_tick += PERIOD
        if time.perf_counter() > next_tick:
            late += 1
        # Sleep most of the slack, then spin: time.sleep alone overshoots by ~100 us here.
        slack = next_tick - time.perf_counter()
        if slack > 3e-4:
            time.sleep(slack - 3e-4)
        while time.perf_counter() < next_tick:
            pass
    print(f"{round(seconds / PERIOD)} periods, {late} late; last torque {torque} N·m")
    return late


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/rt")
