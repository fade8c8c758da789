"""Where the paper-mode training step's time goes (issue 3): the parts of one period, each in
its own ``lax.scan``, and the XLA kernels left in the loop body.

    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false taskset -c 0 python benchmarks/srv_step_anatomy.py

Prints ns per step and the loop body's kernel counts for: the task step alone; the SRV act; act
and update; the whole learning step; the same with the weights carried as one flat vector;
then the training chunk (``experiments_force.make_chunk``) against a variant that does the
end-of-trial bookkeeping inside one ``lax.cond`` taken only when some seed's trial ended, at 1,
10 and 32 seeds; last, dense layers written as a broadcast product and a sum instead of matrix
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

from armrl.experiments_force import (
    _select,
    _snapshot,
    draws,
    init_carry,
    learning_step,
    make_chunk,
    traced_values,
)
from armrl.learners import networks, srv
from armrl.tasks import force_tracking as ft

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


def cond_chunk(config: srv.SRVConfig, chunk_steps: int):
    """``make_chunk`` with the trial bookkeeping in a ``lax.cond`` over all seeds at once."""

    def chunk(carry, task, hyper, n_trials, trial_steps):
        cfg = config._replace(**hyper)
        reset_state, reset_obs = ft.reset(task)
        stream = jax.vmap(
            lambda k, s: draws(cfg, k, s + jnp.arange(chunk_steps, dtype=jnp.uint32))
        )(carry.key, carry.step)
        stream = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), stream)
        n_seeds = carry.trial.shape[0]

        def learn(c, draw):
            task_state, obs, learner, failed, info = learning_step(
                task, cfg, c.task, c.obs, c.learner, *draw
            )
            in_trial = c.step_in_trial + 1
            sums = c.running + jnp.stack(
                [
                    jnp.ones_like(info.force),
                    jnp.abs(info.force - task.desired_force),
                    jnp.abs(info.speed - task.desired_speed),
                    (info.force > 0).astype(info.force.dtype),
                ]
            )
            reason = jnp.where(failed, info.reason, ft.TrialEnd.TIMEOUT)
            c = c._replace(
                task=task_state,
                obs=obs,
                learner=learner,
                step=c.step + jnp.uint32(1),
                step_in_trial=in_trial,
                running=sums,
            )
            return c, failed | (in_trial >= trial_steps), reason

        def account(c, end, reason, rows, mask, t):
            counted = end & (c.trial < n_trials)
            row = jnp.concatenate([c.running, reason.astype(c.running.dtype)[None]])
            better = counted & (c.step_in_trial > c.best_steps)
            c = c._replace(
                task=_select(end, reset_state, c.task),
                obs=jnp.where(end, reset_obs, c.obs),
                trial=jnp.where(end, c.trial + 1, c.trial).astype(jnp.int32),
                step_in_trial=jnp.where(end, 0, c.step_in_trial).astype(jnp.int32),
                running=jnp.where(end, 0.0, c.running),
                trial_start=_select(end, _snapshot(c.learner, c.key, c.step), c.trial_start),
                best=_select(better, c.trial_start, c.best),
                best_steps=jnp.where(better, c.step_in_trial, c.best_steps).astype(jnp.int32),
                last=_select(counted, c.trial_start, c.last),
            )
            return c, jnp.where(counted, rows.at[t].set(row), rows), mask.at[t].set(counted)

        def body(state, xs):
            c, rows, mask = state
            draw, t = xs
            c, end, reason = jax.vmap(learn)(c, draw)
            return jax.lax.cond(
                jnp.any(end),
                lambda a: jax.vmap(account, in_axes=(0, 0, 0, 0, 0, None))(*a, t),
                lambda a: (a[0], a[3], a[4]),
                (c, end, reason, rows, mask),
            ), None

        start = (
            carry,
            jnp.zeros((n_seeds, chunk_steps, 5)),
            jnp.zeros((n_seeds, chunk_steps), bool),
        )
        (carry, rows, mask), _ = jax.lax.scan(body, start, (stream, jnp.arange(chunk_steps)))
        return carry, (mask, rows)

    return jax.jit(chunk)


def matmul_mlp(params, x, hidden=networks.paper_sigmoid, output=lambda z: z, affine=None):
    """``networks.mlp`` with matrix products (``networks.matmul_affine``), whatever is asked."""
    return networks.mlp(params, x, hidden, output, networks.matmul_affine)


def chunk_rate(task, config, n: int, make=make_chunk) -> float:
    hyper = traced_values(config)
    keys = jax.vmap(jax.random.key)(jnp.arange(n, dtype=jnp.uint32))
    carry = jax.vmap(lambda k: init_carry(task, config, k))(keys)
    compiled = make(config, STEPS).lower(carry, task, hyper, 10**9, 10_000).compile()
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

    for n in (1, 10, 32):
        old, new = chunk_rate(task, config, n), chunk_rate(task, config, n, cond_chunk)
        print(
            f"chunk, {n:>2} seeds: make_chunk {old / 1e3:5.0f}k steps/s, "
            f"bookkeeping in lax.cond {new / 1e3:5.0f}k ({new / old:.2f}x)"
        )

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
