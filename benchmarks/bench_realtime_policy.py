"""Per-call latency of a saved policy's frozen act in a 1 kHz loop, for every policy kind.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 1 \
        python benchmarks/bench_realtime_policy.py --calls 100000

For each kind (TD force alone, TD on the PI and on the PID force controller, the paper's SRV),
prints median, p99, p99.9 and max over ``--calls`` calls of ``RealtimePolicy.act`` (numba), the
simulator stepping the plant between calls (not timed), and the median of the jitted JAX
``Policy.act`` on the same observations as the baseline of the same run.
Goals (issue "A trained controller is a file"): median <= 10 us, p99.9 <= 100 us.
"""

from __future__ import annotations

import argparse
import gc
import os
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from armrl import config as cfg
from armrl import policy
from armrl.experiments import force as ef
from armrl.experiments import paper_force as pf
from armrl.learn import srv, td
from armrl.realtime.policy import RealtimePolicy
from armrl.sim import plants
from armrl.tasks import force_tracking as ft
from armrl.train import evaluate as ev


def percentiles(us: np.ndarray) -> str:
    return (
        f"median {np.median(us):6.2f} us  p99 {np.percentile(us, 99):6.2f} us  "
        f"p99.9 {np.percentile(us, 99.9):7.2f} us  max {us.max():8.1f} us"
    )


def make_policies(folder: Path) -> dict[str, Path]:
    """One policy file per kind (fresh weights: the cost does not depend on their values)."""
    files = {}
    for name, preset in (("td-force", "force-td"), ("td + PI", "force-hybrid-pi")):
        config = cfg.load(cfg.BeyondForceConfig, preset)
        setup = ef.force_setup(config, config.stiffness[0])
        actor = td.init(setup.learner, jax.random.key(0)).actor
        header = ef.policy_header(config, setup, config.stiffness[0], 0)
        files[name] = policy.save(folder / f"{preset}.policy", header, actor)
    config = cfg.load(cfg.BeyondForceConfig, "force-hybrid-pid")
    setup = ef.force_setup(config, config.stiffness[0])
    actor = td.init(setup.learner, jax.random.key(0)).actor
    header = ef.policy_header(config, setup, config.stiffness[0], 0)
    files["td + PID"] = policy.save(folder / "pid.policy", header, actor)
    config = cfg.load(cfg.ForceTrackingConfig, "paper-force")
    _, learner, _ = pf.build_section4(config)
    actor = srv.init(learner, jax.random.key(0)).actor
    files["srv-force"] = policy.save(
        folder / "srv.policy", pf.policy_header(config, learner, 0), actor
    )
    return files


def measure(path: Path, calls: int) -> tuple[np.ndarray, float]:
    loaded = policy.load(path)
    fast = RealtimePolicy(loaded)
    fast.warmup()
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a)[0])
    read = jax.jit(lambda s: plants.observe(task.plant, s.plant).contact)
    state, _ = ft.reset(task)
    times = np.empty(calls)
    jax_times = np.empty(min(calls, 2000))
    loaded.act(policy.ForceObservation.from_reading(state.plant.q, state.plant.dq, read(state)))
    gc.disable()
    try:
        for i in range(calls):
            c = read(state)
            obs = np.concatenate(
                [
                    np.asarray(state.plant.q, np.float64),
                    np.asarray(state.plant.dq, np.float64),
                    np.asarray([c.force, c.tangential_velocity, c.normal_velocity], np.float64),
                    np.asarray(c.normal, np.float64),
                    np.asarray(c.tangent, np.float64),
                ]
            )
            start = time.perf_counter()
            torque = fast.act(obs)
            times[i] = time.perf_counter() - start
            if i < jax_times.size:
                o = policy.ForceObservation.from_reading(state.plant.q, state.plant.dq, c)
                start = time.perf_counter()
                loaded.act(o)
                jax_times[i] = time.perf_counter() - start
            state = plant_step(state, jnp.asarray(torque))
            if i % 10_000 == 9_999:  # a new 10 s run
                state, _ = ft.reset(task)
                fast.reset()
                loaded.reset()
    finally:
        gc.enable()
    return times * 1e6, float(np.median(jax_times) * 1e6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args()
    print(
        f"jax {jax.__version__}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, "
        f"affinity {sorted(os.sched_getaffinity(0))}, {args.calls} calls per kind"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in make_policies(Path(tmp)).items():
            us, jax_median = measure(path, args.calls)
            ok = np.median(us) <= 10 and np.percentile(us, 99.9) <= 100
            print(
                f"{name:<10} numba act {percentiles(us)}  | jax act median {jax_median:6.1f} us"
                f"  ({jax_median / np.median(us):.0f}x)  goal {'met' if ok else 'MISSED'}"
            )


if __name__ == "__main__":
    main()
