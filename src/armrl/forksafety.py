"""A process forked after JAX has started its threads can deadlock on its first JAX call
(Python's default start method on Linux, ``multiprocessing`` "fork"). armrl marks such children
(``os.register_at_fork``, installed on import) and its envs refuse to start in one: the child
prints one line naming the fix and exits at once, so the parent fails fast instead of hanging.
"""

from __future__ import annotations

import os
import sys

EXIT_FORKED = 70  #: the child's exit status (os.EX_SOFTWARE)
MESSAGE = (
    "armrl: this process was forked after JAX started, and JAX would deadlock here; start "
    "workers with 'spawn' or 'forkserver' (gymnasium: AsyncVectorEnv(fns, context=\"spawn\") or "
    'make_vec(..., vectorization_mode="async", vector_kwargs={"context": "spawn"}); '
    'SB3: SubprocVecEnv(fns, start_method="spawn")), or use the vmapped '
    "gymnasium.make_vec(id, n), the fast path"
)

_forked_with_jax = False


def _jax_started() -> bool:
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # another JAX layout: assume the worst only if JAX is loaded
        return "jax" in sys.modules


def _after_fork_in_child() -> None:
    global _forked_with_jax
    _forked_with_jax = _forked_with_jax or _jax_started()


def install() -> None:
    """Mark children forked from here on (idempotent enough: the hook only sets a flag)."""
    os.register_at_fork(after_in_child=_after_fork_in_child)


def check() -> None:
    """Exit at once, with one line on stderr, in a child forked after JAX started."""
    if _forked_with_jax:
        sys.stderr.write(MESSAGE + "\n")
        sys.stderr.flush()
        os._exit(EXIT_FORKED)
