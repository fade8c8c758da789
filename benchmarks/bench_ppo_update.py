"""Time per update of ``force-ppo``'s compiled program (the rollout and PPO's update of every
seed, one vmapped batch), and the same program with the minibatch order drawn by
``jax.random.permutation`` in place of ``armrl.learn.ppo.permutation``, interleaved in one process.

    python benchmarks/bench_ppo_update.py [--seeds 10] [--rounds 6] [--warm 3]

Both programs start from the same carry (the preset's, after ``--warm`` updates) and must end
in the same bytes (printed). Per program: its compile time, and the median and minimum of the
wall clock and of the process's CPU time per update over ``--rounds`` x 3 calls, alternating
between the programs; the load average at the end. On a shared machine the CPU time is the
steadier figure.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import armrl.xla  # noqa: F401  (armrl's XLA option before JAX starts)
from armrl import config as cfg
from armrl.experiments.ppo_force import ppo_setup
from armrl.learn import ppo
from armrl.train import ppo_force as pf

CALLS = 3  #: [-] calls of a program per round


def digest(tree) -> str:
    h = hashlib.sha256()
    for leaf in jax.tree.leaves(tree):
        if jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        h.update(np.asarray(leaf).tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--warm", type=int, default=3, help="updates before the timed ones")
    args = parser.parse_args()
    config = cfg.load(cfg.PPOForceConfig, "force-ppo", [f"seeds={args.seeds}"])
    setup = ppo_setup(config, config.task.stiffness[0])
    keys = jax.vmap(jax.random.key)(jnp.arange(args.seeds, dtype=jnp.uint32))
    carry = jax.jit(jax.vmap(lambda k: pf.init_carry(setup, k)))(keys)
    ours = ppo.permutation
    programs = {}
    for name, permutation in (("jax.random.permutation", jax.random.permutation), ("ppo", ours)):
        ppo.permutation = permutation  # read when the update is traced
        started = time.perf_counter()
        jitted = jax.jit(jax.vmap(lambda c: pf.train_chunk(setup, c, 1)))
        programs[name] = (jitted.lower(carry).compile(), time.perf_counter() - started)
    ppo.permutation = ours
    program = next(iter(programs.values()))[0]
    for _ in range(args.warm):
        carry = program(carry)
    times = {name: [] for name in programs}
    for _ in range(args.rounds):
        for name, (program, _) in programs.items():
            jax.block_until_ready(program(carry))
            for _ in range(CALLS):
                wall, cpu = time.perf_counter(), time.process_time()
                jax.block_until_ready(program(carry))
                times[name].append((time.perf_counter() - wall, time.process_time() - cpu))
    print(f"jax {jax.__version__}; force-ppo, {args.seeds} seeds, one update per call")
    for name, (program, compile_s) in programs.items():
        wall, cpu = (np.array(times[name])[:, i] * 1e3 for i in (0, 1))
        print(
            f"{name}: compile {compile_s:.1f} s; per update wall {np.median(wall):.0f} ms "
            f"(min {wall.min():.0f}), CPU {np.median(cpu):.0f} ms (min {cpu.min():.0f}); "
            f"result {digest(program(carry))}"
        )
    print("load average: " + ", ".join(f"{x:.1f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
