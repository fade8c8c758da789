"""The safety layer of ``armrl.control.safety`` in the real-time kernels: its one rule bound to
numba's scalar helpers (``rule_numba``) and applied in place (``apply_safety``)."""

from __future__ import annotations

import math

from numba import njit

from armrl.control import safety as safety_layer


@njit(cache=True)
def _nb_where(condition, a, b):
    return a if condition else b


@njit(cache=True)
def _nb_maximum(a, b):
    return a if a > b else b


@njit(cache=True)
def _nb_clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def _nb_sin(x):
    return math.sin(x)


@njit(cache=True)
def _nb_cos(x):
    return math.cos(x)


#: The safety layer's one rule (``armrl.control.safety._rule``) on scalars, for the kernels.
rule_numba = njit(cache=True, fastmath=False)(
    safety_layer.bind(
        _where=_nb_where, _maximum=_nb_maximum, _clip=_nb_clip, _sin=_nb_sin, _cos=_nb_cos
    )
)


@njit(cache=True, fastmath=False)
def apply_safety(limits, safety, obs, torque, dt, l1, l2):
    """The layer on ``torque`` [N·m] in place, for this step's observation (the 11 numbers of
    ``armrl.realtime.policy``), the control period ``dt`` [s] and the links ``l1``, ``l2`` [m];
    ``limits``: ``armrl.control.safety.PACKED_FIELDS``, ``safety``: its ``STATE_FIELDS``."""
    t1, t2, out, touched, back = rule_numba(
        limits[0], limits[1], limits[2], limits[3], limits[4], limits[5], limits[6], limits[7],
        limits[8], limits[9], dt, l1, l2, torque[0], torque[1],
        obs[0], obs[1], obs[2], obs[3], obs[4], obs[6], obs[7], obs[8],
        safety[0], safety[1], safety[2], safety[3], safety[4],
    )  # fmt: skip
    torque[0], torque[1] = t1, t2
    safety[0], safety[1], safety[2], safety[3], safety[4] = t1, t2, out, touched, back
