"""The XLA settings armrl runs with: a whole ``lax.scan`` as one kernel on the CPU, and one
CPU device per core.

XLA's CPU runtime runs a loop body as a sequence of separate kernels ("thunks"), each paying
tens of nanoseconds of dispatch whatever its arithmetic. The paper-mode training step has about
60 of them, so one seed ran at 107-160k steps/s, all dispatch (docs/benchmarks.md). XLA hoists a
while loop whose bytes accessed are below ``xla_cpu_small_while_loop_byte_threshold`` (default
1,024 bytes) into a single compiled function. armrl raises that threshold to 1 GiB, so its scans
compile to one function each: about 6x faster for one seed in benchmarks/bench_srv.py, faster
with semi-implicit Euler in bench_simulator.py, and within the run-to-run noise of a single run
in bench_envs.py (docs/benchmarks.md).

The option lives in ``XLA_FLAGS`` and XLA reads it once, at JAX's first computation, so
``configure`` runs when ``armrl`` is imported. It changes how floating-point expressions are
compiled, so results differ in the last bits from runs without it, and chaotic learning runs then
diverge. ``active()`` reports whether it is in effect; run summaries record it.

Determinism: the same config, seed count included, gives the same numbers. With the option, the
numbers of one seed can depend on how many seeds are vmapped with it (checked: a force
run of 3, 10 and 20 seeds gives seed 0 three different weight vectors after 20 simulated s;
paper mode was the same for 3 and 10 seeds; without the option seed 0 was the same in all
three). The likely cause, not verified: the one function vectorises the batch as a whole, so a
seed's elements take a vector or a scalar path depending on the batch size.

Opting out: name the option yourself, e.g.
``XLA_FLAGS=--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1024`` (XLA's
default); armrl never overrides a value you set.

One CPU device per core: JAX's CPU client runs one computation at a time per device, so a
process trains on one core. armrl asks for one host device per usable core (at most
``MAX_HOST_DEVICES``, ``--xla_force_host_platform_device_count``), and paper-mode training
runs its seed groups on them concurrently (``armrl.train.engine.run_grouped``). Computations not
placed elsewhere still run on the first device; the numbers are the same on every device.
Opt out with ``--xla_force_host_platform_device_count=1``.
"""

from __future__ import annotations

import functools
import os
import re
import sys
import warnings
from collections.abc import MutableMapping

OPTION = "xla_cpu_small_while_loop_byte_threshold"
THRESHOLD = 1 << 30  #: [bytes] loops accessing less than this compile to one function
_EXTRA = "--xla_backend_extra_options="
DEVICES_FLAG = "--xla_force_host_platform_device_count"
MAX_HOST_DEVICES = 16  #: [-] cap on the CPU devices armrl asks for


#: Per-program XLA options for batched simulation (``jax.jit(f, compiler_options=...)``): let
#: LLVM use 512-bit vectors where the CPU has them (AVX-512; elsewhere LLVM keeps its width).
#: Not a global flag: a TD training run gives other weights in the last bits with it (checked),
#: and the presets' numbers were computed without it.
WIDE_VECTORS = {"xla_cpu_prefer_vector_width": 512}


def wide_vectors() -> dict[str, int]:
    """``WIDE_VECTORS`` when JAX computes on the CPU, ``{}`` elsewhere (a CPU compiler option)."""
    import jax

    return dict(WIDE_VECTORS) if jax.default_backend() == "cpu" else {}


def host_device_count() -> int:
    """The cores this process may run on, capped at ``MAX_HOST_DEVICES``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_HOST_DEVICES))


def with_host_devices(flags: str, count: int) -> str:
    """``flags`` asking for ``count`` CPU devices, unless it already names a count."""
    if DEVICES_FLAG in flags:
        return flags
    return f"{flags} {DEVICES_FLAG}={count}".strip()


def with_option(flags: str, threshold: int = THRESHOLD) -> str:
    """``flags`` (an ``XLA_FLAGS`` value) with the option added, unless it already names it.

    XLA takes the backend options as one comma-separated ``key=value`` list, so the option joins
    an existing ``--xla_backend_extra_options`` instead of adding a second one.
    """
    if OPTION in flags:
        return flags
    entry = f"{OPTION}={threshold}"
    match = re.search(f"({re.escape(_EXTRA)})" + r"(\S*)", flags)
    if match is None:
        return f"{flags} {_EXTRA}{entry}".strip()
    values = f"{match.group(2)},{entry}" if match.group(2) else entry
    return flags[: match.start()] + match.group(1) + values + flags[match.end() :]


def _backend_started() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - layout of a future jax
        return False
    return bool(xla_bridge.backends_are_initialized())


def configure(environ: MutableMapping[str, str] | None = None) -> bool:
    """Add the loop option and the CPU device count to ``XLA_FLAGS`` if JAX has not computed
    anything yet; values already there are kept.

    Returns True when ``XLA_FLAGS`` names the loop option (armrl's value or one set before),
    False when JAX started before armrl was imported: XLA has then read its flags, and this
    process runs without the option (with a warning).
    """
    env = os.environ if environ is None else environ
    flags = env.get("XLA_FLAGS", "")
    wanted = with_host_devices(with_option(flags), host_device_count())
    if wanted == flags:
        return True
    if environ is None and _backend_started():
        if OPTION in flags:
            return True
        warnings.warn(
            "armrl: JAX started before armrl was imported, so XLA runs without "
            f"{OPTION}: training runs about 5x slower, and float results differ from runs "
            "that import armrl first",
            RuntimeWarning,
            stacklevel=3,
        )
        return False
    env["XLA_FLAGS"] = wanted
    return True


configure()


@functools.cache
def active() -> bool:
    """True when this process's XLA compiles a loop as one function (probed by compiling a
    scan whose carry is above XLA's default threshold, so it answers for the flags XLA read)."""
    import jax
    import jax.numpy as jnp

    carry = jnp.zeros(4096, jnp.float32)
    loop = jax.jit(lambda c: jax.lax.scan(lambda c, _: (c * 0.5, None), c, None, length=2)[0])
    return "xla_cpu_small_call" in loop.lower(carry).compile().as_text()
