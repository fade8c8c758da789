"""Trajectory tracking of paper Sec. 5: the one-link (5.1) and two-link (5.2) experiments.

Description
    A PID (eq. 22) or PD (eq. 25) drives the joints along a desired trajectory; errors are in
    degrees and the motor torque is Ka · U (docs/paper-readings.md, "Section 5 plant"). An optional
    learning compensator adds a
    torque. An *iteration* is one run of the whole trajectory from the same start.

Trajectories
    Experiment 1, eqs. (18)-(19): a 180° move of joint 2 in 1.5 s (velocity ramps up to
    180°/s over 0.5 s, holds, ramps down), integrated sample by sample; 2.5 s run.
    Experiment 2, eq. (23): theta_d = -90° cos(180° · kT) for both joints; 2 s run.

Cost
    Eq. (20): r = |theta_d - theta| / 1.5 (degrees), clipped to [0, 1]; with several joints the
    mean over joints (our choice: the paper has one critic and does not say).

Plant assumptions (docs/paper-readings.md, "Section 5 plant", each a field): viscous friction
b = 2 N·m·s/rad per joint;
Ka = 1 (exp. 1), (10, 3) (exp. 2); torque limits 15 N·m (exp. 1) and (150, 30) N·m (exp. 2),
applied by clamping U; the 3 kg load is a point mass at the tip; the noise torques act while
0° < theta < 15° (+20 N·m on motor 1, +5 N·m on motor 2).

References
    Song & Sun, Sec. 5, eqs. 18-25, Figs. 8-12.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.sim.disturbances import paper_noise_torque
from armrl.sim.dynamics import ArmParams
from armrl.sim.plants import OneLinkPlant, Plant, TwoLinkPlant


def one_link_trajectory(steps: int = 2500, dt: float = 1e-3) -> np.ndarray:
    """Eqs. (18)-(19): theta_d(k) = theta_d(k-1) + dtheta_d(kT) T [deg], shape (steps, 1)."""
    t = np.arange(steps) * dt
    rate = np.select(
        [t < 0.5, t < 1.0, t < 1.5],
        [180.0 * t * 2.0, np.full_like(t, 180.0), 180.0 - 180.0 * (t - 1.0) * 2.0],
        0.0,
    )
    theta = np.cumsum(rate * dt) - rate[0] * dt  # theta_d(0) = 0, then eq. (19)
    return theta[:, None]


def two_link_trajectory(steps: int = 2000, dt: float = 1e-3) -> np.ndarray:
    """Eq. (23): theta_d = -90° cos(180° kT) for both joints [deg], shape (steps, 2)."""
    t = np.arange(steps) * dt
    theta = -90.0 * np.cos(np.radians(180.0 * t))
    return np.stack([theta, theta], axis=1)


def tracking_cost(e_deg: Array, scale_deg: float = 1.5) -> Array:
    """Eq. (20): |theta_d - theta| / scale, clipped to [0, 1], mean over joints."""
    return jnp.mean(jnp.clip(jnp.abs(e_deg) / scale_deg, 0.0, 1.0), axis=-1)


class TrackingTask(NamedTuple):
    plant: Plant
    q0: Array  #: [rad] start angles
    theta_d: Array  #: [deg] desired angles per step, shape (steps, n_joints)
    ka: Array  #: [N·m/U] torque gain per joint
    u_max: Array  #: [U] clamp of the controller output (torque limit / Ka)
    critic_scale: float = 1.5  #: [deg] eq. (20)
    rate_d: Array | None = None  #: [deg/s] the trajectory's own rate (none: forward difference)
    accel_d: Array | None = None  #: [deg/s²] its acceleration (none: from differences)


def one_link_task(
    load: float = 3.0,
    friction: float = 2.0,
    tau_max: float = 15.0,
    ka: float = 1.0,
    steps: int = 2500,
    dt: float = 1e-3,
    critic_scale: float = 1.5,
) -> TrackingTask:
    """Experiment 1 (Sec. 5.1): link 2 alone, with the 3 kg load as the disturbance."""
    arm = ArmParams(m_load=load, b2=friction, tau_max2=tau_max)
    return TrackingTask(
        plant=OneLinkPlant(arm=arm, dt=dt),
        q0=jnp.zeros(1),
        theta_d=jnp.asarray(one_link_trajectory(steps, dt)),
        ka=jnp.full(1, ka),
        u_max=jnp.full(1, tau_max / ka),
        critic_scale=critic_scale,
    )


def two_link_task(
    noise_torque: bool = True,
    friction: float = 2.0,
    tau_max: tuple[float, float] = (150.0, 30.0),
    ka: tuple[float, float] = (10.0, 3.0),
    steps: int = 2000,
    dt: float = 1e-3,
    noise_magnitude: tuple[float, float] = (20.0, 5.0),
    noise_window_deg: tuple[float, float] = (0.0, 15.0),
    critic_scale: float = 1.5,
) -> TrackingTask:
    """Experiment 2 (Sec. 5.2): both links, with the noise torques as the disturbance."""
    arm = ArmParams(b1=friction, b2=friction, tau_max1=tau_max[0], tau_max2=tau_max[1])
    lower, upper = (math.radians(a) for a in noise_window_deg)
    noise = paper_noise_torque()._replace(
        lower=jnp.full(2, lower),
        upper=jnp.full(2, upper),
        torque=jnp.asarray(noise_magnitude, dtype=float),
    )
    return TrackingTask(
        plant=TwoLinkPlant(arm=arm, dt=dt, disturbance=noise if noise_torque else None),
        q0=jnp.radians(jnp.array([-90.0, -90.0])),
        theta_d=jnp.asarray(two_link_trajectory(steps, dt)),
        ka=jnp.asarray(ka),
        u_max=jnp.asarray(tau_max) / jnp.asarray(ka),
        critic_scale=critic_scale,
    )


def degrees(q: Array) -> Array:
    return q * (180.0 / math.pi)


def rms(e: Array) -> Array:
    """RMS over steps, per joint [deg]."""
    return jnp.sqrt(jnp.mean(e * e, axis=0))
