"""Wall clock to the first success: JAX PPO (``force-ppo``, seeds under vmap inside one jit)
against Stable-Baselines3 PPO (``armrl baseline ppo``, one env step per Python call), on the
same force task and success test, in the same run.

    python benchmarks/bench_rl.py [--jax-seeds 10] [--sb3-seeds 1] [--sb3-minutes 10] [--quick]
        [--jax-only] [--set KEY=VALUE ...]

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
from armrl.train import compiled
from armrl.train import ppo_force as pf

CHUNK = 1  #: [updates] between checks for the first success


def jax_ppo(seeds: int, sets: list[str] = ()) -> dict:
    """Train ``force-ppo`` on seeds 0..seeds-1 until every seed has succeeded once: the preset's
    programs (its seed groups, ``seeds_per_group``, one per device), each group's chunk
    compiled for its device in a thread of its own, beside the init program."""
    from concurrent.futures import ThreadPoolExecutor

    config = cfg.load(cfg.PPOForceConfig, "force-ppo", [f"seeds={seeds}", *sets])
    setup = ppo_setup(config, config.task.stiffness[0])
    budget = setup.updates(config.simulated_seconds)
    index = compiled.seed_index(seeds, config.seeds_per_group)
    devices = [jax.devices()[g % len(jax.devices())] for g in range(len(index))]
    started = time.perf_counter()
    keys = jax.vmap(jax.random.key)(jax.numpy.arange(seeds, dtype=jax.numpy.uint32))
    init = jax.jit(jax.vmap(lambda k: pf.init_carry(setup, k)))
    chunk = compiled.chunk_program(pf.LOOP, setup, CHUNK)
    shape = jax.eval_shape(init, keys)

    def group_shape(device):
        sharding = jax.sharding.SingleDeviceSharding(device)
        return jax.tree.map(
            lambda x: jax.ShapeDtypeStruct(
                (index.shape[1], *x.shape[1:]), x.dtype, sharding=sharding
            ),
            shape,
        )

    with ThreadPoolExecutor(len(index) + 1) as pool:
        init_job = pool.submit(lambda: init.lower(keys).compile())
        jobs = [pool.submit(lambda d=d: chunk.lower(group_shape(d)).compile()) for d in devices]
        carry = init_job.result()(keys)
        programs = [job.result() for job in jobs]
    compile_s = time.perf_counter() - started
    parts = [
        jax.device_put(jax.tree.map(lambda x, i=i: x[np.asarray(i)], carry), d)
        for i, d in zip(index, devices, strict=True)
    ]
    updates = 0
    while updates < budget:
        parts = [program(part) for program, part in zip(programs, parts, strict=True)]
        updates += CHUNK
        if all(np.all(np.asarray(part.first_success_steps) >= 0) for part in parts):
            break
    wall = time.perf_counter() - started
    first = np.full(seeds, -1)
    steps = np.zeros(seeds, np.int64)
    for i, part in zip(index, parts, strict=True):
        first[i] = np.asarray(part.first_success_steps)
        steps[i] = np.asarray(part.steps)
    return {
        "seeds": seeds,
        "groups": len(index),
        "succeeded": int(np.sum(first >= 0)),
        "simulated_s_to_first_success": float(np.mean(first[first >= 0])) * setup.block_seconds
        if np.any(first >= 0)
        else None,
        "per_seed_s": [round(float(f) * setup.block_seconds, 2) for f in first],
        "updates": updates,
        "compile_s": compile_s,
        "wall_clock_s": wall,
        "env_steps_per_s": int(steps.sum()) / wall,
        "env_steps_per_s_running": int(steps.sum()) / (wall - compile_s),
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
    parser.add_argument("--jax-only", action="store_true", help="JAX PPO alone, no SB3")
    parser.add_argument(
        "--set", action="append", default=[], help="a force-ppo field for JAX PPO, KEY=VALUE"
    )
    args = parser.parse_args()
    if args.quick:
        args.jax_seeds, args.sb3_seeds, args.sb3_minutes = 2, 1, 3.0
    print(f"jax {jax.__version__}; JAX PPO {args.jax_seeds} seeds, SB3 PPO {args.sb3_seeds}")
    sb3 = None if args.jax_only else sb3_ppo(args.sb3_seeds, args.sb3_minutes)
    if sb3 is not None:
        print(
            f"SB3 PPO: {sb3['succeeded']}/{sb3['seeds']} seeds succeed, "
            f"{sb3['wall_clock_s_per_seed']:.1f} s per seed, "
            f"{sb3['env_steps_per_s']:.0f} env steps/s, "
            f"first success after {sb3['simulated_s_to_first_success']} simulated s"
        )
    ours = jax_ppo(args.jax_seeds, args.set)
    print(
        f"JAX PPO: {ours['succeeded']}/{ours['seeds']} seeds succeed, {ours['wall_clock_s']:.1f} s "
        f"for all, {ours['env_steps_per_s']:.0f} env steps/s, first success after "
        f"{ours['simulated_s_to_first_success']} simulated s (mean); {ours['groups']} seed "
        f"groups, {ours['updates']} updates, compiling {ours['compile_s']:.1f} s, "
        f"{ours['env_steps_per_s_running']:.0f} env steps/s after it"
    )
    print(f"JAX PPO simulated s to each seed's first success: {ours['per_seed_s']}")
    if sb3 is None:
        return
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
