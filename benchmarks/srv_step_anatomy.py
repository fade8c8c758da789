"""Where the paper-mode training step's time goes: the parts of one period, each in
its own ``lax.scan``, and the XLA kernels left in the loop body.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 0 python benchmarks/srv_step_anatomy.py

Prints ns per step and the loop body's kernel counts for: the task step alone; the SRV act; act
and update; the whole learning step; the same with the weights carried as one flat vector;
last, dense layers written as a broadcast product and a sum instead of matrix
products (a 10-layer chain, the SRV act + update, and the chunk). The SRV's layers are the
product and sum (``networks.summed_affine``), so there the matrix products are the variant.
The other variants change the floating-point results (XLA fuses differently), so they are
measured here, not used by the training code.
"""

from __future__ import annotations

import re
import time
from collections import Counter

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from armrl.learn import networks, srv
from armrl.tasks import force_tracking as ft
from armrl.train.srv_force import (
    init_carry,
    learning_step,
    make_chunk,
    traced_values,
)

STEPS = 20_000


def kernels(compiled_text: str) -> dict[str, int]:
    """Counts of the kernels XLA runs per iteration of the (first) while loop's body."""
    name = re.search(r"while\(.*body=%([\w.\-]+)", compiled_text).group(1)
    body = re.search(r"\n%" + re.escape(name) + r" .*?\n}", compiled_text, re.S).group(0)
    ops = re.findall(r"= \S+ ([a-z\-]+)\(", body)
    skip = {"get-tuple-element", "parameter", "constant", "tuple", "bitcast"}
    return dict(Counter(o for o in ops if o not in skip))


def per_step(name: str, body, carry) -> None:
    run = jax.jit(lambda c: jax.lax.scan(body, c, None, length=STEPS)[0])
    jax.block_until_ready(run(carry))
    best = min(_timed(run, carry) for _ in range(3))
    counts = kernels(run.lower(carry).compile().as_text())
    print(f"{name:<34} {best / STEPS * 1e9:7.0f} ns/step  {counts}")


def _timed(fn, *args) -> float:
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - start


def matmul_mlp(params, x, hidden=networks.paper_sigmoid, output=lambda z: z, affine=None):
    """``networks.mlp`` with matrix products (``networks.matmul_affine``), whatever is asked."""
    return networks.mlp(params, x, hidden, output, networks.matmul_affine)


def chunk_rate(task, config, n: int) -> float:
    hyper = traced_values(config)
    keys = jax.vmap(jax.random.key)(jnp.arange(n, dtype=jnp.uint32))
    carry = jax.vmap(lambda k: init_carry(task, config, k))(keys)
    compiled = make_chunk(config, STEPS).lower(carry, task, hyper, 10**9, 10_000).compile()
    out = compiled(carry, task, hyper, 10**9, 10_000)
    best = min(_timed(compiled, out[0], task, hyper, 10**9, 10_000) for _ in range(3))
    return n * STEPS / best


def main() -> None:
    task, config = ft.make_params("circle"), srv.SRVConfig()
    c = init_carry(task, config, jax.random.key(0))
    noise, sign = jnp.zeros(2), jnp.asarray(1.0)

    def task_only(s, _):
        ts, obs = s
        ts, obs, *_ = ft.step(task, ts, obs[:2])
        return (ts, obs), None

    def act(s, _):
        obs, learner = s
        a, learner = srv.act_with_noise(config, learner, obs, noise)
        return (obs + a.sum(), learner), None

    def act_update(s, _):
        obs, learner = s
        a, learner = srv.act_with_noise(config, learner, obs, noise)
        learner = srv.update_with_sign(config, learner, 0.01 * a.sum(), sign)
        return (obs + a.sum(), learner), None

    def whole(s, _):
        ts, obs, learner = s
        ts, obs, learner, *_ = learning_step(task, config, ts, obs, learner, noise, sign)
        return (ts, obs, learner), None

    weights, unravel = ravel_pytree((c.learner.actor, c.learner.critic, c.learner.critic_step))

    def whole_flat(s, _):
        ts, obs, flat, learner = s
        actor, critic, step = unravel(flat)
        learner = learner._replace(actor=actor, critic=critic, critic_step=step)
        ts, obs, learner, *_ = learning_step(task, config, ts, obs, learner, noise, sign)
        flat = ravel_pytree((learner.actor, learner.critic, learner.critic_step))[0]
        return (ts, obs, flat, learner), None

    print(f"jax {jax.__version__}; one seed, {STEPS} steps per scan")
    per_step("task step (plant + eq. 17)", task_only, (c.task, c.obs))
    per_step("SRV act (eqs. 1, 5, 12)", act, (c.obs, c.learner))
    per_step("SRV act + update (eqs. 1-8)", act_update, (c.obs, c.learner))
    per_step("learning step (act, task, update)", whole, (c.task, c.obs, c.learner))
    per_step("learning step, flat weights", whole_flat, (c.task, c.obs, weights, c.learner))

    w = 0.01 * jnp.ones((12, 12))

    def chain(dense):
        def body(x, _):
            for _ in range(10):
                x = jnp.tanh((x[:, None] * w).sum(0) if dense else x @ w)
            return x, None

        return body

    per_step("10 tanh layers, matrix products", chain(False), jnp.ones(12))
    per_step("10 tanh layers, product and sum", chain(True), jnp.ones(12))
    summed_rates = [chunk_rate(task, config, n) for n in (1, 10, 32)]
    srv.mlp = matmul_mlp  # the SRV's networks, from here on
    per_step("SRV act + update, matrix products", lambda s, x: act_update(s, x), (c.obs, c.learner))
    for n, new in zip((1, 10, 32), summed_rates, strict=True):
        old = chunk_rate(task, config, n)
        print(
            f"chunk, {n:>2} seeds: matrix products {old / 1e3:5.0f}k steps/s, "
            f"product and sum (the SRV's layers) {new / 1e3:5.0f}k ({new / old:.2f}x)"
        )


if __name__ == "__main__":
    main()
