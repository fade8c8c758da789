"""Trajectory-tracking policies: the paper's PID (eq. 22) or PD (eq. 25) with the compensator a
Sec. 5 learner trained, as one deterministic controller per seed.

Compensators (``compensator`` in the header), each exactly the torque of its training rollout
(``armrl.train.iterations``):

* ``ilc``: tau = Ka (U_fb + u_ff(k)), u_ff the learned table, one row per step of the trained
  trajectory: valid for that trajectory only (the header's ``valid_for`` says so, and an
  evaluation on another trajectory carries the note);
* ``fel``: tau = Ka (U_fb + N(z_k)), N the FEL network on the desired motion (and the state);
* ``fel_ilc``: both;
* ``fel_model``, ``adaptive_ff``: tau = sat(Ka U_fb + Y(theta_d, dtheta_d, ddtheta_d) w), w the
  learned (or identified) parameters; the file holds the estimate, frozen;
* ``fel_model_ilc``: the same plus Ka u_ff(k);
* ``td``: tau = Ka U_fb + a, a = mu(x) of the TD actor, chosen every ``period_steps`` steps from
  the block features of ``armrl.tasks.tracking_blocks`` and held;
* ``srv``: the paper's Fig. 8, tau = Ka U_fb + mu(x), mu the SRV actor's mean (eqs. 1, 9-11) on
  e(k), e(k-1), e(k-2), U(k-1), theta and dtheta.

Observation (``TrackingObservation``, per 1 ms step): q [rad], dq [rad/s] of the driven joints.
The desired trajectory theta_d [deg] (one row per step) is part of the policy
(``with_trajectory`` changes it); the step count is its state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.control import pid
from armrl.learn import fel, networks, td
from armrl.policy.header import arm_from_json, arm_to_json
from armrl.sim import plants
from armrl.tasks import tracking_blocks as tb
from armrl.tasks.trajectory_tracking import TrackingTask, degrees

COMPENSATORS = ("ilc", "fel", "fel_ilc", "fel_model", "fel_model_ilc", "adaptive_ff", "td", "srv")
TIME_INDEXED = ("ilc", "fel_ilc", "fel_model_ilc")  #: carry a per-step table u_ff(k)
REGRESSOR = ("fel_model", "fel_model_ilc", "adaptive_ff")
NETWORK = ("fel", "fel_ilc")

OBSERVATION_FIELDS = {
    "q": "[rad] angles of the driven joints (n,)",
    "dq": "[rad/s] rates of the driven joints (n,)",
}


class TrackingObservation(NamedTuple):
    q: Array  #: [rad]
    dq: Array  #: [rad/s]


class TrackingSpec(NamedTuple):
    """The static part of a tracking policy."""

    compensator: str
    controller: str  #: "pid" or "pd"
    fel_with_state: bool = False  #: FEL also sees theta / 90 deg and dtheta / 180 deg/s
    period_steps: int = 10  #: [-] TD: physics steps per decision
    action_scale: tuple[float, ...] = ()  #: [N·m] TD: a_max per joint


class TrackingState(NamedTuple):
    k: Array  #: int32 step along the trajectory
    controller: Any  #: the PID / PD state
    e1: Array  #: [deg] the previous step's error
    action: Array  #: [N·m] TD: the held compensator torque
    e2: Array  #: [deg] the error two steps back (SRV features)
    feedback: Array  #: [N·m] the controller's torque Ka U of the previous step (SRV features)


def task_of(plant, arrays: dict[str, Array]) -> TrackingTask:
    """The tracking task the tables are computed on (plant, trajectory, Ka, U clamp)."""
    theta_d = arrays["theta_d"]
    return TrackingTask(
        plant,
        jnp.radians(theta_d[0]),
        theta_d,
        arrays["ka"],
        arrays["u_max"],
        rate_d=arrays.get("rate_d"),
        accel_d=arrays.get("accel_d"),
    )


def tables(spec: TrackingSpec, plant, arrays: dict[str, Array]) -> dict[str, Array]:
    """What the compensator reads per step, computed once from the trajectory."""
    from armrl.train import iterations as it

    task = task_of(plant, arrays)
    out = {}
    if spec.compensator in NETWORK:
        out["z"] = it.fel_features(it.desired(task))
    if spec.compensator in REGRESSOR:
        out["y"] = it.desired_regressor(task)
    return out


def init_state(spec: TrackingSpec, arrays: dict[str, Array]) -> TrackingState:
    n = arrays["theta_d"].shape[-1]
    ctrl = pid.incremental_init((n,)) if spec.controller == "pid" else pid.pd_init((n,))
    zeros = jnp.zeros(n)
    return TrackingState(jnp.zeros((), jnp.int32), ctrl, zeros, zeros, zeros, zeros)


def step(
    spec: TrackingSpec,
    plant,
    arrays: dict[str, Array],
    derived: dict[str, Array],
    state: TrackingState,
    obs: TrackingObservation,
) -> tuple[Array, TrackingState]:
    """One 1 ms step: ``(torque [N·m], state)``; see the module docstring per compensator."""
    theta_d = arrays["theta_d"]
    k = jnp.minimum(state.k, theta_d.shape[0] - 1)
    e = theta_d[k] - degrees(obs.q)
    if spec.controller == "pid":
        params = pid.IncrementalPID(arrays["kp"], arrays["ki"], arrays["kd"], arrays["u_max"])
        u, ctrl = pid.incremental_update(params, state.controller, e)
    else:
        params = pid.PD(arrays["kp"], arrays["kd"], arrays["u_max"])
        u, ctrl = pid.pd_update(params, state.controller, e)
    ka = arrays["ka"]
    tau_fb = ka * u
    action = state.action
    # Without a table the training rollouts add a zero u_ff(k): x + 0 is x, bit for bit.
    uff = arrays["u_ff"][k] if spec.compensator in TIME_INDEXED else jnp.zeros_like(e)
    if spec.compensator == "td":
        x = tb.features_at(task_of(plant, arrays), obs.q, obs.dq, state.e1, state.k)
        config = td.TDConfig(action_scale=spec.action_scale)
        mu = td.policy_mean(config, _mlp(arrays, "actor"), x)
        action = jnp.where(state.k % spec.period_steps == 0, mu, state.action)
        torque = tau_fb + action
    elif spec.compensator == "srv":
        from armrl.learn import srv

        x = jnp.concatenate([e, state.e1, state.e2, state.feedback / ka, obs.q, obs.dq])
        config = srv.SRVConfig(action_scale=spec.action_scale)
        torque = tau_fb + srv.actor_mean(config, _mlp(arrays, "actor"), x)
    elif spec.compensator in REGRESSOR:
        feed_forward = fel.model_output(arrays["w"], derived["y"][k])
        torque = plants.clip_motor(plant, tau_fb + feed_forward + ka * uff)
    else:
        u_fb = tau_fb / ka
        ff = uff
        if spec.compensator in NETWORK:
            z = derived["z"][k]
            if spec.fel_with_state:
                z = jnp.concatenate([z, degrees(obs.q) / 90.0, degrees(obs.dq) / 180.0])
            ff = ff + fel.output(fel.FELParams(_mlp(arrays, "fel"), arrays["fel/skip"]), z)
        torque = ka * (u_fb + ff)
    return torque, TrackingState(state.k + 1, ctrl, e, action, state.e1, tau_fb)


def _mlp(arrays: dict[str, Array], prefix: str):
    return networks.from_named_arrays(arrays, f"{prefix}/")


def plant_from_header(header: dict[str, Any]):
    p = header["plant"]
    arm = arm_from_json(p["arm"])
    if p["type"] == "one_link":
        return plants.OneLinkPlant(arm=arm, dt=float(p["dt"]))
    return plants.TwoLinkPlant(arm=arm, dt=float(p["dt"]))


def plant_header(plant) -> dict[str, Any]:
    """The plant fields a tracking policy needs (its type, arm and step), for the header."""
    arm = arm_to_json(plant.arm)
    kind = "one_link" if isinstance(plant, plants.OneLinkPlant) else "two_link"
    return {"type": kind, "arm": arm, "dt": float(plant.dt)}


@dataclass(frozen=True)
class TrackingPolicy:
    """A loaded tracking policy: ``act(obs) -> torque`` with its own state (``reset()``);
    ``init_state`` / ``step`` as pure JAX functions."""

    header: dict[str, Any]
    arrays: dict[str, Array]
    spec: TrackingSpec
    plant: Any
    derived: dict[str, Array]
    _state: list = field(default_factory=list, repr=False, compare=False)

    kind = "tracking"

    def init_state(self) -> TrackingState:
        return init_state(self.spec, self.arrays)

    def step(self, state: TrackingState, obs: TrackingObservation):
        return step(self.spec, self.plant, self.arrays, self.derived, state, obs)

    def reset(self) -> None:
        self._state[:] = [self.init_state()]

    def act(self, obs: TrackingObservation) -> np.ndarray:
        if not self._state:
            self.reset()
        torque, self._state[0] = _jitted(self.spec)(
            self.plant, self.arrays, self.derived, self._state[0], obs
        )
        return np.asarray(torque)

    def with_trajectory(
        self, theta_d: Array, rate_d: Array | None = None, accel_d: Array | None = None
    ) -> TrackingPolicy:
        """The same controller on another desired trajectory [deg], (steps, n), with its rate
        and acceleration where it has them. A time-indexed feed-forward (ILC) keeps its
        table, truncated or padded with its last row: it was learned for the trained
        trajectory only."""
        arrays = {k: v for k, v in self.arrays.items() if k not in ("rate_d", "accel_d")}
        dtype = arrays["theta_d"].dtype
        theta_d = jnp.asarray(theta_d, dtype)
        arrays["theta_d"] = theta_d
        if rate_d is not None:
            arrays["rate_d"] = jnp.asarray(rate_d, dtype)
            arrays["accel_d"] = jnp.asarray(accel_d, dtype)
        if "u_ff" in arrays:
            u = arrays["u_ff"]
            steps = theta_d.shape[0]
            pad = jnp.repeat(u[-1:], max(0, steps - u.shape[0]), axis=0)
            arrays["u_ff"] = jnp.concatenate([u, pad])[:steps]
        return TrackingPolicy(
            self.header, arrays, self.spec, self.plant, tables(self.spec, self.plant, arrays)
        )


_JITTED: dict[TrackingSpec, Any] = {}


def _jitted(spec: TrackingSpec):
    if spec not in _JITTED:
        _JITTED[spec] = jax.jit(lambda p, a, d, s, o: step(spec, p, a, d, s, o))
    return _JITTED[spec]


def from_arrays(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> TrackingPolicy:
    compensator = header["compensator"]
    if compensator not in COMPENSATORS:
        raise ValueError(f"compensator {compensator!r}")
    spec = TrackingSpec(
        compensator=compensator,
        controller=header["controller"]["kind"],
        fel_with_state=bool(header.get("fel_with_state", False)),
        period_steps=int(header.get("period_steps", 10)),
        action_scale=tuple(float(a) for a in header.get("action_scale", ())),
    )
    if spec.controller not in ("pid", "pd"):
        raise ValueError(f"controller {spec.controller!r}")
    dtype = jnp.result_type(float)
    values = {name: jnp.asarray(a, dtype) for name, a in arrays.items()}
    plant = plant_from_header(header)
    return TrackingPolicy(header, values, spec, plant, tables(spec, plant, values))


def rollout(policy: TrackingPolicy, task: TrackingTask) -> Array:
    """One deterministic run of ``task`` (its plant, start and length) under the policy: the
    error e(k) = theta_d(k) - theta(k) [deg] per step, as the training rollouts record it."""
    return _rollout(policy.spec)(policy.plant, policy.arrays, policy.derived, task)


_ROLLOUTS: dict[TrackingSpec, Any] = {}


def _rollout(spec: TrackingSpec):
    if spec not in _ROLLOUTS:

        def run(plant, arrays, derived, task):
            n_steps = int(task.theta_d.shape[0])

            def body(carry, _):
                s, ps = carry
                e = arrays["theta_d"][jnp.minimum(ps.k, n_steps - 1)] - degrees(s.q)
                obs = TrackingObservation(s.q, s.dq)
                torque, ps = step(spec, plant, arrays, derived, ps, obs)
                return (plants.step(task.plant, s, torque), ps), e

            start = (plants.initial_state(task.plant, task.q0), init_state(spec, arrays))
            return jax.lax.scan(body, start, None, length=n_steps)[1]

        _ROLLOUTS[spec] = jax.jit(run)
    return _ROLLOUTS[spec]
