"""Force/velocity tracking on a stiffness surface (paper Sec. 4; docs/paper-readings.md,
"Section 4 task").

Description
    The two-link arm presses on a surface (default: the inside of an 8 cm bore, k = 100 N/m)
    and must hold the normal force Fd = 1 N while sliding along it at Vd = 5 cm/s.

Action
    Joint torques [N·m], shape (2,), held for one control period (1 ms); saturated by the arm's
    torque limits.

Observation (the paper's six learner inputs, Sec. 3)
    ====  ===========================  =========
    idx   quantity                     unit
    ====  ===========================  =========
    0     force error Fd - F           N
    1     velocity error (Vd - V) / 5  (cm/s)/5
    2, 3  theta1, theta2               rad
    4, 5  dtheta1, dtheta2             rad/s
    ====  ===========================  =========

Cost (eq. 17, with the printed ``max`` read as ``min``)
    r = min(1, ½ (|Fd - F| + |(Vd - V) / 5|)), V in cm/s. Smaller is better.

Starting state
    theta = (45°, -45°) at rest; the surface is placed so the tip starts Fd/k inside it.

Termination
    r = 1 (the paper's failure signal); a plant failure (non-finite state, joint or workspace
    limit); optionally contact loss: F below ``contact_loss_threshold`` for longer than
    ``contact_loss_grace`` seconds (off in paper mode). A trial lasting 10 s is a truncation,
    handled by the caller.

Set points
    Fd and Vd are constants (the paper's) or ``armrl.tasks.profile`` profiles of the time in
    the trial (``force_profile``, ``speed_profile``): eq. 17, the observation and the end rules
    use their values at each step (``at_time``); the surface is placed for Fd(0). The failure
    level of eq. 17 is ``failure_cost`` (paper: r = 1).

Measured fact (docs/paper-readings.md, "The glide loophole"): eq. 17 reaches 1 only when
|eF| + |eV|/5 >= 2, so an arm that leaves
the surface (F = 0) and glides at about 5 cm/s has r = 0.5 and never fails.

References
    Song & Sun, Sec. 4, eqs. 13-17; Gullapalli (1990).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.sim import plants
from armrl.sim.plants import PlantState, TwoLinkPlant
from armrl.sim.surfaces import place_surface, start_tip
from armrl.tasks import profile
from armrl.tasks.profile import Profile


class TrialEnd(enum.IntEnum):
    """Why a trial stopped (0: it did not)."""

    NONE = 0
    REINFORCEMENT = 1  #: r = 1, eq. (17)
    CONTACT_LOSS = 2
    NON_FINITE = 3
    JOINT_LIMIT = 4
    WORKSPACE = 5
    TIMEOUT = 6  #: the trial reached its full length (a success by the paper's count)


TRIAL_END_REASONS: tuple[str, ...] = tuple(e.name.lower() for e in TrialEnd)


class ForceTrackingParams(NamedTuple):
    plant: TwoLinkPlant
    q0: Array  #: [rad] reset configuration (paper: 45°, -45°)
    desired_force: float = 1.0  #: [N] Fd
    desired_speed: float = 5.0  #: [cm/s] Vd
    contact_loss_threshold: float = 0.1  #: [N] F below this counts as out of contact
    contact_loss_grace: float = math.inf  #: [s] allowed time out of contact (inf: rule off)
    failure_cost: float = 1.0  #: [-] eq. 17's r at which a trial fails (paper: 1)
    force_profile: Profile | None = None  #: [N] Fd over time (none: the constant above)
    speed_profile: Profile | None = None  #: [cm/s] Vd over time (none: the constant above)


def at_time(params: ForceTrackingParams, t: Array, xp: Any = jnp) -> ForceTrackingParams:
    """The task with ``desired_force`` / ``desired_speed`` set to their profiles' values at
    ``t`` [s] (unchanged where a set point has no profile)."""
    if params.force_profile is not None:
        params = params._replace(desired_force=profile.value(params.force_profile, t, xp))
    if params.speed_profile is not None:
        params = params._replace(desired_speed=profile.value(params.speed_profile, t, xp))
    return params


class TaskState(NamedTuple):
    plant: PlantState
    out_of_contact: Array  #: [s] time F has been below the contact threshold


class StepInfo(NamedTuple):
    force: Array  #: [N] normal force F
    speed: Array  #: [cm/s] tangential tip velocity V
    reason: Array  #: int32 ``TrialEnd`` code (NONE while running)
    desired_force: Array | float = 1.0  #: [N] Fd at this step
    desired_speed: Array | float = 5.0  #: [cm/s] Vd at this step


def make_params(
    path: str = "circle",
    stiffness: float = 100.0,
    direction: float = 1.0,
    plant: TwoLinkPlant | None = None,
    q0_deg: tuple[float, float] = (45.0, -45.0),
    desired_force: float | Profile = 1.0,
    contact_loss_grace: float = math.inf,
    radius: float = 0.08,
    desired_speed: float | Profile = 5.0,
    failure_cost: float = 1.0,
) -> ForceTrackingParams:
    """Task parameters with the surface placed at the start tip (docs/paper-readings.md,
    "Surface placement");
    ``radius`` [m] of the bore or disc. A set point that is a ``Profile`` varies over the trial;
    the surface is placed for Fd(0)."""
    plant = TwoLinkPlant() if plant is None else plant
    force_profile = speed_profile = None
    if isinstance(desired_force, Profile):
        force_profile = desired_force
        desired_force = float(profile.start_value(desired_force))
    if isinstance(desired_speed, Profile):
        speed_profile = desired_speed
        desired_speed = float(profile.start_value(desired_speed))
    q0 = jnp.radians(jnp.asarray(q0_deg, dtype=float))
    surface = place_surface(
        path,
        start_tip(plant.arm, q0),
        stiffness,
        desired_force=desired_force,
        direction=direction,
        radius=radius,
    )
    return ForceTrackingParams(
        plant=plant.replace(surface=surface),
        q0=q0,
        desired_force=desired_force,
        desired_speed=desired_speed,
        contact_loss_grace=contact_loss_grace,
        failure_cost=failure_cost,
        force_profile=force_profile,
        speed_profile=speed_profile,
    )


def reinforcement(
    params: ForceTrackingParams, force: Array, speed_cm_s: Array, xp: Any = jnp
) -> Array:
    """Eq. (17), corrected: r = min(1, ½ (|Fd - F| + |(Vd - V) / 5|)), V in cm/s (``xp``:
    ``jax.numpy`` or ``numpy``)."""
    e_force = xp.abs(params.desired_force - force)
    e_speed = xp.abs((params.desired_speed - speed_cm_s) / 5.0)
    return xp.minimum(1.0, 0.5 * (e_force + e_speed))


def out_of_contact(
    params: ForceTrackingParams, force: Array, previous: Array, xp: Any = jnp
) -> Array:
    """The time [s] F has been below ``contact_loss_threshold``, after a step that reads
    ``force`` [N] (``previous``: that time before the step)."""
    return xp.where(force < params.contact_loss_threshold, previous + params.plant.dt, 0.0)


def _readings(
    params: ForceTrackingParams, state: PlantState, plant: plants.PlantInterface
) -> tuple[Array, Array, Array]:
    obs = plant.observe(params.plant, state)
    return obs.contact.force, 100.0 * obs.contact.tangential_velocity, obs.failure


def observation(
    params: ForceTrackingParams,
    state: TaskState,
    plant: plants.PlantInterface = plants.SIMULATED,
) -> Array:
    """The paper's six learner inputs (see the module docstring)."""
    xp = plant.xp
    force, speed, _ = _readings(params, state.plant, plant)
    params = at_time(params, plants.elapsed(params.plant, state.plant), xp)
    return xp.concatenate(
        [
            xp.stack([params.desired_force - force, (params.desired_speed - speed) / 5.0], -1),
            state.plant.q,
            state.plant.dq,
        ],
        axis=-1,
    )


def reset(
    params: ForceTrackingParams,
    key: Array | None = None,
    plant: plants.PlantInterface = plants.SIMULATED,
) -> tuple[TaskState, Array]:
    """The paper's reset: theta = theta0 at rest; ``key`` starts the plant's sensor and
    actuator noise (``armrl.sim.plants.initial_state``; unused without them)."""
    start = (
        plant.initial_state(params.plant, params.q0)
        if key is None
        else plant.initial_state(params.plant, params.q0, key=key)
    )
    state = TaskState(start, plant.xp.zeros(()))
    return state, observation(params, state, plant)


#: ``TrialEnd`` of each ``armrl.sim.plants.Failure`` code
PLANT_TO_END = (TrialEnd.NONE, TrialEnd.NON_FINITE, TrialEnd.JOINT_LIMIT, TrialEnd.WORKSPACE)
# The codes as plain ints for the host loops (an IntEnum member's lookup costs microseconds).
_NONE, _REINFORCEMENT, _CONTACT_LOSS = (
    int(TrialEnd.NONE),
    int(TrialEnd.REINFORCEMENT),
    int(TrialEnd.CONTACT_LOSS),
)
_PLANT_TO_END = tuple(int(e) for e in PLANT_TO_END)
_PLANT_TO_END_NP = np.asarray(_PLANT_TO_END, np.int32)


def end_reason(
    params: ForceTrackingParams,
    cost: Array,
    out_of_contact: Array,
    plant_failure: Array,
    xp: Any = jnp,
) -> Array:
    """The ``TrialEnd`` code of a step: plant failure, then contact loss, then r = 1."""
    reason = xp.where(cost >= params.failure_cost, _REINFORCEMENT, _NONE)
    reason = xp.where(out_of_contact > params.contact_loss_grace, _CONTACT_LOSS, reason)
    table = _PLANT_TO_END_NP if xp is np else xp.asarray(_PLANT_TO_END, xp.int32)
    plant_end = table[plant_failure]
    return xp.where(plant_failure != 0, plant_end, reason).astype(xp.int32)


def step(
    params: ForceTrackingParams,
    state: TaskState,
    action: Array,
    plant: plants.PlantInterface = plants.SIMULATED,
) -> tuple[TaskState, Array, Array, Array, StepInfo]:
    """One control period: ``(state, obs, cost r, failed, info)``, on armrl's simulator or
    any plant behind ``armrl.sim.plants.PlantInterface`` (MuJoCo's, ``armrl.mujoco``)."""
    xp = plant.xp
    plant_state = plant.step(params.plant, state.plant, action)
    obs = plant.observe(params.plant, plant_state)
    force, speed = obs.contact.force, 100.0 * obs.contact.tangential_velocity
    plant_failure = obs.failure
    now = at_time(params, plants.elapsed(params.plant, plant_state), xp)
    cost = reinforcement(now, force, speed, xp)
    out = out_of_contact(params, force, state.out_of_contact, xp)
    new = TaskState(plant_state, out)
    reason = end_reason(params, cost, out, plant_failure, xp)
    cost = xp.where(xp.isfinite(cost), cost, 1.0)
    return (
        new,
        observation(params, new, plant),
        cost,
        reason != _NONE,
        # The metrics judge the true force; the rules and the learner see the sensor's.
        StepInfo(
            force if obs.true_force is None else obs.true_force,
            speed,
            reason,
            now.desired_force,
            now.desired_speed,
        ),
    )


# -- success ---------------------------------------------------------------------------------


class SuccessCriterion(NamedTuple):
    """A successful trial (docs/paper-readings.md, "Evaluation protocol"): it lasts its full
    length and tracks within both tolerances on average."""

    duration: float = 10.0  #: [s] the trial's full length (the paper's 10 s)
    force_error: float = 0.1  #: [N] largest mean |F - Fd| over the trial
    speed_error: float = 0.5  #: [cm/s] largest mean |V - Vd| over the trial

    def full(self, survival: Any, duration: float | None = None) -> Any:
        """Whether a trial that lived ``survival`` [s] lasted ``duration`` [s] (default: the
        criterion's), to 1 us."""
        return survival >= (self.duration if duration is None else duration) - 1e-6

    def within(self, force_error: Any, speed_error: Any) -> Any:
        """Whether mean |F - Fd| [N] and mean |V - Vd| [cm/s] are within the tolerances."""
        return (force_error <= self.force_error) & (speed_error <= self.speed_error)

    def passes(
        self, survival: Any, force_error: Any, speed_error: Any, duration: float | None = None
    ) -> Any:
        """The criterion on a trial's survival [s], mean |F - Fd| [N], mean |V - Vd| [cm/s]
        (numbers, or NumPy / JAX arrays element-wise)."""
        return self.full(survival, duration) & self.within(force_error, speed_error)


#: [-] the success tolerances as a fraction of the set points: mean |F - Fd| <= this x Fd and
#: mean |V - Vd| <= this x |Vd|
SUCCESS_FRACTION = 0.1


def success_for(desired_force: float, desired_speed: float) -> SuccessCriterion:
    """The criterion that scales with the task: tolerances ``SUCCESS_FRACTION`` of Fd [N]
    and of |Vd| [cm/s] (at the paper's Fd = 1 N, Vd = 5 cm/s: 0.1 N and 0.5 cm/s)."""
    return SuccessCriterion(
        force_error=SUCCESS_FRACTION * float(desired_force),
        speed_error=SUCCESS_FRACTION * abs(float(desired_speed)),
    )


#: The criterion of the paper's set points (every planar task is judged by it)
SUCCESS = success_for(1.0, 5.0)


def first_success(passed: Any) -> int | None:
    """The index of a seed's first successful trial (None if none), from its trials' pass
    flags in order."""
    import numpy as np

    hits = np.flatnonzero(np.asarray(passed))
    return int(hits[0]) if hits.size else None


def median_first_success(firsts: Sequence[int | float | None]) -> float | None:
    """Median trials to the first success over seeds (``first_success`` per seed): a seed
    without a success counts as later than any seed that did, so the median is None when it
    falls on such a seed (at least half of the seeds, or the upper middle of an even count).

    A lower bound where seeds are still running: give each seed without a success the trials
    it has run plus one (``armrl.tune.sweep`` ranks runs by that)."""
    ordered = sorted(math.inf if f is None else f for f in firsts)
    n = len(ordered)
    if n == 0:
        return None
    middle = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])
    return None if middle == math.inf else middle
