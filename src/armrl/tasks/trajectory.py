"""Desired joint trajectories for Sec. 5 tasks, sampled at the control period, with their rate
and acceleration from the trajectory itself.

Kinds (angles in degrees, one column per joint):

* ``paper``: the experiment's own (eqs. 18-19 or eq. 23);
* ``move``: eqs. 18-19's profile for any angle and duration (rate ramped up over a third, held,
  ramped down), integrated sample by sample as eq. 19 does;
* ``min_jerk``: rest-to-rest quintic segments through waypoints at given times,
  theta = a + (b - a)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t_i) / (t_{i+1} - t_i), held
  before the first and after the last waypoint;
* ``waves``: theta_j = offset_j + amplitude_j cos(2 pi f_j t + phase_j) (eq. 23's form);
* ``csv``: rows ``t, theta_1[, theta_2]`` through a smoothing spline (scipy's
  ``make_smoothing_spline``, its penalty chosen by generalised cross-validation), held past
  the last row.

``paper`` and ``move`` carry no separate rate: eq. 19 defines theta_d as the running sum of its
rate samples, so its forward difference is that rate (what the learners read today). The other
kinds give their analytic derivatives, or the spline's.

A trajectory that does not start at rest is accepted: the arm starts at rest at theta_d(0) and
the controller catches up, its transient counted in the error.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Trajectory(NamedTuple):
    theta: np.ndarray  #: [deg] (steps, n_joints)
    rate: np.ndarray | None = None  #: [deg/s] (steps, n_joints); none: theta's forward difference
    accel: np.ndarray | None = None  #: [deg/s²]; none: from differences


def move(angle_deg, duration: float, steps: int, dt: float = 1e-3) -> np.ndarray:
    """Eqs. (18)-(19)'s profile for any move: ramp up over a third, hold, ramp down [deg];
    ``angle_deg`` one value or one per joint, shape (steps, n)."""
    t = np.arange(steps) * dt
    ramp = duration / 3.0
    columns = []
    for angle in np.atleast_1d(np.asarray(angle_deg, float)):
        peak = angle / (duration - ramp)
        rate = np.select(
            [t < ramp, t < 2 * ramp, t < duration],
            [peak * t / ramp, np.full_like(t, peak), peak - peak * (t - 2 * ramp) / ramp],
            0.0,
        )
        columns.append(np.cumsum(rate * dt) - rate[0] * dt)
    return np.stack(columns, axis=1)


def min_jerk(waypoints, times, t: np.ndarray) -> Trajectory:
    """Quintic rest-to-rest segments through ``waypoints`` [deg] (one row per waypoint) at
    ``times`` [s]; theta, rate and acceleration at the instants ``t``."""
    points = np.asarray(waypoints, float)
    knots = np.asarray(times, float)
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    span = knots[i + 1] - knots[i]
    s = np.clip((t - knots[i]) / span, 0.0, 1.0)[:, None]
    moving = ((t >= knots[0]) & (t <= knots[-1]))[:, None]
    delta = points[i + 1] - points[i]
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    d_shape = (30 * s**2 - 60 * s**3 + 30 * s**4) / span[:, None]
    dd_shape = (60 * s - 180 * s**2 + 120 * s**3) / span[:, None] ** 2
    theta = points[i] + delta * shape
    rate = np.where(moving, delta * d_shape, 0.0)
    return Trajectory(theta, rate, np.where(moving, delta * dd_shape, 0.0))


def waves(amplitudes, frequencies, offsets, phases, t: np.ndarray) -> Trajectory:
    """theta_j = offset_j + amplitude_j cos(2 pi f_j t + phase_j) and its derivatives."""
    a, f, c, p = (np.asarray(v, float)[None, :] for v in (amplitudes, frequencies, offsets, phases))
    w = 2.0 * math.pi * f
    arg = w * t[:, None] + p
    return Trajectory(c + a * np.cos(arg), -a * w * np.sin(arg), -a * w * w * np.cos(arg))


def spline(times, rows, t: np.ndarray, smoothing: float | None = None) -> Trajectory:
    """A cubic smoothing spline through ``rows`` [deg] (one column per joint) at ``times`` [s]
    with penalty ``smoothing`` (none: chosen by generalised cross-validation), held at its end
    values past the last time (rate and acceleration zero there). Its second derivative is
    zero at both ends (a natural spline)."""
    from scipy.interpolate import make_smoothing_spline

    x = np.asarray(times, float)
    y = np.asarray(rows, float)
    inside = np.clip(t, x[0], x[-1])
    held = ((t < x[0]) | (t > x[-1]))[:, None]
    theta, rate, accel = [], [], []
    for j in range(y.shape[1]):
        curve = make_smoothing_spline(x, y[:, j], lam=smoothing)
        theta.append(curve(inside))
        rate.append(curve.derivative(1)(inside))
        accel.append(curve.derivative(2)(inside))
    stack = lambda cols: np.stack(cols, axis=1)  # noqa: E731
    return Trajectory(
        stack(theta), np.where(held, 0.0, stack(rate)), np.where(held, 0.0, stack(accel))
    )


def sample(spec, paper: np.ndarray, dt: float) -> Trajectory:
    """The trajectory ``spec`` (``"paper"`` or a trajectory config) over as many steps as
    ``paper``, the experiment's own trajectory [deg], (steps, n)."""
    steps = paper.shape[0]
    if spec == "paper":
        return Trajectory(np.asarray(paper, float))
    t = np.arange(steps) * dt
    kind = spec.kind
    if kind == "move":
        return Trajectory(move(spec.angle, spec.duration, steps, dt))
    if kind == "min_jerk":
        return min_jerk(spec.waypoints, spec.times, t)
    if kind == "waves":
        phases = spec.phases if spec.phases is not None else [0.0] * len(spec.amplitudes)
        return waves(spec.amplitudes, spec.frequencies, spec.offsets, phases, t)
    return spline(spec.times, spec.rows, t, spec.smoothing)
