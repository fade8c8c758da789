"""Paper-mode SRV training throughput, compile time, float64 cost and peak memory.

One step = plant (two-link arm on the 8 cm bore, 1 ms semi-implicit Euler) + actor and critic
forward + both updates. Prints steps/s of one seed and of vmapped seeds (in training's groups
of at most ``armrl.train.engine.SEEDS_PER_GROUP``), the ratio against a
plain NumPy implementation of the same step measured in the same run, compile time, the
float64/float32 cost ratio, and peak RSS of a 10-seed run at 1,000 and at 10,000 trials.

    python benchmarks/bench_srv.py [--quick]

armrl's XLA option (``armrl.xla``: each scan compiled as one function) is set on import; the
same rates without it are printed as the baseline of the same run.

Goals: one seed >= 500k steps/s on one core; >= 2.5M steps/s over seeds on 2 cores;
compile <= 2 s; no recompilation across seeds or hyperparameters (tests check that); float64
<= 1.5x float32; peak RSS of 10 seeds < 1 GiB and flat in the trial count.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time

import numpy as np


def numpy_step_rate(steps: int = 3000) -> float:
    """Steps/s of a straightforward NumPy implementation of one paper-mode training step."""
    rng = np.random.default_rng(0)
    l1, l2, m1, m2, k, dt = 0.4, 0.3, 15.0, 3.0, 100.0, 1e-3
    q, dq = np.radians([45.0, -45.0]), np.zeros(2)
    tip0 = np.array(
        [l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]), l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1])]
    )
    center = tip0 - 0.09 * tip0 / np.linalg.norm(tip0)
    sizes_a, sizes_c = (6, 12, 12, 2), (6, 12, 12, 1)
    actor = [
        (rng.uniform(-0.5, 0.5, (a, b)), rng.uniform(-0.5, 0.5, b))
        for a, b in itertools.pairwise(sizes_a)
    ]
    critic = [
        (rng.uniform(-0.5, 0.5, (a, b)), rng.uniform(-0.5, 0.5, b))
        for a, b in itertools.pairwise(sizes_c)
    ]
    momentum = [(np.zeros_like(w), np.zeros_like(b)) for w, b in critic]
    scale = np.array([6.0, 3.0])

    def forward(layers, x):
        acts = [x]
        for w, b in layers[:-1]:
            acts.append(1.0 / (1.0 + np.exp(-2.0 * (acts[-1] @ w + b))))
        w, b = layers[-1]
        return acts, acts[-1] @ w + b

    def backward(layers, acts, g_out):
        grads = []
        g = g_out
        for i in range(len(layers) - 1, -1, -1):
            w, _ = layers[i]
            grads.append((np.outer(acts[i], g), g))
            if i:
                g = (g @ w.T) * 2.0 * acts[i] * (1.0 - acts[i])
        return grads[::-1]

    def observe(q, dq):
        c1, s1, c12, s12 = np.cos(q[0]), np.sin(q[0]), np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
        tip = np.array([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12])
        jac = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
        off = tip - center
        dist = np.linalg.norm(off)
        n = off / dist
        force = k * max(dist - 0.08, 0.0)
        speed = 100.0 * np.dot(jac @ dq, np.array([-n[1], n[0]]))
        return force, speed, jac, n

    force, speed, jac, n = observe(q, dq)
    start = time.perf_counter()
    for _ in range(steps):
        x = np.concatenate([[1.0 - force, (5.0 - speed) / 5.0], q, dq])
        acts_a, z = forward(actor, x)
        mu = (1.0 - 2.0 / (1.0 + np.exp(-z))) * scale
        acts_c, zc = forward(critic, x)
        r_hat = 1.0 / (1.0 + np.exp(-zc[0]))
        sigma = max(0.15 * r_hat, 1e-6)
        a = np.clip(mu + sigma * rng.standard_normal(2), -scale, scale)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        mass = np.array(
            [
                [
                    l2**2 * m2 + 2 * l1 * l2 * m2 * c2 + l1**2 * (m1 + m2),
                    l2**2 * m2 + l1 * l2 * m2 * c2,
                ],
                [l2**2 * m2 + l1 * l2 * m2 * c2, l2**2 * m2],
            ]
        )
        h = m2 * l1 * l2 * s2
        bias = np.array([-h * dq[1] ** 2 - 2 * h * dq[0] * dq[1], h * dq[0] ** 2])
        tau = a + jac.T @ (-force * n)
        dq = dq + dt * np.linalg.solve(mass, tau - bias)
        q = q + dt * dq
        force, speed, jac, n = observe(q, dq)
        r = min(1.0, 0.5 * (abs(1.0 - force) + abs((5.0 - speed) / 5.0)))
        sig = 1.0 / (1.0 + np.exp(-z))
        g_mu = 0.01 * (r_hat - r) * (a - mu) / sigma * (-2.0 * sig * (1.0 - sig) * scale)
        actor = [
            (w + gw, b + gb)
            for (w, b), (gw, gb) in zip(actor, backward(actor, acts_a, g_mu), strict=True)
        ]
        g_c = np.array([0.01 * (r - r_hat) * r_hat * (1.0 - r_hat)])
        grads = backward(critic, acts_c, g_c)
        momentum = [
            (gw + 0.5 * mw, gb + 0.5 * mb)
            for (gw, gb), (mw, mb) in zip(grads, momentum, strict=True)
        ]
        critic = [(w + mw, b + mb) for (w, b), (mw, mb) in zip(critic, momentum, strict=True)]
    return steps / (time.perf_counter() - start)


def jax_rates(seed_counts: list[int], chunk_steps: int) -> dict[str, float]:
    """Steps/s and compile time of training's chunk for each seed count, run as ``train`` runs
    it: in groups of at most ``SEEDS_PER_GROUP`` seeds, one after the other."""
    import jax
    import jax.numpy as jnp

    from armrl.learn import srv
    from armrl.tasks import force_tracking as ft
    from armrl.train.engine import run_grouped, seed_groups
    from armrl.train.srv_force import init_carry, make_chunk, traced_values

    task, config = ft.make_params("circle"), srv.SRVConfig()
    hyper = traced_values(config)
    out: dict[str, float] = {}
    for n in seed_counts:
        index = seed_groups(n)
        keys = jax.vmap(jax.random.key)(jnp.arange(n, dtype=jnp.uint32))
        carry = jax.vmap(lambda k: init_carry(task, config, k))(keys)
        group = jax.tree.map(lambda x, i=index[0]: x[i], carry)
        chunk = make_chunk(config, chunk_steps)
        start = time.perf_counter()
        chunk.lower(group, task, hyper, 10**9, 10_000).compile()
        out[f"compile_s_{n}"] = time.perf_counter() - start
        carry, _ = run_grouped(chunk, carry, index, task, hyper, 10**9, 10_000)
        jax.block_until_ready(carry)
        best = math.inf
        for _ in range(3):
            start = time.perf_counter()
            carry, _ = run_grouped(chunk, carry, index, task, hyper, 10**9, 10_000)
            jax.block_until_ready(carry)
            best = min(best, time.perf_counter() - start)
        out[f"steps_per_s_{n}"] = n * chunk_steps / best
    return out


def peak_rss_run(trials: int, seeds: int) -> float:
    """Peak RSS [MiB] of a fresh process training ``seeds`` seeds for ``trials`` trials."""
    code = (
        "from armrl.train.srv_force import train; "
        "from armrl.learn import srv; from armrl.tasks import force_tracking as ft; "
        f"train(ft.make_params('circle'), srv.SRVConfig(), list(range({seeds})), {trials}, "
        "progress=None); "
        # VmHWM is this process's own high-water mark; ru_maxrss survives exec from the parent.
        "print([int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM')][0]"
        " / 1024)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return float(result.stdout.strip().splitlines()[-1])


def child_rates(seed_counts: str, env: dict[str, str]) -> dict[str, float]:
    """``jax_rates`` for ``seed_counts`` ("1,10") in a fresh process with environment ``env``."""
    child = subprocess.run(
        [sys.executable, __file__, "--child", seed_counts],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(child.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip float64 and memory runs")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(jax_rates([int(x) for x in args.child.split(",")], 20_000)))
        return

    import jax

    from armrl import xla

    print(
        f"jax {jax.__version__}, {platform.machine()}, {os.cpu_count()} cpus, "
        f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, loops as one function: {xla.active()}"
    )
    numpy_rate = numpy_step_rate()
    print(f"plain NumPy step: {numpy_rate / 1e3:.1f}k steps/s")
    rates = jax_rates([1, 10, 64], 20_000)
    for n in (1, 10, 64):
        r = rates[f"steps_per_s_{n}"]
        print(
            f"JAX, {n:>2} seed(s): {r / 1e3:8.0f}k steps/s aggregated "
            f"({r / numpy_rate:6.1f}x NumPy), compile {rates[f'compile_s_{n}']:.2f} s"
        )
    # Baseline in the same run: XLA's default threshold, one kernel per operation.
    default = dict(os.environ, XLA_FLAGS=f"--xla_backend_extra_options={xla.OPTION}=1024")
    off = child_rates("1,10", default)
    for n in (1, 10):
        print(
            f"  without armrl's XLA option, {n:>2} seed(s): {off[f'steps_per_s_{n}'] / 1e3:6.0f}k "
            f"steps/s, compile {off[f'compile_s_{n}']:.2f} s; with it "
            f"{rates[f'steps_per_s_{n}'] / off[f'steps_per_s_{n}']:.2f}x faster"
        )
    if shutil.which("taskset") and (os.cpu_count() or 1) > 1:
        pinned = dict(
            os.environ,
            XLA_FLAGS="--xla_cpu_multi_thread_eigen=false " + os.environ.get("XLA_FLAGS", ""),
        )
        for n in (1, 10, 32):
            children = [
                subprocess.Popen(
                    ["taskset", "-c", str(core), sys.executable, __file__, "--child", str(n)],
                    env=pinned,
                    stdout=subprocess.PIPE,
                    text=True,
                )
                for core in range(os.cpu_count() or 1)
            ]
            total = sum(
                json.loads(c.communicate()[0].strip().splitlines()[-1])[f"steps_per_s_{n}"]
                for c in children
            )
            print(
                f"one pinned process per core (eigen threads off), {n:>2} seed(s) each: "
                f"{total / 1e3:.0f}k steps/s aggregated ({total / numpy_rate:.1f}x NumPy)"
            )
    if args.quick:
        return
    r64 = child_rates("10", dict(os.environ, JAX_ENABLE_X64="1"))["steps_per_s_10"]
    print(
        f"float64, 10 seeds: {r64 / 1e3:.0f}k steps/s; float64 costs "
        f"{rates['steps_per_s_10'] / r64:.2f}x float32"
    )
    for trials in (1_000, 10_000):
        print(f"peak RSS, 10 seeds, {trials:>6} trials: {peak_rss_run(trials, 10):.0f} MiB")


if __name__ == "__main__":
    main()
