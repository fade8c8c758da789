"""Set-point profiles: a desired force [N] or speed [cm/s] as a function of time in the trial.

One pytree form covers every kind, so a profile is data (jit, vmap, a per-trial draw)::

    value(t) = table(t) + amplitude * sin(2 pi frequency t + phase)

``table`` is the breakpoints ``(times, values)`` either held (a step function: ``values[i]`` on
``[times[i], times[i+1])``) or linearly interpolated; before ``times[0]`` and after
``times[-1]`` it holds the end value. A constant is one breakpoint; ``steps`` holds; ``ramp``
and ``csv`` interpolate; ``sine`` is a constant offset plus the sine term.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array


class Profile(NamedTuple):
    times: Array | tuple[float, ...]  #: [s] breakpoints, strictly increasing
    values: Array | tuple[float, ...]  #: the value at each breakpoint
    linear: float = 0.0  #: 1: interpolate between breakpoints; 0: hold (steps)
    amplitude: float = 0.0  #: of the sine term
    frequency: float = 0.0  #: [Hz] of the sine term
    phase: float = 0.0  #: [rad] of the sine term


def constant(value: float) -> Profile:
    return Profile((0.0,), (float(value),))


def steps(times, values) -> Profile:
    return Profile(tuple(map(float, times)), tuple(map(float, values)))


def ramp(times, values) -> Profile:
    return Profile(tuple(map(float, times)), tuple(map(float, values)), linear=1.0)


def sine(offset: float, amplitude: float, frequency: float, phase: float = 0.0) -> Profile:
    return Profile((0.0,), (float(offset),), 0.0, float(amplitude), float(frequency), float(phase))


def value(profile: Profile, t: Array, xp=jnp) -> Array:
    """The profile at time ``t`` [s] (any shape; ``xp``: ``jax.numpy`` or ``numpy``)."""
    times = xp.asarray(profile.times, dtype=float)
    values = xp.asarray(profile.values, dtype=float)
    t = xp.asarray(t, dtype=float)
    index = xp.clip(xp.searchsorted(times, t, side="right") - 1, 0, values.shape[-1] - 1)
    held = values[index]
    table = xp.where(xp.asarray(profile.linear) > 0, xp.interp(t, times, values), held)
    omega = 2.0 * math.pi * xp.asarray(profile.frequency, dtype=float)
    return table + xp.asarray(profile.amplitude, float) * xp.sin(omega * t + profile.phase)


def change_ahead(profile: Profile, t: Array, horizon: float) -> Array:
    """``value(t + horizon) - value(t)``: the coming change a learner can act on early."""
    return value(profile, jnp.asarray(t) + horizon) - value(profile, t)


def start_value(profile: Profile) -> float | Array:
    """The value at t = 0 (where the surface is placed: the tip starts Fd(0)/k inside)."""
    return value(profile, 0.0)


def random_steps(
    key: Array, low: float, high: float, segments: int, duration: float, min_hold: float
) -> Profile:
    """A stepped profile drawn for one training trial: ``segments`` levels uniform in
    [low, high], the first from t = 0, the switching times uniform in [min_hold, duration -
    min_hold] and sorted (so a level may last less than ``min_hold`` between two switches)."""
    k_values, k_times = jax.random.split(key)
    levels = jax.random.uniform(k_values, (segments,), minval=low, maxval=high)
    switches = jnp.sort(
        jax.random.uniform(k_times, (segments - 1,), minval=min_hold, maxval=duration - min_hold)
    )
    return Profile(jnp.concatenate([jnp.zeros(1), switches]), levels)


def settling_times(
    profile: Profile, t: Array, signal: Array, band: float, duration: float, reach: bool = False
) -> list[float | None]:
    """Per step of a held profile, the time [s] from the step until ``|signal - value|`` stays
    within ``band`` up to the next step (or ``duration``); None where it never settles. With
    ``reach``, the time until it first comes within ``band`` instead. ``t`` [s] and ``signal``
    are the sampled run (numpy-compatible, same length)."""
    import numpy as np

    t = np.asarray(t, float)
    error = np.abs(np.asarray(signal, float) - np.asarray(value(profile, t)))
    times = [float(x) for x in profile.times] + [float(duration)]
    out: list[float | None] = []
    for start, end in itertools.pairwise(times):
        window = np.flatnonzero((t >= start) & (t < end))
        inside = window[error[window] <= band]
        outside = window[error[window] > band]
        if reach:
            out.append(float(t[inside[0]] - start) if inside.size else None)
        elif window.size == 0 or (outside.size and outside[-1] == window[-1]):
            out.append(None)
        else:
            out.append(0.0 if outside.size == 0 else float(t[outside[-1] + 1] - start))
    return out
