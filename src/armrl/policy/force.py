"""Force-tracking policies: the deterministic controller a force run leaves per seed.

Kinds
    ``td-force``: the TD actor-critic's actor (``armrl.learn.td``) on force tracking at a control
    block (``armrl.tasks.force_blocks``), alone or with a PI / PID force controller under it.
    ``srv-force``: the paper's SRV actor (eqs. 1, 9-11) on the force task at 1 ms.
    ``ppo-force``: PPO's actor (``armrl.learn.ppo``: the mean, a_max tanh of a tanh network, as
    the TD actor's) on the inputs of ``armrl/ForceTracking-v0`` (the td-force features clipped
    to ±``armrl.envs.base.OBS_BOUND``), at a control block, no controller under it. The numba
    kernel (``armrl.realtime.policy``, MuJoCo evaluations) runs it as a td-force actor with the
    same clip.
    ``sac-force``: SAC's deterministic actor (``armrl.learn.sac``: tanh of the squashed
    Gaussian's mean, a tanh network) on the same inputs as ``ppo-force``, run the same way.

Observation (``ForceObservation``, one per physics step, SI units)
    ======================  ======  ==============================================
    field                   unit    meaning
    ======================  ======  ==============================================
    q                       rad     joint angles theta1, theta2
    dq                      rad/s   joint rates
    force                   N       normal contact force F (0 out of contact)
    tangential_velocity     m/s     tip velocity along the travel tangent (V)
    normal_velocity         m/s     tip velocity along the push direction n
    normal                  -       unit push direction n at the contact, (2,)
    tangent                 -       unit travel tangent t, (2,)
    ======================  ======  ==============================================

Action: joint torques [N·m], shape (2,), for the next physics step (the learner's part is held
over its control block; the base controller's part is recomputed every step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.control import force as force_control
from armrl.control import safety as safety_layer
from armrl.envs.base import OBS_BOUND
from armrl.errors import ConfigError
from armrl.learn import networks, srv, td
from armrl.learn.networks import MLPParams
from armrl.sim.dynamics import ArmParams, jacobian
from armrl.sim.surfaces import ContactReading
from armrl.tasks import force_features as ff
from armrl.tasks import profile

KINDS = ("td-force", "srv-force", "ppo-force", "sac-force")
#: The kinds whose actor reads the Gymnasium env's observation: the features clipped to
#: ±``OBS_BOUND`` (the JAX step here and the numba kernel both read ``input_bound``).
ENV_OBSERVATION_KINDS = ("ppo-force", "sac-force")


def input_bound(kind: str) -> float:
    """The bound every actor input is clipped to for a policy of this kind (0: none)."""
    return OBS_BOUND if kind in ENV_OBSERVATION_KINDS else 0.0


OBSERVATION_FIELDS = {
    "q": "[rad] joint angles (2,)",
    "dq": "[rad/s] joint rates (2,)",
    "force": "[N] normal contact force F",
    "tangential_velocity": "[m/s] tip velocity along the travel tangent",
    "normal_velocity": "[m/s] tip velocity along the push direction",
    "normal": "[-] unit push direction at the contact (2,)",
    "tangent": "[-] unit travel tangent (2,)",
}


class ForceObservation(NamedTuple):
    """What a force controller measures each step (see the module docstring)."""

    q: Array  #: [rad]
    dq: Array  #: [rad/s]
    force: Array  #: [N]
    tangential_velocity: Array  #: [m/s]
    normal_velocity: Array  #: [m/s]
    normal: Array  #: [-] (2,)
    tangent: Array  #: [-] (2,)

    @classmethod
    def from_reading(cls, q: Array, dq: Array, reading: ContactReading) -> ForceObservation:
        return cls(
            q,
            dq,
            reading.force,
            reading.tangential_velocity,
            reading.normal_velocity,
            reading.normal,
            reading.tangent,
        )

    @classmethod
    def of_task(cls, task, state) -> ForceObservation:
        """What the sensors read on a simulated force task (``armrl.tasks.force_tracking``'s
        params and state)."""
        from armrl.sim import plants

        contact = plants.observe(task.plant, state.plant).contact
        return cls.from_reading(state.plant.q, state.plant.dq, contact)

    def reading(self) -> ContactReading:
        return ContactReading(
            self.force,
            jnp.zeros_like(self.force),
            self.tangential_velocity,
            self.normal_velocity,
            self.normal,
            self.tangent,
        )


class PolicySpec(NamedTuple):
    """The static part of a policy (hashable: a change recompiles)."""

    kind: str
    period_steps: int  #: [-] physics steps per learner decision
    dt: float  #: [s] physics step
    desired_force: float  #: [N] Fd
    desired_speed: float  #: [cm/s] Vd
    q0: tuple[float, float]  #: [rad] start angles (the features are relative to them)
    action_scale: tuple[float, ...]  #: [N·m] or [N]: a_max per output
    force_rate_scale: float = 20.0  #: [N/s]
    force_rate_asinh: bool = False
    time_feature: float = 0.0  #: [s]
    tip_force_action: bool = False
    base: force_control.ForceControlParams | None = None
    l1: float = 0.4  #: [m]
    l2: float = 0.3  #: [m]
    force_profile: profile.Profile | None = None  #: [N] Fd over time (none: desired_force)
    speed_profile: profile.Profile | None = None  #: [cm/s] Vd over time (none: desired_speed)
    set_point_lookahead: float = 0.0  #: [s] > 0: the set-point features and their horizon
    contact_frame: bool = False  #: the inputs in the contact frame (``force_features``)
    #: the action schedules the base's force-loop gains (``force_control.scheduled``)
    gain_action: bool = False
    speed_integral: bool = False  #: the input ∫(Vd - V) dt (``force_features``)


def set_points(spec: PolicySpec, t: Array) -> tuple[Array, Array]:
    """(Fd [N], Vd [cm/s]) at ``t`` [s] since the start."""
    fd = spec.desired_force if spec.force_profile is None else None
    vd = spec.desired_speed if spec.speed_profile is None else None
    if fd is None:
        fd = profile.value(spec.force_profile, t)
    if vd is None:
        vd = profile.value(spec.speed_profile, t)
    return jnp.asarray(fd, float), jnp.asarray(vd, float)


class PolicyState(NamedTuple):
    k: Array  #: int32 physics steps since the start
    action: Array  #: the learner's output held over the block
    force_error_integral: Array  #: [N·s] ∫(Fd - F) dt since the start
    decision_force: Array  #: [N] F at the last decision (for dF/dt)
    base: force_control.ForceControlState
    #: [cm] ∫(Vd - V) dt since the start (None without ``speed_integral``)
    speed_error_integral: Array | None = None


def init_state(spec: PolicySpec) -> PolicyState:
    zero = jnp.zeros(())
    return PolicyState(
        jnp.zeros((), jnp.int32),
        jnp.zeros(len(spec.action_scale)),
        zero,
        zero,
        force_control.ForceControlState(zero, zero),
        zero if spec.speed_integral else None,
    )


def _td_features(
    spec: PolicySpec, state: PolicyState, obs: ForceObservation, integral, speed_integral=None
) -> Array:
    """``armrl.tasks.force_features.features`` from the measurements (the engine's numbers)."""
    options = ff.options_of(spec)
    rate = jnp.where(
        state.k > 0,
        (obs.force - state.decision_force) / (spec.period_steps * spec.dt),
        0.0,
    )
    t = state.k * spec.dt
    fd, vd = set_points(spec, t)
    fd_ahead, vd_ahead = fd, vd
    if ff.uses_set_points_ahead(options):
        fd_ahead, vd_ahead = set_points(spec, t + spec.set_point_lookahead)
    m = ff.Measurements(
        desired_force=fd,
        desired_speed=vd,
        force=obs.force,
        tangential_velocity=obs.tangential_velocity,
        q=obs.q,
        q0=jnp.asarray(spec.q0),
        dq=obs.dq,
        force_error_integral=integral,
        force_rate=rate,
        time=t,
        desired_force_ahead=fd_ahead,
        desired_speed_ahead=vd_ahead,
        normal_velocity=obs.normal_velocity,
        speed_error_integral=speed_integral,
    )
    return ff.features(jnp, m, options)


def _accumulated(spec: PolicySpec, state: PolicyState, previous: Array, error: Array) -> Array:
    """An integral of ``error`` up to this step: ``previous`` + dt ``error`` after the first."""
    return previous + jnp.where(state.k > 0, spec.dt * error, 0.0)


def _integral(spec: PolicySpec, state: PolicyState, obs: ForceObservation, fd: Array) -> Array:
    """∫(Fd - F) dt up to this step."""
    return _accumulated(spec, state, state.force_error_integral, fd - obs.force)


def _speed_integral(
    spec: PolicySpec, state: PolicyState, obs: ForceObservation, vd: Array
) -> Array | None:
    """∫(Vd - V) dt [cm] up to this step (None without ``speed_integral``)."""
    if state.speed_error_integral is None:
        return None
    error = vd - 100.0 * obs.tangential_velocity
    return _accumulated(spec, state, state.speed_error_integral, error)


def features(spec: PolicySpec, state: PolicyState, obs: ForceObservation) -> Array:
    """A td-force policy's learner inputs at this step, from the state before it (what
    ``step`` feeds the actor at a decision)."""
    fd, vd = set_points(spec, state.k * spec.dt)
    return _td_features(
        spec,
        state,
        obs,
        _integral(spec, state, obs, fd),
        _speed_integral(spec, state, obs, vd),
    )


def step(
    spec: PolicySpec, weights: MLPParams, state: PolicyState, obs: ForceObservation
) -> tuple[Array, PolicyState]:
    """One physics step of the deterministic controller: ``(torque [N·m], state)``."""
    if spec.kind == "srv-force":
        x = jnp.concatenate(
            [
                jnp.stack(
                    [
                        spec.desired_force - obs.force,
                        (spec.desired_speed - 100.0 * obs.tangential_velocity) / 5.0,
                    ]
                ),
                obs.q,
                obs.dq,
            ]
        )
        config = srv.SRVConfig(action_scale=spec.action_scale)
        torque = srv.actor_mean(config, weights, x)
        return torque, state._replace(k=state.k + 1, action=torque)
    fd, vd = set_points(spec, state.k * spec.dt)
    integral = _integral(spec, state, obs, fd)
    speed_integral = _speed_integral(spec, state, obs, vd)
    decide = state.k % spec.period_steps == 0
    config = td.TDConfig(action_scale=spec.action_scale)
    x = _td_features(spec, state, obs, integral, speed_integral)
    if spec.kind in ENV_OBSERVATION_KINDS:  # the Gymnasium env's observation
        x = jnp.clip(x, -OBS_BOUND, OBS_BOUND)
    mu = td.policy_mean(config, weights, x)
    action = jnp.where(decide, mu, state.action)
    jac = None
    if spec.tip_force_action or spec.base is not None:
        jac = jacobian(ArmParams(l1=spec.l1, l2=spec.l2), obs.q)
    if spec.tip_force_action:
        tip = action[:1] * obs.normal + action[1:2] * obs.tangent
        torque = jnp.einsum("ji,j->i", jac, tip)
    elif spec.gain_action:
        torque = jnp.zeros_like(action)
    else:
        torque = action
    base = state.base
    if spec.base is not None:
        controller = spec.base
        if spec.force_profile is not None or spec.speed_profile is not None:
            controller = controller._replace(desired_force=fd, desired_speed=vd / 100.0)
        controller = force_control.ramped(controller, state.k * spec.dt)
        if spec.gain_action:
            controller = force_control.scheduled(controller, action)
        extra, base = force_control.update(controller, state.base, obs.reading(), jac)
        torque = torque + extra
    return torque, PolicyState(
        state.k + 1,
        action,
        integral,
        jnp.where(decide, obs.force, state.decision_force),
        base,
        speed_integral,
    )


def safe_step(
    spec: PolicySpec,
    weights: MLPParams,
    limits: safety_layer.SafetyLimits,
    state: tuple[PolicyState, safety_layer.SafetyState],
    obs: ForceObservation,
) -> tuple[Array, tuple[PolicyState, safety_layer.SafetyState]]:
    """``step``, then the safety layer (``armrl.control.safety``) on its torque."""
    policy_state, layer_state = state
    torque, policy_state = step(spec, weights, policy_state, obs)
    torque, layer_state = safety_layer.step(
        limits, layer_state, torque, obs.q, obs.dq, obs.force, obs.normal_velocity,
        obs.normal, spec.l1, spec.l2, spec.dt,
    )  # fmt: skip
    return torque, (policy_state, layer_state)


@dataclass(frozen=True)
class ForcePolicy:
    """A loaded policy: ``act(obs) -> torque`` keeps its own state (``reset()`` starts again);
    ``init_state`` / ``step`` are the same as pure JAX functions (jit, vmap, scan). With
    ``safety`` (``armrl.control.safety.SafetyLimits``) they run the safety layer after the
    policy, and the state is (the policy's, the layer's)."""

    header: dict[str, Any]
    weights: MLPParams
    spec: PolicySpec
    critic: MLPParams | None = None  #: td-force: the critic, for learning on line
    success: float = 0.0  #: td-force: the success average that anneals the exploration
    _state: list = field(default_factory=list, repr=False, compare=False)
    safety: safety_layer.SafetyLimits | None = None  #: the safety layer's limits (none: off)

    @property
    def kind(self) -> str:
        return self.spec.kind

    @property
    def joints(self) -> int:
        """The arm's joint count: the header's for an arm from a file, the two-link arm's 2."""
        return int(self.header.get("arm", {}).get("joints", 2))

    def _planar(self) -> None:
        """A ``ConfigError`` for a policy of an arm from a file, whose rule per step is not this
        planar one (``armrl.policy.file_arm.step``), in place of wrong torques."""
        arm = self.header.get("arm", {})
        if "sha256" in arm:
            raise ConfigError(
                "policy",
                arm["model"],
                "trained on an arm file: step it with armrl.policy.file_arm "
                "(armrl.realtime.arm.load in a 1 kHz loop)",
            )

    def init_state(self):
        self._planar()
        if self.safety is not None:
            return init_state(self.spec), safety_layer.init()
        return init_state(self.spec)

    def step(self, state, obs: ForceObservation):
        self._planar()
        if self.safety is not None:
            return safe_step(self.spec, self.weights, self.safety, state, obs)
        return step(self.spec, self.weights, state, obs)

    def reset(self) -> None:
        self._state[:] = [self.init_state()]

    def act(self, obs: ForceObservation) -> np.ndarray:
        """The torque [N·m] for this step's observation (one jitted call)."""
        self._planar()
        if not self._state:
            self.reset()
        if self.safety is not None:
            run = _jitted_safe_step(self.spec, self.safety)
            torque, self._state[0] = run(self.weights, self._state[0], obs)
            return np.asarray(torque)
        torque, self._state[0] = _jitted_step(self.spec)(self.weights, self._state[0], obs)
        return np.asarray(torque)

    def with_safety(self, safety) -> ForcePolicy:
        """The same policy with the safety layer's limits (``SafetyLimits``, a table of its
        fields, or None: off), checked (``ConfigError`` naming a bad field)."""
        limits = safety_layer.limits_of(safety, self.joints)
        return ForcePolicy(self.header, self.weights, self.spec, self.critic, self.success,
                           safety=limits)  # fmt: skip

    def for_task(self, **task: Any) -> ForcePolicy:
        """The same weights judged on another task: ``desired_force`` [N], ``desired_speed``
        [cm/s] (each a number, a ``Profile`` or a profile config) and ``q0`` [rad] change the
        features (and the base controller's set points)."""
        pairs = (("desired_force", "force_profile"), ("desired_speed", "speed_profile"))
        for name, profile_name in pairs:
            if name in task:
                task[name], task[profile_name] = set_point(task[name])
        spec = self.spec._replace(**task)
        if spec.base is not None:
            spec = spec._replace(
                base=spec.base._replace(
                    desired_force=spec.desired_force, desired_speed=spec.desired_speed / 100.0
                )
            )
        return ForcePolicy(
            self.header, self.weights, spec, self.critic, self.success, safety=self.safety
        )


def set_point(value: Any) -> tuple[float, profile.Profile | None]:
    """(the value at t = 0, the profile or none) of a set point: a number, a ``Profile``, a
    profile config or its table (a policy header's)."""
    if isinstance(value, profile.Profile):
        return float(profile.start_value(value)), value
    if isinstance(value, (int, float)):
        return float(value), None
    from pydantic import TypeAdapter

    from armrl import config as cfg

    if isinstance(value, dict):
        value = TypeAdapter(cfg.ProfileConfig).validate_python(value)
    found = cfg.profile_of(value)
    return float(profile.start_value(found)), found


_JITTED: dict[PolicySpec, Any] = {}


def _jitted_step(spec: PolicySpec):
    if spec not in _JITTED:
        _JITTED[spec] = jax.jit(lambda w, s, o: step(spec, w, s, o))
    return _JITTED[spec]


_JITTED_SAFE: dict[tuple[PolicySpec, safety_layer.SafetyLimits], Any] = {}


def _jitted_safe_step(spec: PolicySpec, limits: safety_layer.SafetyLimits):
    if (spec, limits) not in _JITTED_SAFE:
        _JITTED_SAFE[spec, limits] = jax.jit(lambda w, s, o: safe_step(spec, w, limits, s, o))
    return _JITTED_SAFE[spec, limits]


def spec_from_header(header: dict[str, Any]) -> PolicySpec:
    kind = header["kind"]
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r}")
    feats = header.get("features", {})
    base = header.get("base")
    task = header["task"]
    arm = header.get("arm", {})
    fd, force_profile = set_point(task["desired_force"])
    vd, speed_profile = set_point(task["desired_speed"])
    return PolicySpec(
        kind=kind,
        period_steps=int(header["period_steps"]),
        dt=float(header["physics_dt_s"]),
        desired_force=fd,
        desired_speed=vd,
        force_profile=force_profile,
        speed_profile=speed_profile,
        set_point_lookahead=float(feats.get("set_point_lookahead", 0.0)),
        q0=tuple(math.radians(float(a)) for a in task["q0_deg"]),
        action_scale=tuple(float(a) for a in header["learner"]["action_scale"]),
        force_rate_scale=float(feats.get("force_rate_scale", 20.0)),
        force_rate_asinh=bool(feats.get("force_rate_asinh", False)),
        time_feature=float(feats.get("time_feature", 0.0)),
        tip_force_action=bool(feats.get("tip_force_action", False)),
        contact_frame=bool(feats.get("contact_frame", False)),
        gain_action=bool(feats.get("gain_action", False)),
        speed_integral=bool(feats.get("speed_integral", False)),
        # an arm file's base is the task-space controller, run by the training engine's
        # blocks there (``armrl.train.evaluate.file_arm_rows``), not by this planar step
        base=None if base is None or "sha256" in arm else force_control.ForceControlParams(**base),
        l1=float(arm.get("l1", 0.4)),
        l2=float(arm.get("l2", 0.3)),
    )


def from_arrays(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> ForcePolicy:
    """A force policy from its file's header and named arrays: the actor ``layer<i>/w``,
    ``layer<i>/b``, and for td-force runs the critic ``critic/layer<i>/...`` and ``success``."""
    dtype = jnp.result_type(float)

    def mlp(prefix: str):
        return networks.from_named_arrays(arrays, prefix, lambda a: jnp.asarray(a, dtype))

    critic = mlp("critic/") or None
    success = float(np.ravel(arrays["success"])[0]) if "success" in arrays else 0.0
    return ForcePolicy(header, mlp(""), spec_from_header(header), critic, success)


named_arrays = networks.named_arrays
