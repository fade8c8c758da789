"""Per-call latency of a force policy on an arm from a file in a 1 kHz loop
(``armrl.realtime.arm.RealtimeArmPolicy.act``), on each shipped arm's preset.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 1 \
        python benchmarks/bench_realtime_arm.py --calls 100000 [--arms ur5e panda] [--safety]

Per arm (force-hybrid-ur5e, force-hybrid-panda: fresh actor weights, the cost does not depend
on their values): median, p99, p99.9 and max over ``--calls`` calls of ``act`` (numba: the
observation's length check and one kernel call), with ``--safety`` also with the safety layer
(a second row), the arm
stepping in MuJoCo between calls (not timed) and the model's quantities (p, a, J, J_w, c + g)
from ``armrl.sim.arms`` (not timed: a robot's model interface supplies them). Beside it the
median of the policy's jitted JAX step (``armrl.policy.file_arm.step``) and of the jitted
``model_terms`` on the same states, 2,000 calls each. A new 10 s run every 10,000 calls.
Then ``back to back``: ``--calls`` calls of ``act`` on the last observation, nothing between
them (the kernel with its caches warm).
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from armrl import config as cfg
from armrl import policy
from armrl.experiments import force as ef
from armrl.learn import td
from armrl.policy import file_arm
from armrl.realtime.arm import RealtimeArmPolicy

PRESETS = {"ur5e": "force-hybrid-ur5e", "panda": "force-hybrid-panda"}
#: The safety row's limits: every part of the layer on (the force limit above Fd).
SAFETY = {"force_limit": 15.0, "torque_limit": 50.0, "torque_rate_limit": 5000.0,
          "contact_grace": 0.05}  # fmt: skip


def percentiles(us: np.ndarray) -> str:
    return (
        f"median {np.median(us):6.2f} us  p99 {np.percentile(us, 99):6.2f} us  "
        f"p99.9 {np.percentile(us, 99.9):7.2f} us  max {us.max():8.1f} us"
    )


def make_policy(folder: Path, preset: str):
    config = cfg.load(cfg.ForceConfig, preset)
    k = config.task.stiffness[0]
    setup = ef.force_setup(config, k)
    actor = td.init(setup.learner, jax.random.key(0)).actor
    path = policy.save(folder / f"{preset}.policy", ef.policy_header(config, setup, k, 0), actor)
    return config, policy.load(path)


def measure(config, loaded, calls: int, safety=None):
    from armrl.mujoco.arm import MujocoArmPlant

    fast = RealtimeArmPolicy(loaded, safety=safety)
    fast.warmup()
    spec, model = fast.spec, fast.model
    jax_step = jax.jit(lambda s, q, dq, f: file_arm.step(spec, model, loaded.weights, s, q, dq, f))
    task = config.task
    plant = config.task.file_arm_params(task.stiffness[0]).plant
    mj = MujocoArmPlant(task.arm.model, task.arm.tip, plant)
    q0 = np.asarray(model.posture, float)
    mj.reset(q0)
    times = np.empty(calls)
    jax_times, terms_times = np.empty(min(calls, 2000)), np.empty(min(calls, 2000))
    jax_state = file_arm.init_state(spec)
    q, dq = mj.state()
    jax.block_until_ready(jax_step(jax_state, q, dq, 0.0))
    fast.model_terms(q, dq)
    gc.disable()
    try:
        for i in range(calls):
            q, dq = mj.state()
            force = mj.force
            if i < jax_times.size:
                start = time.perf_counter()
                terms = jax.block_until_ready(fast.model_terms(q, dq))
                terms_times[i] = time.perf_counter() - start
            else:
                terms = fast.model_terms(q, dq)
            obs = fast.observation(q, dq, force, *(np.asarray(x) for x in terms))
            start = time.perf_counter()
            torque = fast.act(obs)
            times[i] = time.perf_counter() - start
            if i < jax_times.size:
                start = time.perf_counter()
                jax.block_until_ready(jax_step(jax_state, q, dq, force))
                jax_times[i] = time.perf_counter() - start
            mj.step(torque)
            if i % 10_000 == 9_999:
                mj.reset(q0)
                fast.reset()
        back = np.empty(calls)
        for i in range(calls):
            start = time.perf_counter()
            fast.act(obs)
            back[i] = time.perf_counter() - start
    finally:
        gc.enable()
    medians = float(np.median(jax_times) * 1e6), float(np.median(terms_times) * 1e6)
    return times * 1e6, back * 1e6, *medians


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--arms", nargs="+", default=list(PRESETS), choices=list(PRESETS))
    parser.add_argument("--safety", action="store_true", help="also with the safety layer")
    args = parser.parse_args()
    jax.config.update("jax_enable_x64", True)
    cases = (("", None), (", safety", SAFETY)) if args.safety else (("", None),)
    with tempfile.TemporaryDirectory() as folder:
        for arm in args.arms:
            config, loaded = make_policy(Path(folder), PRESETS[arm])
            for label, safety in cases:
                us, back, jax_us, terms_us = measure(config, loaded, args.calls, safety)
                print(
                    f"{arm + label:<14} numba act {percentiles(us)}  | jax step median "
                    f"{jax_us:6.1f} us ({jax_us / np.median(us):.0f}x)  model_terms median "
                    f"{terms_us:6.1f} us",
                    flush=True,
                )
                print(f"{'':<14} back to back {percentiles(back)}", flush=True)


if __name__ == "__main__":
    main()
