"""Training throughput against the seed count, on whatever device JAX finds (CPU or GPU).

    python benchmarks/bench_scale.py [--max-seeds 65536] [--steps 200] [--blocks 20]

Two learners, each one compiled chunk vmapped over the seeds (the seeds sharded over JAX's
devices on an accelerator, ``armrl.train.engine.device_groups``):
* the paper's SRV learner (``armrl.train.srv_force``): at least ``--steps`` 1 ms
  learning steps per seed (plant, actor and critic, both updates, trial bookkeeping), more for
  few seeds so that a call's fixed cost does not set the rate;
* the TD force learner (``armrl.train.blocks``, the ``force-td`` preset at 100 N/m with a
  100-trial buffer): at least ``--blocks`` 5 ms blocks per seed, likewise.
For 1, 16, 256, ... seeds up to ``--max-seeds``, prints steps (blocks) per second summed over the
seeds, the compile time, and the memory: the device's peak bytes in use where JAX reports it
(GPU), else the process's peak resident set (CPU). Goals on one H100-class GPU
(docs/benchmarks.md): >= 1e9 SRV learner-steps/s and >= 1e8 TD blocks/s.
"""

from __future__ import annotations

import argparse
import resource
import time

import jax
import jax.numpy as jnp

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl import config as cfg
from armrl.experiments.force import force_setup
from armrl.learn import srv
from armrl.tasks import force_tracking as ft
from armrl.train import blocks as bf
from armrl.train import engine
from armrl.train import srv_force as pf


def memory_mib() -> float:
    stats = jax.devices()[0].memory_stats() if engine.on_accelerator() else None
    if stats and "peak_bytes_in_use" in stats:
        return stats["peak_bytes_in_use"] / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def timed(run, carry) -> tuple[float, float]:
    """(compile s, run s): the first call of ``run`` less the second, and the second."""
    start = time.perf_counter()
    jax.block_until_ready(run(carry))
    first = time.perf_counter() - start
    start = time.perf_counter()
    jax.block_until_ready(run(carry))
    seconds = time.perf_counter() - start
    return max(first - seconds, 0.0), seconds


def srv_rate(seeds: int, steps: int) -> tuple[float, float]:
    task = ft.make_params("circle", 100.0)
    config = srv.SRVConfig()
    keys = jax.vmap(jax.random.key)(jnp.arange(seeds, dtype=jnp.uint32))
    carry = jax.jit(jax.vmap(lambda k: pf.init_carry(task, config, k)))(keys)
    chunk = pf.make_chunk(config, steps)
    hyper = pf.traced_values(config)
    groups = engine.device_groups(seeds)
    if groups is None:
        groups = engine.seed_groups(seeds, seeds)  # one batch: the scaling of a vmapped chunk

    def run(c):
        return engine.run_grouped(chunk, c, groups, task, hyper, 10**9, 10_000)[0]

    compile_s, seconds = timed(run, carry)
    return seeds * steps / seconds, compile_s


def td_rate(seeds: int, blocks: int) -> tuple[float, float]:
    preset = cfg.load(cfg.ForceConfig, cfg.preset_path("force-td"), ["max_trials=100"])
    setup = force_setup(preset, 100.0)
    keys = jax.vmap(jax.random.key)(jnp.arange(seeds, dtype=jnp.uint32))
    carry = jax.jit(jax.vmap(lambda k: bf.init_carry(setup, k)))(keys)
    chunk = jax.jit(jax.vmap(lambda c: bf.train_chunk(setup, c, blocks)))
    groups = engine.device_groups(seeds)
    run = chunk if groups is None else (lambda c: engine.run_grouped(chunk, c, groups))
    compile_s, seconds = timed(run, carry)
    return seeds * blocks / seconds, compile_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-seeds", type=int, default=65_536)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--blocks", type=int, default=20)
    args = parser.parse_args()
    devices = jax.devices()
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, {len(devices)} device(s): "
          f"{devices[0].device_kind}")  # fmt: skip
    print(f"{'seeds':>7s} {'SRV steps/s':>13s} {'compile':>8s} {'TD blocks/s':>13s} "
          f"{'compile':>8s} {'memory':>10s}")  # fmt: skip
    seeds = 1
    while seeds <= args.max_seeds:
        # Long enough chunks that a call's fixed cost does not set the rate of few seeds.
        s_rate, s_compile = srv_rate(seeds, max(args.steps, min(20_000, 2_000_000 // seeds)))
        t_rate, t_compile = td_rate(seeds, max(args.blocks, min(4_000, 400_000 // seeds)))
        print(f"{seeds:7d} {s_rate:13.3e} {s_compile:7.2f}s {t_rate:13.3e} {t_compile:7.2f}s "
              f"{memory_mib():8.0f} MiB", flush=True)  # fmt: skip
        seeds *= 16 if seeds < 4096 else 4


if __name__ == "__main__":
    main()
