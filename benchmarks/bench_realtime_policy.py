"""Per-call latency of a saved policy's frozen act in a 1 kHz loop, for every policy kind.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 1 \
        python benchmarks/bench_realtime_policy.py --calls 100000 [--only "td + PID" ...]

For each kind (TD force alone, TD on the PI and on the PID force controller, the paper's SRV,
and each Sec. 5 compensator with its PID on experiment 1 and PD on experiment 2),
prints median, p99, p99.9 and max over ``--calls`` calls of ``RealtimePolicy.act`` (numba), the
simulator stepping the plant between calls (not timed), and the median of the jitted JAX
``Policy.act`` on the same observations as the baseline of the same run. The row
``td + PID, safety`` is the TD-on-PID policy with the safety layer on (``SAFETY``: every limit
of ``armrl.control.safety`` set, the force limit and the clamps binding now and then), in both
the numba and the JAX act.
Then ``RealtimeTDForce.step``, the TD force learner acting and learning on line.
Goals: frozen act median <= 10 us, p99.9 <= 100 us; TD act + learn median <= 20 us,
p99.9 <= 250 us.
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
from armrl.control.safety import SafetyLimits
from armrl.experiments import force as ef
from armrl.experiments import paper_force as pf
from armrl.learn import srv, td
from armrl.realtime.policy import RealtimePolicy, pack_observation
from armrl.sim import plants
from armrl.tasks import force_tracking as ft
from armrl.train import evaluate as ev

#: The safety layer's limits for the ``td + PID, safety`` row.
SAFETY = SafetyLimits(
    force_limit=1.05,
    torque_limit=(0.3, 0.3),
    torque_rate_limit=(200.0, 200.0),
    contact_grace=0.05,
)


def percentiles(us: np.ndarray) -> str:
    return (
        f"median {np.median(us):6.2f} us  p99 {np.percentile(us, 99):6.2f} us  "
        f"p99.9 {np.percentile(us, 99.9):7.2f} us  max {us.max():8.1f} us"
    )


def make_policies(folder: Path) -> dict[str, Path]:
    """One policy file per kind (fresh weights: the cost does not depend on their values)."""
    files = {}
    for name, preset in (("td-force", "force-td"), ("td + PI", "force-hybrid-pi")):
        config = cfg.load(cfg.ForceConfig, preset)
        setup = ef.force_setup(config, config.task.stiffness[0])
        actor = td.init(setup.learner, jax.random.key(0)).actor
        header = ef.policy_header(config, setup, config.task.stiffness[0], 0)
        files[name] = policy.save(folder / f"{preset}.policy", header, actor)
    config = cfg.load(cfg.ForceConfig, "force-hybrid-pid")
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = td.init(setup.learner, jax.random.key(0)).actor
    header = ef.policy_header(config, setup, config.task.stiffness[0], 0)
    files["td + PID"] = policy.save(folder / "pid.policy", header, actor)
    files["td + PID, safety"] = files["td + PID"]
    config = cfg.load(cfg.ForceTrackingConfig, "paper-force")
    _, learner, _ = pf.build_section4(config)
    actor = srv.init(learner, jax.random.key(0)).actor
    files["srv-force"] = policy.save(
        folder / "srv.policy", pf.policy_header(config, learner, 0), actor
    )
    return files


def measure(path: Path, calls: int, safety: SafetyLimits | None = None) -> tuple[np.ndarray, float]:
    loaded = policy.load(path, safety=safety)
    fast = RealtimePolicy(loaded)
    fast.warmup()
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a)[0])
    read = jax.jit(lambda s: policy.ForceObservation.of_task(task, s))
    state, _ = ft.reset(task)
    times = np.empty(calls)
    jax_times = np.empty(min(calls, 2000))
    loaded.act(read(state))
    gc.disable()
    try:
        for i in range(calls):
            reading = read(state)
            obs = pack_observation(reading)
            start = time.perf_counter()
            torque = fast.act(obs)
            times[i] = time.perf_counter() - start
            if i < jax_times.size:
                start = time.perf_counter()
                loaded.act(reading)
                jax_times[i] = time.perf_counter() - start
            state = plant_step(state, jnp.asarray(torque))
            if i % 10_000 == 9_999:  # a new 10 s run
                state, _ = ft.reset(task)
                fast.reset()
                loaded.reset()
    finally:
        gc.enable()
    return times * 1e6, float(np.median(jax_times) * 1e6)


def tracking_policies(folder: Path) -> dict[str, Path]:
    """One policy per Sec. 5 compensator (fresh or zero learned values: the cost does not
    depend on them)."""
    from armrl.experiments import tracking as et
    from armrl.learn import fel
    from armrl.train import iterations as it
    from armrl.train import srv_tracking as st
    from armrl.train import td_tracking as tdt

    files = {}
    for experiment in (1, 2):
        task, ctrl = it.experiment_task(experiment)
        n = experiment
        with_state = experiment == 2
        p = fel.init(it.fel_config(task, with_state), jax.random.key(1))
        u = np.zeros(task.theta_d.shape)
        w = np.zeros(4)
        cfg = tdt.td_config(task)
        learned = {
            "ilc": {"u_ff": u},
            "fel": {"fel": p},
            "fel_ilc": {"fel": p, "u_ff": u},
            "fel_model": {"w": w},
            "fel_model_ilc": {"w": w, "u_ff": u},
            "td": {"actor": td.init(cfg, jax.random.key(2)).actor},
            "srv": {
                "actor": srv.init(st.compensator_config(n, (3.0,) * n), jax.random.key(3)).actor
            },
        }
        extra = {
            "fel": {"fel_with_state": with_state},
            "fel_ilc": {"fel_with_state": with_state},
            "td": {"period_steps": 10, "action_scale": list(cfg.action_scale)},
            "srv": {"action_scale": [3.0] * n},
        }
        for name, values in learned.items():
            header = et.tracking_policy_header(
                name, experiment, task, ctrl, 0, **extra.get(name, {})
            )
            arrays = et.tracking_policy_arrays(task, ctrl, **values)
            files[f"exp{experiment} {name}"] = policy.save(
                folder / f"exp{experiment}-{name}.policy", header, arrays
            )
    return files


def measure_tracking(path: Path, calls: int) -> tuple[np.ndarray, float]:
    from armrl.policy.tracking import TrackingObservation
    from armrl.realtime.tracking import RealtimeTrackingPolicy
    from armrl.train import iterations as it

    loaded = policy.load(path)
    fast = RealtimeTrackingPolicy(loaded)
    fast.warmup()
    task, _ = it.experiment_task(int(loaded.header["task"]["experiment"]))
    plant_step = jax.jit(lambda s, a: plants.step(task.plant, s, a))
    steps = int(task.theta_d.shape[0])
    state = plants.initial_state(task.plant, task.q0)
    times = np.empty(calls)
    jax_times = np.empty(min(calls, 2000))
    loaded.act(TrackingObservation(state.q, state.dq))
    loaded.reset()
    gc.disable()
    try:
        for i in range(calls):
            q, dq = np.asarray(state.q, np.float64), np.asarray(state.dq, np.float64)
            start = time.perf_counter()
            torque = fast.act(q, dq)
            times[i] = time.perf_counter() - start
            if i < jax_times.size:
                start = time.perf_counter()
                loaded.act(TrackingObservation(state.q, state.dq))
                jax_times[i] = time.perf_counter() - start
            state = plant_step(state, jnp.asarray(torque))
            if i % steps == steps - 1:  # the next run of the trajectory
                state = plants.initial_state(task.plant, task.q0)
                fast.reset()
                loaded.reset()
    finally:
        gc.enable()
    return times * 1e6, float(np.median(jax_times) * 1e6)


def measure_learning(calls: int) -> np.ndarray:
    """``RealtimeTDForce.step`` (act + learn) per call on force-td's learner (fresh weights),
    the simulator between calls, a trial closed on failure or after 10 s."""
    from armrl.realtime.td_force import RealtimeTDForce

    config = cfg.load(cfg.ForceConfig, "force-td")
    setup = ef.force_setup(config, config.task.stiffness[0])
    state0 = td.init(setup.learner, jax.random.key(0))
    header = ef.policy_header(config, setup, config.task.stiffness[0], 0)
    loaded = policy.ForcePolicy(header, state0.actor, policy.spec_from_header(header))
    learner = RealtimeTDForce(loaded, state0.critic, 0.0, seed=0)
    learner.warmup()
    task = ev.force_task(header, ev.task_config(header))
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a))
    read = jax.jit(lambda s: policy.ForceObservation.of_task(task, s))
    state, _ = ft.reset(task)
    times = np.empty(calls)
    n = 0
    gc.disable()
    try:
        for i in range(calls):
            reading = read(state)
            obs = pack_observation(reading)
            start = time.perf_counter()
            torque = learner.step(obs)
            times[i] = time.perf_counter() - start
            state, _, _, failed, _ = plant_step(state, jnp.asarray(torque))
            n += 1
            if bool(failed) or n == 10_000:
                learner.end_trial(failed=bool(failed), succeeded=False)
                state, _ = ft.reset(task)
                n = 0
    finally:
        gc.enable()
    return times * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--only", nargs="*", default=None, help="rows whose name contains one")
    args = parser.parse_args()
    wanted = lambda name: args.only is None or any(w in name for w in args.only)  # noqa: E731
    print(
        f"jax {jax.__version__}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, "
        f"affinity {sorted(os.sched_getaffinity(0))}, {args.calls} calls per kind"
    )
    if wanted("td-force learning"):
        report_learning(args.calls)
    with tempfile.TemporaryDirectory() as tmp:
        kinds = [
            (n, p, lambda p, c, s=SAFETY if "safety" in n else None: measure(p, c, s))
            for n, p in make_policies(Path(tmp)).items()
        ]
        kinds += [(n, p, measure_tracking) for n, p in tracking_policies(Path(tmp)).items()]
        for name, path, timer in (k for k in kinds if wanted(k[0])):
            us, jax_median = timer(path, args.calls)
            ok = np.median(us) <= 10 and np.percentile(us, 99.9) <= 100
            print(
                f"{name:<19} numba act {percentiles(us)}  | jax act median {jax_median:6.1f} us"
                f"  ({jax_median / np.median(us):.0f}x)  goal {'met' if ok else 'MISSED'}"
            )


def report_learning(calls: int) -> None:
    us = measure_learning(calls)
    ok = np.median(us) <= 20 and np.percentile(us, 99.9) <= 250
    print(
        f"{'td-force learning':<19} act+learn {percentiles(us)}  goal {'met' if ok else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
