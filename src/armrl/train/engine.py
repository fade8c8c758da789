"""The training loop every learner runs through: compiled chunks of a vmapped, per-seed step,
the host between them for progress, per-trial outputs and checkpoints.

``run(carry, advance, finished, ...)`` holds the loop. ``advance(carry, done)`` runs one
compiled chunk over every seed (the carry's leading axis) and returns the new carry, the chunk's
outputs and how many units (periods, blocks) it ran; ``collect(host, outputs)`` folds the
outputs into host-side state (the finished trials' rows, say). With ``checkpoint``, the carry,
the host state and the count are written there atomically after every chunk, and a run that
finds a checkpoint continues from it. Since chunks are cut at fixed counts and all randomness is
counter-based or carried in the carry, a resumed run gives exactly the numbers of an
uninterrupted one, whatever moment it was killed at.

``seed_groups`` / ``run_grouped`` cut a wide batch of seeds into groups of one size and run them
concurrently on JAX's devices (``armrl.xla`` gives the CPU one device per core). Nothing here
assumes a CPU: on an accelerator (GPU, TPU) ``device_groups`` gives one wide group per device,
since a GPU runs a wide vmapped batch at the cost of a narrow one.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from armrl.errors import ConfigError


def run(
    carry: Any,
    advance: Callable[[Any, int], tuple[Any, Any, int]],
    finished: Callable[[Any, int], bool],
    *,
    host: Any = None,
    collect: Callable[[Any, Any], Any] | None = None,
    checkpoint: Path | None = None,
    run_id: str = "",
    progress: Callable[[Any, Any, int], None] | None = None,
) -> tuple[Any, Any, int]:
    """Advance ``carry`` chunk by chunk until ``finished(carry, done)``; returns the final
    carry, host state and unit count. See the module docstring."""
    from armrl.runs import load_checkpoint, save_checkpoint

    done = 0
    if checkpoint is not None and Path(checkpoint).exists():
        (carry, host), meta = load_checkpoint(checkpoint, (carry, host))
        if meta.get("run_id") != run_id:
            raise ConfigError("checkpoint", str(checkpoint), "belongs to another configuration")
        done = int(meta["done"])
    while not finished(carry, done):
        carry, outputs, units = advance(carry, done)
        done += units
        if collect is not None:
            host = collect(host, outputs)
        if checkpoint is not None:
            save_checkpoint(checkpoint, (carry, host), {"done": done, "run_id": run_id})
        if progress is not None:
            progress(carry, host, done)
    return carry, host, done


def fixed_chunks(
    chunk_of: Callable[[int], Callable[[Any], Any]], total: int, size: int
) -> Callable[[Any, int], tuple[Any, None, int]]:
    """An ``advance`` for a run of ``total`` units in chunks of ``size`` (the last one shorter):
    ``chunk_of(n)`` is the compiled n-unit chunk, built once per length."""
    cache: dict[int, Callable[[Any], Any]] = {}

    def advance(carry, done):
        n = min(size, total - done)
        if n not in cache:
            cache[n] = chunk_of(n)
        return cache[n](carry), None, n

    return advance


def train_seeds(
    setup: Any,
    init_carry: Callable[[Any, Any], Any],
    chunk_of: Callable[[int], Callable[[Any], Any]],
    seeds: list[int],
    total: int,
    chunk: int,
    *,
    unit: str,
    label: str,
    progress: bool,
    checkpoint: Path | None = None,
    run_id: str = "",
    observe: Callable[[Any, int, int], None] | None = None,
) -> Any:
    """A learner's run on every seed of ``seeds``: the carry from ``init_carry(setup, key)``
    (compiled once per ``setup``), then ``run`` in ``fixed_chunks`` of ``chunk`` units
    (``chunk_of(n)``: the compiled n-unit chunk) to ``total`` units, checkpointed after each
    chunk where ``checkpoint`` is given, with a progress bar of the seeds' finished trials
    (the carry's ``trial``) where ``progress`` and ``observe(carry, done, total)`` where given.
    Returns the final carry (batched over seeds)."""
    from armrl.progress import Progress
    from armrl.train import programs

    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    init = programs.program(
        setup, "init", lambda: jax.jit(jax.vmap(lambda k: init_carry(setup, k)))
    )
    carry = init(keys)
    bar = Progress(total, unit, label) if progress else None

    def report(carry, host, done):
        if bar is not None:
            trials = np.asarray(carry.trial)
            bar(done, f"trials {int(trials.min())}-{int(trials.max())}")
        if observe is not None:
            observe(carry, done, total)

    carry, _, _ = run(
        carry,
        fixed_chunks(chunk_of, total, min(chunk, total)),
        lambda carry, done: done >= total,
        checkpoint=checkpoint,
        run_id=run_id,
        progress=report,
    )
    return carry


#: [-] most seeds in one vmapped batch. A scan over a wide batch runs far slower per seed
#: (32 seeds: about 2x the cost of 8), so wider runs go through the same chunk group by group.
SEEDS_PER_GROUP = 8


def seed_groups(n_seeds: int, group_size: int = SEEDS_PER_GROUP) -> np.ndarray:
    """How ``n_seeds`` seeds are cut into ceil(n / group_size) groups of one equal size: the
    seed positions of each group, shape (groups, size), in order, the last group padded by
    repeating the last seed. Equal sizes mean one compilation, and a seed's numbers depend on
    the group size only (set by the seed count, never by the machine).
    """
    if n_seeds < 1 or group_size < 1:
        raise ValueError(f"seed_groups: n_seeds={n_seeds}, group_size={group_size}: need >= 1")
    groups = math.ceil(n_seeds / group_size)
    size = math.ceil(n_seeds / groups)
    return np.minimum(np.arange(groups * size), n_seeds - 1).reshape(groups, size)


def on_accelerator() -> bool:
    """Whether JAX's default backend is an accelerator (not the CPU)."""
    return jax.default_backend() != "cpu"


def device_groups(n_seeds: int, devices=None) -> np.ndarray | None:
    """On an accelerator, ``n_seeds`` cut into one group per device (``seed_groups`` layout; one
    device: one group of all seeds); on the CPU None, the caller keeps its CPU layout."""
    devices = jax.devices() if devices is None else devices
    if not on_accelerator():
        return None
    return seed_groups(n_seeds, math.ceil(n_seeds / len(devices)))


@functools.partial(jax.jit, static_argnums=1)
def _split(carry, index: tuple[tuple[int, ...], ...]):
    return tuple(jax.tree.map(lambda x, i=i: x[jnp.asarray(i)], carry) for i in index)


@functools.partial(jax.jit, static_argnums=1)
def _merge(parts, n_seeds: int):
    return jax.tree.map(lambda *xs: jnp.concatenate(xs)[:n_seeds], *parts)


def run_grouped(chunk, carry, index: np.ndarray, *args, devices=None):
    """``chunk(carry, *args)`` run group by group (``seed_groups``), the outputs put back in
    seed order with the padding dropped.

    The groups are dispatched round-robin over ``devices`` (default: all of JAX's devices;
    ``armrl.xla`` gives the CPU one per core) and run concurrently. Each device compiles the
    chunk once; the numbers are the same on every device, so they do not depend on how many
    there are.
    """
    n_seeds = int(jax.tree.leaves(carry)[0].shape[0])
    if index.size == n_seeds == index.shape[1]:
        return chunk(carry, *args)
    devices = jax.devices() if devices is None else devices
    groups = _split(carry, tuple(map(tuple, index.tolist())))
    parts = [
        chunk(jax.device_put(group, devices[g % len(devices)]), *args)
        for g, group in enumerate(groups)
    ]
    return _merge(jax.device_put(parts, devices[0]), n_seeds)
