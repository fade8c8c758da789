"""Any saved policy (``armrl.policy``) of the paper's arm in a real control loop: one numba call
per step (a policy trained on an arm from a file: ``armrl.realtime.arm``).

``RealtimePolicy(policy).act(obs)`` returns the torque [N·m] for this step's measurements, the
same numbers as the policy's JAX ``step`` (tested), without a JAX call: a jitted JAX call from
Python costs 11-23 us before any work (docs/realtime.md), a numba call about a microsecond.

The observation is a float64 array of 11 numbers, the fields of ``ForceObservation`` in order:
q1, q2 [rad], dq1, dq2 [rad/s], F [N], V [m/s], v_n [m/s], n_x, n_y, t_x, t_y [-]
(``pack_observation`` builds it from a ``ForceObservation``).

The loop's state (step count, the held learner action, ∫eF, the force at the last decision,
the base controller's integrals, ∫eV) is a float64 array of 8 numbers that ``reset()`` zeroes.

``RealtimePolicy(policy, safety=SafetyLimits(...))`` puts the safety layer of
``armrl.control.safety`` (normal-force, torque and torque-rate limits, the retreat) between the
policy and the motors, in the same numba call; without it the torques are the policy's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from armrl.control import force as force_control
from armrl.control import safety as safety_layer
from armrl.errors import ConfigError
from armrl.policy import Policy
from armrl.policy import force as force_policy
from armrl.realtime.safety import apply_safety
from armrl.tasks import force_features as ff
from armrl.tasks import profile

#: The other files (in ``armrl``) whose numba functions and constants this file's cached kernels
#: compile in, and the sha256 of their sources (``armrl.realtime.kernel_sources``). numba's cache
#: sees only this file's own changes: a change there changes the digest here, and so this file
#: (tests/realtime/test_kernel_cache.py).
KERNEL_SOURCES = ("control/force.py", "control/safety.py", "realtime/safety.py")
KERNEL_DIGEST = "de10f294a3928d63bbc2a8565f258e513b725b6585aa8f373279eb0297169e7b"

#: Hidden and output activations, as codes for the kernel.
TD, SRV = 0, 1
N_OBS = 11


def pack_observation(obs) -> np.ndarray:
    """A ``ForceObservation`` as the kernel's float64 observation vector."""
    return np.concatenate(
        [
            np.asarray(obs.q, np.float64).ravel(),
            np.asarray(obs.dq, np.float64).ravel(),
            np.asarray([obs.force, obs.tangential_velocity, obs.normal_velocity], np.float64),
            np.asarray(obs.normal, np.float64).ravel(),
            np.asarray(obs.tangent, np.float64).ravel(),
        ]
    )


def flat_layers(layers) -> tuple[np.ndarray, np.ndarray]:
    """An MLP's layers (``armrl.learn.networks``) as the kernels take them: W then b of each
    layer, row-major, in one float64 vector, and the layer sizes (inputs, then each output)."""
    flat = [np.asarray(a, np.float64).ravel() for layer in layers for a in layer]
    sizes = [int(layers[0][0].shape[0])] + [int(w.shape[1]) for w, _ in layers]
    return np.concatenate(flat), np.asarray(sizes, np.int64)


@njit(cache=True, fastmath=False)
def _mlp(weights, sizes, kind, scale, x, acts, out):
    """The actor's mean: TD mu = a_max tanh(W2 tanh(W1 x + b1) + b2); SRV eqs. 1, 9-11."""
    n_layers = sizes.shape[0] - 1
    offset = 0
    for i in range(sizes[0]):
        acts[i] = x[i]
    src = 0
    width = acts.shape[0] // 2
    for layer in range(n_layers):
        n_in, n_out = sizes[layer], sizes[layer + 1]
        dst = width - src
        bias = offset + n_in * n_out
        for j in range(n_out):
            z = weights[bias + j]
            for i in range(n_in):
                z += acts[src + i] * weights[offset + i * n_out + j]
            if layer < n_layers - 1:
                if kind == TD:
                    z = math.tanh(z)
                else:
                    z = 1.0 / (1.0 + math.exp(-2.0 * z))
            acts[dst + j] = z
        offset = bias + n_out
        src = dst
    for j in range(sizes[n_layers]):
        z = acts[src + j]
        if kind == TD:
            out[j] = scale[j] * math.tanh(z)
        else:
            out[j] = (1.0 - 2.0 / (1.0 + math.exp(-z))) * scale[j]


#: The fixed part of the kernel's ``params``, by name (``pack`` fills it from the policy's
#: spec); the set-point profiles follow it (``_profile``).
PARAM_FIELDS: tuple[str, ...] = (
    "period_steps",  # [-] physics steps per learner decision
    "dt",  # [s] physics step
    "desired_force",  # [N] Fd
    "desired_speed",  # [cm/s] Vd
    "q0_1",  # [rad] start angles (the features are relative to them)
    "q0_2",
    "force_rate_scale",  # [N/s]
    "force_rate_asinh",  # 0/1
    "time_feature",  # [s] (0: no time feature)
    "tip_force_action",  # 0/1
    "has_base",  # 0/1
    *(f"base_{name}" for name in force_control.ForceControlParams._fields),
    "l1",  # [m]
    "l2",  # [m]
    "profiled",  # 0/1: the set points are the packed profiles
    "set_point_lookahead",  # [s] (0: no set-point features)
    "input_bound",  # [-] > 0: every actor input clipped to ±this (ppo-force, sac-force); 0: none
    "contact_frame",  # 0/1: the inputs in the contact frame (v . n in place of the joints)
    "gain_action",  # 0/1: the action schedules the base's kp_force and kd_normal
    "speed_integral",  # 0/1: the input ∫(Vd - V) dt
)
N_PARAMS = len(PARAM_FIELDS)
_AT = {name: i for i, name in enumerate(PARAM_FIELDS)}
# The offsets the kernels read (numba takes module globals as compile-time constants).
P_PERIOD = _AT["period_steps"]
P_DT = _AT["dt"]
P_FD = _AT["desired_force"]
P_VD = _AT["desired_speed"]
P_Q0_1 = _AT["q0_1"]
P_Q0_2 = _AT["q0_2"]
P_RATE_SCALE = _AT["force_rate_scale"]
P_RATE_ASINH = _AT["force_rate_asinh"]
P_TIME_FEATURE = _AT["time_feature"]
P_TIP_FORCE = _AT["tip_force_action"]
P_HAS_BASE = _AT["has_base"]
P_BASE_FD = _AT["base_desired_force"]
P_BASE_VD = _AT["base_desired_speed"]
P_BASE_KP_F = _AT["base_kp_force"]
P_BASE_KI_F = _AT["base_ki_force"]
P_BASE_KD_N = _AT["base_kd_normal"]
P_BASE_KP_V = _AT["base_kp_speed"]
P_BASE_KI_V = _AT["base_ki_speed"]
P_BASE_DT = _AT["base_dt"]
P_BASE_RAMP = _AT["base_speed_ramp"]
P_L1 = _AT["l1"]
P_L2 = _AT["l2"]
P_PROFILED = _AT["profiled"]
P_LOOKAHEAD = _AT["set_point_lookahead"]
P_INPUT_BOUND = _AT["input_bound"]
P_CONTACT_FRAME = _AT["contact_frame"]
P_GAIN_ACTION = _AT["gain_action"]
P_SPEED_INTEGRAL = _AT["speed_integral"]

#: The kernel's ``state``, by name (``reset()`` zeroes it).
STATE_FIELDS: tuple[str, ...] = (
    "k",  # [-] physics steps since the start
    "action_1",  # the learner's output held over the block
    "action_2",
    "force_error_integral",  # [N·s]
    "decision_force",  # [N] F at the last decision (for dF/dt)
    "base_force_error_integral",  # [N·s]
    "base_speed_error_integral",  # [m]
    "speed_error_integral",  # [cm] ∫(Vd - V) dt (a learner input with ``speed_integral``)
)


@njit(cache=True, fastmath=False)
def _profile(params, at, t):
    """``armrl.tasks.profile.value`` of the profile packed at ``params[at:]`` (n, times[n],
    values[n], linear, amplitude, frequency, phase) at ``t`` [s]; returns (value, next index)."""
    n = int(params[at])
    times, values = at + 1, at + 1 + n
    tail = at + 1 + 2 * n
    # the last breakpoint at or before t (the first before it): bisection, so a long csv
    # profile costs log2(n) steps per call, the same index as a scan of the increasing times
    i, hi = 0, n - 1
    while i < hi:
        mid = (i + hi + 1) // 2
        if params[times + mid] <= t:
            i = mid
        else:
            hi = mid - 1
    value = params[values + i]
    if params[tail] > 0 and n > 1:  # linear between breakpoints, held past the ends
        if t <= params[times]:
            value = params[values]
        elif t >= params[times + n - 1]:
            value = params[values + n - 1]
        else:
            t0, t1 = params[times + i], params[times + i + 1]
            v0, v1 = params[values + i], params[values + i + 1]
            value = v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    amplitude = params[tail + 1]
    if amplitude != 0.0:
        value += amplitude * math.sin(2.0 * math.pi * params[tail + 2] * t + params[tail + 3])
    return value, tail + 4


@njit(cache=True, fastmath=False)
def _set_points(params, t):
    """(Fd [N], Vd [cm/s]) at ``t`` [s]: the constants, or the packed profiles."""
    if params[P_PROFILED] <= 0:
        return params[P_FD], params[P_VD]
    fd, at = _profile(params, N_PARAMS, t)
    vd, _ = _profile(params, at, t)
    return fd, vd


@njit(cache=True, fastmath=False)
def later_inputs(
    feats, n, integral, rate, rate_scale, rate_asinh, t, time_feature, lookahead, fd, fd_ahead,
    vd, vd_ahead, speed_on, speed_integral,
):  # fmt: skip
    """The inputs of ``armrl.tasks.force_features`` after the first ``n`` (eF, eV and the joints'
    or v . n), written from ``feats[n]`` on: ∫eF, with ``speed_on`` > 0 ∫eV
    (``speed_integral`` [cm]), dF/dt (``rate`` [N/s] scaled by ``rate_scale``, asinh with
    ``rate_asinh``), the time at ``t`` [s] with ``time_feature`` > 0, and with ``lookahead``
    > 0 the set points and their change ahead; returns the count."""
    rate = rate / rate_scale
    if rate_asinh > 0:
        rate = math.asinh(rate)
    feats[n] = min(max(integral / 0.5, -5.0), 5.0)
    n += 1
    if speed_on > 0:
        feats[n] = min(max(speed_integral / 2.0, -5.0), 5.0)
        n += 1
    feats[n] = min(max(rate, -5.0), 5.0)
    n += 1
    if time_feature > 0:
        feats[n] = math.exp(-t / time_feature)
        n += 1
    if lookahead > 0:
        feats[n] = fd - 1.0
        feats[n + 1] = fd_ahead - fd
        feats[n + 2] = (vd - 5.0) / 5.0
        feats[n + 3] = (vd_ahead - vd) / 5.0
        n += 4
    return n


@njit(cache=True, fastmath=False)
def step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts):
    """One physics step of the deterministic controller (``armrl.policy.step``).

    params: ``PARAM_FIELDS`` (read at the ``P_*`` offsets), then with profiles the Fd and Vd
    profiles (``_profile``). state: ``STATE_FIELDS``. feats: the inputs of
    ``armrl.tasks.force_features`` in its order (checked against it by name in
    tests/realtime/test_realtime_policy.py).
    """
    k = state[0]
    fd, vd = _set_points(params, k * params[P_DT])
    force, vt = obs[4], obs[5]
    if kind == SRV:
        feats[0] = fd - force
        feats[1] = (vd - 100.0 * vt) / 5.0
        for i in range(4):
            feats[2 + i] = obs[i]
        _mlp(weights, sizes, kind, scale, feats, acts, torque)
        state[0] = k + 1.0
        return
    period, dt = params[P_PERIOD], params[P_DT]
    integral, speed_integral = state[3], state[7]
    if k > 0:
        integral += dt * (fd - force)
        speed_integral += dt * (vd - 100.0 * vt)
    decide = (k % period) == 0
    if decide:
        rate = 0.0
        if k > 0:
            rate = (force - state[4]) / (period * dt)
        feats[0] = fd - force
        feats[1] = (vd - 100.0 * vt) / 5.0
        n = 2
        if params[P_CONTACT_FRAME] > 0:
            feats[2] = 100.0 * obs[6]
            n = 3
        else:
            feats[2] = (obs[0] - params[P_Q0_1]) / 0.5
            feats[3] = (obs[1] - params[P_Q0_2]) / 0.5
            feats[4] = obs[2] / 0.3
            feats[5] = obs[3] / 0.3
            n = 6
        fd_ahead, vd_ahead = fd, vd
        if params[P_LOOKAHEAD] > 0:
            fd_ahead, vd_ahead = _set_points(params, k * dt + params[P_LOOKAHEAD])
        later_inputs(
            feats, n, integral, rate, params[P_RATE_SCALE], params[P_RATE_ASINH], k * dt,
            params[P_TIME_FEATURE], params[P_LOOKAHEAD], fd, fd_ahead, vd, vd_ahead,
            params[P_SPEED_INTEGRAL], speed_integral,
        )  # fmt: skip
        bound = params[P_INPUT_BOUND]
        if bound > 0:  # the Gymnasium env's observation clip (armrl.envs.base.OBS_BOUND)
            for i in range(sizes[0]):
                feats[i] = min(max(feats[i], -bound), bound)
        _mlp(weights, sizes, kind, scale, feats, acts, state[1:3])
        state[4] = force
    state[3], state[7] = integral, speed_integral
    a0, a1 = state[1], state[2]
    torque[0], torque[1] = a0, a1
    # joint torques alone: no Jacobian needed
    if params[P_TIP_FORCE] <= 0 and params[P_HAS_BASE] <= 0:
        state[0] = k + 1.0
        return
    q1, q2 = obs[0], obs[1]
    l1, l2 = params[P_L1], params[P_L2]
    # J = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]] (eq. 16's Jacobian)
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    if params[P_TIP_FORCE] > 0:
        fx = a0 * obs[7] + a1 * obs[9]
        fy = a0 * obs[8] + a1 * obs[10]
        torque[0] = j00 * fx + j10 * fy
        torque[1] = j01 * fx + j11 * fy
    kp_f, kd_n = params[P_BASE_KP_F], params[P_BASE_KD_N]
    if params[P_GAIN_ACTION] > 0:  # armrl.control.force.scheduled
        torque[0], torque[1] = 0.0, 0.0
        kp_f, kd_n = kp_f * math.exp(a0), kd_n * math.exp(a1)
    if params[P_HAS_BASE] > 0:
        base_fd, base_vd = params[P_BASE_FD], params[P_BASE_VD]
        if params[P_PROFILED] > 0:  # the base follows the profiles too
            base_fd, base_vd = fd, vd / 100.0
        ramp = params[P_BASE_RAMP]
        if ramp > 0:  # armrl.control.force.ramped
            base_vd *= min(1.0, k * params[P_DT] / ramp)
        e_force = base_fd - force
        e_speed = base_vd - vt
        bdt = params[P_BASE_DT]
        state[5] += bdt * e_force
        state[6] += bdt * e_speed
        f_n = base_fd + kp_f * e_force + params[P_BASE_KI_F] * state[5] - kd_n * obs[6]
        f_t = params[P_BASE_KP_V] * e_speed + params[P_BASE_KI_V] * state[6]
        fx = f_n * obs[7] + f_t * obs[9]
        fy = f_n * obs[8] + f_t * obs[10]
        torque[0] += j00 * fx + j10 * fy
        torque[1] += j01 * fx + j11 * fy
    state[0] = k + 1.0


@njit(cache=True, fastmath=False)
def finite(obs):
    """Whether every number of ``obs`` is finite (``np.isfinite(obs).all()`` in the kernel)."""
    for i in range(obs.shape[0]):
        if not math.isfinite(obs[i]):
            return False
    return True


@njit(cache=True, fastmath=False)
def act_step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts):
    """``step`` if every measurement is finite (returns True); otherwise touches nothing and
    returns False. One call per 1 ms step: the finiteness check costs nanoseconds here and a
    microsecond or two as a NumPy reduction from Python."""
    if not finite(obs):
        return False
    step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts)
    return True


@njit(cache=True, fastmath=False)
def safe_act_step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts,
                  limits, safety):  # fmt: skip
    """``act_step``, then the safety layer on its torque (``armrl.realtime.safety``)."""
    if not act_step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts):
        return False
    apply_safety(limits, safety, obs, torque, params[P_DT], params[P_L1], params[P_L2])
    return True


def pack(policy: Policy) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
    """The policy as the kernel's arguments: weights, layer sizes, kind, scale, params."""
    spec = policy.spec
    profiled = spec.force_profile is not None or spec.speed_profile is not None
    if spec.kind == "srv-force" and (profiled or spec.set_point_lookahead):
        raise ConfigError("policy", spec.kind, "the paper's SRV policy takes constant set points")
    flat, sizes = flat_layers(policy.weights)
    base = spec.base
    values = {
        "period_steps": spec.period_steps,
        "dt": spec.dt,
        "desired_force": spec.desired_force,
        "desired_speed": spec.desired_speed,
        "q0_1": spec.q0[0],
        "q0_2": spec.q0[1],
        "force_rate_scale": spec.force_rate_scale,
        "force_rate_asinh": float(spec.force_rate_asinh),
        "time_feature": spec.time_feature,
        "tip_force_action": float(spec.tip_force_action),
        "contact_frame": float(spec.contact_frame),
        "gain_action": float(spec.gain_action),
        "speed_integral": float(spec.speed_integral),
        "has_base": float(base is not None),
        **{
            f"base_{name}": 0.0 if base is None else float(getattr(base, name))
            for name in force_control.ForceControlParams._fields
        },
        "l1": spec.l1,
        "l2": spec.l2,
        "profiled": float(profiled),
        "set_point_lookahead": spec.set_point_lookahead,
        "input_bound": force_policy.input_bound(spec.kind),
    }
    params = [values[name] for name in PARAM_FIELDS]
    if profiled:
        for constant, prof in (
            (spec.desired_force, spec.force_profile),
            (spec.desired_speed, spec.speed_profile),
        ):
            prof = profile.constant(constant) if prof is None else prof
            times = [float(x) for x in np.ravel(prof.times)]
            params += [len(times), *times, *(float(x) for x in np.ravel(prof.values))]
            params += [float(prof.linear), float(prof.amplitude), float(prof.frequency)]
            params += [float(prof.phase)]
    kind = SRV if spec.kind == "srv-force" else TD
    return (
        flat,
        sizes,
        kind,
        np.asarray(spec.action_scale, np.float64),
        np.asarray(params, np.float64),
    )


class RealtimePolicy:
    """A loaded policy for a 1 kHz loop: ``act(obs) -> torque`` [N·m], ``reset()`` at the
    start of each run. Non-finite measurements give zero torque and set ``failed``.
    ``safety``: ``armrl.control.safety.SafetyLimits`` or a table of its fields (none: the
    policy's own, ``armrl.policy.load(PATH, safety=...)``, or no layer)."""

    def __init__(self, policy: Policy, safety=None):
        arm = policy.header.get("arm", {})
        if "sha256" in arm:  # the task-space controller on n joints: another kernel
            raise ConfigError(
                "policy", arm["model"], "trained on an arm file: use armrl.realtime.arm.load"
            )
        self.policy = policy
        self.safety = safety_layer.limits_of(policy.safety if safety is None else safety)
        self._limits = None if self.safety is None else safety_layer.pack(self.safety)
        self._safety_state = np.zeros(len(safety_layer.STATE_FIELDS))
        self._weights, self._sizes, self._kind, self._scale, self._params = pack(policy)
        self._state = np.zeros(len(STATE_FIELDS))
        self._torque = np.zeros(2)
        self._feats = np.zeros(max(int(self._sizes[0]), ff.MAX_FEATURES))
        self._acts = np.zeros(2 * int(self._sizes.max()))
        self.failed = False

    @classmethod
    def load(cls, path, safety=None) -> RealtimePolicy:
        from armrl import policy as pol

        return cls(pol.load(path), safety)

    def reset(self) -> None:
        self._state[:] = 0.0
        self._safety_state[:] = 0.0
        self.failed = False

    def warmup(self) -> None:
        """Compile the kernel (numba caches it on disk) and leave the state as it was."""
        saved, saved_safety = self._state.copy(), self._safety_state.copy()
        self.act(np.zeros(N_OBS))
        self._state[:], self._safety_state[:] = saved, saved_safety
        self.failed = False

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The torque [N·m] for this step's observation (float64 vector, see module doc)."""
        if self._limits is not None:
            return self._safe_act(obs)
        if self.failed or not act_step(
            self._weights,
            self._sizes,
            self._kind,
            self._scale,
            self._params,
            self._state,
            obs,
            self._torque,
            self._feats,
            self._acts,
        ):
            self.failed = True
            self._torque[:] = 0.0
        return self._torque

    def _safe_act(self, obs: np.ndarray) -> np.ndarray:
        if self.failed or not safe_act_step(
            self._weights,
            self._sizes,
            self._kind,
            self._scale,
            self._params,
            self._state,
            obs,
            self._torque,
            self._feats,
            self._acts,
            self._limits,
            self._safety_state,
        ):
            self.failed = True
            self._torque[:] = 0.0
        return self._torque
