"""Training blocks/s of the TD force learner (``armrl.train.blocks``), as a ratio of a large
per-trial buffer to a small one in the same run.

    python benchmarks/bench_force_learner.py [--seeds 10] [--blocks 20000]

The per-trial buffers (metrics rows, actor snapshots) grow with ``max_trials``; the preset
``force-td`` keeps 6,000 trials. A block writes one row of each, so the rate should not depend
on the buffer size: the goal is a ratio of about 1 (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import time

import jax

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl import config as cfg
from armrl.experiments.force import force_setup
from armrl.train import blocks as bf


def rate(max_trials: int, seeds: int, blocks: int) -> tuple[float, float]:
    """(aggregated blocks/s, compile s) for ``blocks`` learning blocks of ``seeds`` seeds."""
    preset = cfg.load(cfg.ForceConfig, cfg.preset_path("force-td"), [f"max_trials={max_trials}"])
    setup = force_setup(preset, 100.0)
    keys = jax.random.split(jax.random.key(0), seeds)
    carry = jax.jit(jax.vmap(lambda k: bf.init_carry(setup, k)))(keys)
    run = jax.jit(jax.vmap(lambda c: bf.train_chunk(setup, c, blocks)))
    start = time.perf_counter()
    compiled = run.lower(carry).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(carry))  # warm
    start = time.perf_counter()
    jax.block_until_ready(compiled(carry))
    return seeds * blocks / (time.perf_counter() - start), compile_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--blocks", type=int, default=20000)
    args = parser.parse_args()
    period_ms = 1e3 * cfg.load(cfg.ForceConfig, cfg.preset_path("force-td")).control_period
    print(
        f"jax {jax.__version__}, {args.seeds} seeds, "
        f"{args.blocks} blocks of {period_ms:g} ms per seed"
    )
    small, c_small = rate(500, args.seeds, args.blocks)
    large, c_large = rate(6000, args.seeds, args.blocks)
    print(f"max_trials  500: {small / 1e3:7.1f}k blocks/s aggregated, compile {c_small:.2f} s")
    print(f"max_trials 6000: {large / 1e3:7.1f}k blocks/s aggregated, compile {c_large:.2f} s")
    print(f"6000 / 500: {large / small:.2f}x (goal: about 1, flat in the buffer size)")


if __name__ == "__main__":
    main()
