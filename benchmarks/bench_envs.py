"""Env steps/s of armrl's Gymnasium envs, as ratios to gymnasium's Pendulum-v1 in the same run.

    python benchmarks/bench_envs.py [--seconds 3]

Rows: the stateful env stepped from Python, ``gymnasium.make_vec`` with 64 envs (env steps,
i.e. 64 per call), and the functional form under ``lax.scan`` + ``vmap`` (64 envs, 500 blocks).
One ForceTracking-v0 step is a 20 ms block of 20 physics steps; Pendulum-v1 is one step.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np

import armrl.envs

N_VEC = 64


def stateful_rate(env_id: str, seconds: float, **kwargs) -> float:
    env = gymnasium.make(env_id, **kwargs)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    for _ in range(20):  # compile and warm up
        env.step(action)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_rate(env_id: str, seconds: float) -> float:
    vec = gymnasium.make_vec(env_id, num_envs=N_VEC, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    actions = np.zeros((N_VEC, *vec.single_action_space.shape), np.float32)
    for _ in range(5):
        vec.step(actions)
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        vec.step(actions)
        calls += 1
    return calls * N_VEC / (time.perf_counter() - start)


def functional_rate(blocks: int = 500) -> float:
    func = armrl.envs.ForceTrackingFuncEnv()

    def rollout(x):
        def body(s, _):  # the action depends on the env index, so vmap cannot fold the batch
            n = func.transition(s, jnp.full(2, 1e-3) * x, None)
            return n, func.reward(s, None, n)

        return jax.lax.scan(body, func.initial(None), None, length=blocks)[1]

    run = jax.jit(jax.vmap(rollout))
    run(jnp.arange(N_VEC)).block_until_ready()
    start = time.perf_counter()
    run(jnp.arange(N_VEC)).block_until_ready()
    return N_VEC * blocks / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    pendulum = stateful_rate("Pendulum-v1", args.seconds)
    rows = [("Pendulum-v1, stateful (baseline)", pendulum)]
    for env_id in armrl.envs.ENV_IDS:
        rows.append((f"{env_id}, stateful", stateful_rate(env_id, args.seconds)))
    rows.append(
        (
            f"armrl/ForceTracking-v0, make_vec x{N_VEC}",
            vector_rate(armrl.envs.ENV_IDS[0], args.seconds),
        )
    )
    rows.append((f"ForceTrackingFuncEnv, scan+vmap x{N_VEC}", functional_rate()))
    print(f"{'env':48s} {'env steps/s':>12s} {'x Pendulum':>11s} {'physics steps/s':>16s}")
    for name, rate in rows:
        physics = rate * (1 if "Pendulum" in name else (20 if "Force" in name else 10))
        print(f"{name:48s} {rate:12.0f} {rate / pendulum:11.2f} {physics:16.0f}")


if __name__ == "__main__":
    main()
