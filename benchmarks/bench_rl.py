"""Wall clock to the first success: JAX PPO (``force-ppo``, seeds under vmap inside one jit)
against Stable-Baselines3 PPO (``armrl baseline ppo``, one env step per Python call), on the
same force task and success test, in the same run.

    python benchmarks/bench_rl.py [--jax-seeds 10] [--sb3-seeds 1] [--sb3-minutes 10] [--quick]

SB3 trains one seed at a time until its first successful episode; its wall clock for 10 seeds
is its mean per seed times 10. JAX PPO trains all its seeds at once, chunk by chunk, until
every seed has had a successful trial; its wall clock includes compiling. Both report env
steps/s (20 ms blocks, all env copies). The goal (docs/benchmarks.md): JAX's wall clock for
10 seeds at most 1/30 of SB3's. ``--quick``: 2 JAX seeds, one SB3 seed capped at 3 minutes
(a seed that does not succeed in its cap is reported, and no ratio).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl import config as cfg
from armrl.experiments.ppo_force import ppo_setup
from armrl.train import ppo_force as pf

CHUNK = 5  #: [updates] between checks for the first success


def jax_ppo(seeds: int) -> dict:
    """Train ``force-ppo`` on seeds 0..seeds-1 until every seed has succeeded once."""
    config = cfg.load(cfg.PPOForceConfig, "force-ppo", [f"seeds={seeds}"])
    setup = ppo_setup(config, config.task.stiffness[0])
    budget = setup.updates(config.simulated_seconds)
    started = time.perf_counter()
    keys = jax.vmap(jax.random.key)(jax.numpy.arange(seeds, dtype=jax.numpy.uint32))
    carry = jax.jit(jax.vmap(lambda k: pf.init_carry(setup, k)))(keys)
    chunk = jax.jit(jax.vmap(lambda c: pf.train_chunk(setup, c, CHUNK)))
    updates = 0
    while updates < budget:
        carry = jax.block_until_ready(chunk(carry))
        updates += CHUNK
        if np.all(np.asarray(carry.first_success_steps) >= 0):
            break
    wall = time.perf_counter() - started
    first = np.asarray(carry.first_success_steps)
    steps = int(np.asarray(carry.steps).sum())
    return {
        "seeds": seeds,
        "succeeded": int(np.sum(first >= 0)),
        "simulated_s_to_first_success": float(np.mean(first[first >= 0])) * setup.block_seconds
        if np.any(first >= 0)
        else None,
        "wall_clock_s": wall,
        "env_steps_per_s": steps / wall,
    }


def sb3_ppo(seeds: int, minutes: float) -> dict:
    """SB3 PPO on ``armrl/ForceTracking-v0`` (SB3's defaults), each seed stopped at its first
    success or after ``minutes``."""
    from armrl.baselines import train_seed

    rows = [
        train_seed("ppo", "force-tracking", s, 10_000_000, minutes, {}, stop_at_success=True)
        for s in range(seeds)
    ]
    hits = [r for r in rows if r["first_success_trial"] is not None]
    return {
        "seeds": seeds,
        "succeeded": len(hits),
        "simulated_s_to_first_success": float(
            np.mean([r["simulated_s_to_first_success"] for r in hits])
        )
        if hits
        else None,
        "wall_clock_s_per_seed": float(np.mean([r["wall_clock_s"] for r in rows])),
        "env_steps_per_s": float(np.mean([r["env_steps_per_s"] for r in rows])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jax-seeds", type=int, default=10)
    parser.add_argument("--sb3-seeds", type=int, default=1)
    parser.add_argument("--sb3-minutes", type=float, default=10.0)
    parser.add_argument("--quick", action="store_true", help="2 JAX seeds, 1 SB3 seed, 3 min")
    args = parser.parse_args()
    if args.quick:
        args.jax_seeds, args.sb3_seeds, args.sb3_minutes = 2, 1, 3.0
    print(f"jax {jax.__version__}; JAX PPO {args.jax_seeds} seeds, SB3 PPO {args.sb3_seeds}")
    sb3 = sb3_ppo(args.sb3_seeds, args.sb3_minutes)
    print(
        f"SB3 PPO: {sb3['succeeded']}/{sb3['seeds']} seeds succeed, "
        f"{sb3['wall_clock_s_per_seed']:.1f} s per seed, {sb3['env_steps_per_s']:.0f} env steps/s, "
        f"first success after {sb3['simulated_s_to_first_success']} simulated s"
    )
    ours = jax_ppo(args.jax_seeds)
    print(
        f"JAX PPO: {ours['succeeded']}/{ours['seeds']} seeds succeed, {ours['wall_clock_s']:.1f} s "
        f"for all, {ours['env_steps_per_s']:.0f} env steps/s, first success after "
        f"{ours['simulated_s_to_first_success']} simulated s (mean)"
    )
    if sb3["succeeded"] < sb3["seeds"] or ours["succeeded"] < ours["seeds"]:
        print("a seed did not succeed within its budget: no ratio")
        return
    sb3_all = ours["seeds"] * sb3["wall_clock_s_per_seed"]
    print(
        f"{ours['seeds']} seeds: SB3 {sb3_all:.0f} s (its mean per seed x {ours['seeds']}), "
        f"JAX {ours['wall_clock_s']:.0f} s: ratio {sb3_all / ours['wall_clock_s']:.1f}x "
        "(goal at 10 seeds: >= 30x)"
    )


if __name__ == "__main__":
    main()
