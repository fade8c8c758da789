"""Per-call latency of the real-time learner from Python.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 1 python benchmarks/bench_realtime.py

Prints median, p99, p99.9 and max over ``--calls`` calls of ``step`` (learn + act) and of
``act`` alone, with the simulator as the plant between calls (not timed), for the numba
controller (``RealtimeSRV``) and, as the baseline of the same run, the jitted JAX one
(``JaxRealtimeSRV``); then the cost of one noise-block refill (one call in ``noise_block``).
Goals: step median <= 20 us and p99.9 <= 250 us; act median <= 10 us.
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from armrl.learn import srv
from armrl.realtime import JaxRealtimeSRV, RealtimeSRV
from armrl.tasks import force_tracking as ft


def summarize(name: str, seconds: np.ndarray) -> None:
    us = seconds * 1e6
    print(
        f"{name:<26} median {np.median(us):7.1f} us  p99 {np.percentile(us, 99):7.1f} us  "
        f"p99.9 {np.percentile(us, 99.9):7.1f} us  max {us.max():8.1f} us"
    )


def measure(rt, calls: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-call seconds of ``step`` and of ``act``, the simulator stepping between calls."""
    rt.warmup()
    task = ft.make_params("circle")
    plant_step = jax.jit(ft.step)
    state, obs = ft.reset(task)
    obs = np.asarray(obs, np.float32)
    step_times = np.empty(calls)
    act_times = np.empty(calls)
    reward = 0.0
    gc.disable()
    try:
        for i in range(calls):
            start = time.perf_counter()
            action = rt.step(obs, reward)
            step_times[i] = time.perf_counter() - start
            start = time.perf_counter()
            rt.act(obs)
            act_times[i] = time.perf_counter() - start
            state, obs_j, r, failed, _ = plant_step(task, state, jnp.asarray(action))
            obs, reward = np.asarray(obs_j, np.float32), float(r)
            if bool(failed) or rt.failed:
                state, obs_j = ft.reset(task)
                obs, reward = np.asarray(obs_j, np.float32), 0.0
                rt.reset()
    finally:
        gc.enable()
    return step_times, act_times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args()
    print(
        f"jax {jax.__version__}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, "
        f"affinity {sorted(os.sched_getaffinity(0))}"
    )
    config = srv.SRVConfig()
    medians = {}
    for name, cls in (("numba", RealtimeSRV), ("jax", JaxRealtimeSRV)):
        rt = cls(config, srv.init(config, jax.random.key(0)), jax.random.key(1))
        step_times, act_times = measure(rt, args.calls)
        summarize(f"{name} step (learn+act)", step_times)
        summarize(f"{name} act", act_times)
        medians[name] = np.median(step_times), np.median(act_times)
    print(
        f"numba / jax median: step {medians['numba'][0] / medians['jax'][0]:.3f}x, "
        f"act {medians['numba'][1] / medians['jax'][1]:.3f}x"
    )
    rt = RealtimeSRV(config, srv.init(config, jax.random.key(0)), jax.random.key(1))
    rt.warmup()
    refills = np.empty(200)
    for i in range(refills.size):
        start = time.perf_counter()
        rt.refill()
        refills[i] = time.perf_counter() - start
    summarize(f"noise refill ({rt._block} calls)", refills)


if __name__ == "__main__":
    main()
