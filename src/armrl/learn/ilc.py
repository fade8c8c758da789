"""Iterative learning control, PD-type (Arimoto, Kawamura & Miyazaki 1984), with a zero-phase
Q-filter: the feed-forward of the next run of the same trajectory from this run's error.

    u_{j+1}(k) = Q[ u_j(k) + kp e_j(k + l) + kd (e_j(k + l) - e_j(k + l - 1)) ]

u in controller units U (added to the PID's output), e in degrees, l the lead in steps. Q is a
first-order low-pass run forwards then backwards (no phase lag); without it the high-frequency
error grows from run to run and ILC diverges (docs/paper-readings.md, "Section 5 learners").
For the static plant e = r - g u, P-type
with no lead and no filter, e_{j+1} = (1 - g kp) e_j: the rate the tests check.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array


class ILCParams(NamedTuple):
    kp: float = 0.3  #: [U/deg] on e(k + lead) (docs/paper-readings.md)
    kd: float = 30.0  #: [U/deg] on the error's change per step (ditto)
    lead: int = 1  #: [steps] how far ahead of k the error is read (static)
    q_filter: float = 0.9  #: [-] pole of the low-pass (0: no filter)


def zero_phase_lowpass(x: Array, pole: float) -> Array:
    """y = (1 - pole) / (1 - pole z^-1) applied forwards, then backwards, along axis 0."""

    def run(signal: Array) -> Array:
        def body(y, xk):
            y = pole * y + (1.0 - pole) * xk
            return y, y

        return jax.lax.scan(body, signal[0], signal)[1]

    return run(run(x)[::-1])[::-1]


def shifted(e: Array, lead: int) -> Array:
    """e(k + lead) along axis 0, the last value held past the end."""
    if lead == 0:
        return e
    return jnp.concatenate([e[lead:], jnp.repeat(e[-1:], lead, axis=0)], axis=0)


def update(params: ILCParams, u: Array, e: Array) -> Array:
    """The next run's feed-forward from this run's ``u`` and error ``e`` (both (steps, joints))."""
    ahead = shifted(e, params.lead)
    if params.lead >= 1:
        before = shifted(e, params.lead - 1)
    else:
        before = jnp.concatenate([e[:1], e[:-1]], axis=0)
    raw = u + params.kp * ahead + params.kd * (ahead - before)
    if params.q_filter == 0.0:
        return raw
    return zero_phase_lowpass(raw, params.q_filter)
