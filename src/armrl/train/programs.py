"""Compiled programs kept for the setups a process used last, so that a second run of the same
configuration in one process (a sweep's trials, ``armrl reproduce``'s sections, a script that
trains twice) calls the programs it already has instead of tracing, lowering and loading them
again (about 1.5 s of a short force run's 2.5 s on a 2-core CPU).

A program is keyed by the object it closes over (a setup, immutable) and a name for what it
computes; ``memoized`` returns the same setup object for equal inputs, so equal configurations
meet the same programs. Both caches are bounded (least recently used first out): a long sweep
over many configurations holds the last few, not all of them.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import jax

PROGRAMS_KEPT = 32  #: [-] compiled programs held, over all setups
SETUPS_KEPT = 8  #: [-] setups held by each ``memoized`` builder


class _Bounded(OrderedDict):
    def __init__(self, size: int):
        super().__init__()
        self.size = size

    def get_or_build(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The value kept for ``key`` (now the most recently used), else ``build()``, kept."""
        if key in self:
            self.move_to_end(key)
            return self[key]
        self[key] = value = build()
        while len(self) > self.size:
            self.popitem(last=False)
        return value


_programs = _Bounded(PROGRAMS_KEPT)


def program(owner: Any, name: Hashable, build: Callable[[], Callable]) -> Callable:
    """``build()`` (a jitted function closing over ``owner`` only), built once per ``owner``
    object and ``name`` while it stays among the last ``PROGRAMS_KEPT``. The entry holds the
    owner, so no other object can take its id while it is kept."""
    return _programs.get_or_build((id(owner), name), lambda: (owner, build()))[1]


def memoized(key_of: Callable[..., Hashable]):
    """Decorator: the wrapped builder's result for ``key_of(*args, **kwargs)`` is returned again
    for arguments with the same key (which must determine the result), while it stays among the
    last ``SETUPS_KEPT``. JAX's float64 mode is part of the key: it sets the arrays' dtype."""

    def decorate(build):
        kept = _Bounded(SETUPS_KEPT)

        @functools.wraps(build)
        def wrapper(*args, **kwargs):
            key = (bool(jax.config.read("jax_enable_x64")), key_of(*args, **kwargs))
            return kept.get_or_build(key, lambda: build(*args, **kwargs))

        return wrapper

    return decorate
