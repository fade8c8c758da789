"""A force policy trained on an arm from a file (a UR5e, a Panda, a three-joint arm: the
``[task.arm] model`` of its run) in a 1 kHz loop: one numba call per 1 ms step.

    from armrl.realtime import arm

    controller = arm.load("runs/ur5e/policies/k5000/seed0.policy")  # any force policy file
    controller.warmup()
    obs = controller.observation(q, dq, force, tip, tool_axis, jacobian, rotational_jacobian, bias)
    torque = controller.act(obs)        # [N·m] (n,)

``load`` takes any saved force policy (a path or a loaded ``armrl.policy``) and gives the
controller for its arm: ``RealtimeArmPolicy`` for an arm from a file, the paper arm's
``armrl.realtime.policy.RealtimePolicy`` otherwise.

The policy's rule is ``armrl.policy.file_arm.step`` (its JAX step): each control block the TD
actor reads its inputs in the contact frame and returns a tip force (a_n, a_t) [N], and each
step tau = J^T f + J_w^T m + c + g + (I - J_a^T J_a^+T) tau_p (``armrl.control.task_space``)
plus J^T (a_n n + a_t t). The kernel (``armrl.realtime.arm_kernel``) gives the same torques and
loop state (tests/realtime/test_realtime_arm.py, float64, at states along a trial).

Design: the robot supplies its model's quantities. Each step the observation carries, besides
q, dq and the force sensor's F, what a robot's model interface gives at the current state: the
tip position p, the tool axis a, the Jacobians J (3 x n) and J_w (3 x n) and the bias torques
c + g (``arm_kernel``'s docstring has the layout). libfranka's ``franka::Model`` reads exactly
these out at 1 kHz (``zeroJacobian``, ``coriolis``, ``gravity``, ``pose``), from the maker's
identified parameters; on a UR5e a controller computes them with the kinematics and dynamics
library it already runs (Pinocchio, KDL). The kernel does what is the policy's own: the surface
frames (n, t, b and the path error, from p and the trained surface), the learner's inputs and
MLP, the force/motion law, the orientation and null-space terms (a damped least-squares solve
by Cholesky) and the safety layer. Two reasons over a kernel that also runs forward
kinematics and RNEA: gravity and Coriolis compensation on a real arm should come from the
robot's own (identified) model, not from a file's nominal numbers, and the recursions stay
written once (``armrl.sim.arms``), where they are tested against MuJoCo and Pinocchio; and over
an ahead-of-time XLA executable: a jitted call costs 11-23 us from Python before any work
(docs/realtime.md), a numba call about a microsecond. In simulation ``model_terms(q, dq)``
gives the quantities from ``armrl.sim.arms`` (one jitted JAX call).

Safety (``safety=``: ``armrl.control.safety.SafetyLimits`` or a table of its fields, a
per-joint field one number or n): the layer of ``armrl.control.safety`` carried to the contact
frame. Contact memory and retreat rule as there; the push the policy commands along n is
p = f_n + a_n (the force law's normal part and the learner's), capped at p_max = F_max +
k_f (F_max - F) - c_n v_n with the excess taken out along n: tau -= max(p - p_max, 0) J^T n;
the retreat is tau = c + g - J^T D v (the arm holds itself against gravity while the tip is
brought to rest; the paper's arm moves in a horizontal plane and has no gravity to hold);
then the torque-rate and torque clips per joint, as there.

A wrong observation length, or an arm file that is not the one the policy was trained on
(``arm=PATH``: its joint count and sha256), is a one-line ``ConfigError`` naming the field.
Non-finite measurements give zero torque and set ``failed`` until ``reset()``.
"""

from __future__ import annotations

import numpy as np

from armrl.control import safety as safety_layer
from armrl.errors import ConfigError
from armrl.policy import file_arm
from armrl.realtime import arm_kernel as kernel
from armrl.realtime.policy import RealtimePolicy, flat_layers


def pack_params(spec: file_arm.ArmPolicySpec, model: file_arm.ArmPolicyModel) -> np.ndarray:
    """The kernel's ``params`` (``arm_kernel.PARAM_FIELDS``, then the posture)."""
    from armrl.control import task_space as ts

    base = spec.base
    n = int(model.arm.dof)
    values = {
        "joints": n,
        "period_steps": spec.period_steps,
        "dt": spec.dt,
        "desired_force": spec.desired_force,
        "desired_speed": spec.desired_speed,
        "force_rate_scale": spec.options.force_rate_scale,
        "force_rate_asinh": float(spec.options.force_rate_asinh),
        "time_feature": spec.options.time_feature,
        "set_point_lookahead": spec.options.set_point_lookahead,
        "orientation": float(n >= ts.ORIENTATION_JOINTS),
        "base_desired_force": base.desired_force,
        "base_desired_speed": base.desired_speed,
        "base_dt": base.dt,
        "force_loops": float(not isinstance(base, ts.ServoParams)),
        **{name: getattr(base, name) for name in kernel.PARAM_FIELDS[12:24]},
    }
    head = [float(values[name]) for name in kernel.PARAM_FIELDS]
    return np.asarray(head + [float(x) for x in np.ravel(model.posture)], np.float64)


def _limits(safety, joints: int) -> safety_layer.SafetyLimits | None:
    """Checked limits for ``joints`` joints; a policy's own limits (two per-joint numbers)
    count where both are the same."""
    if isinstance(safety, safety_layer.SafetyLimits):
        table = safety._asdict()
        for name in ("torque_limit", "torque_rate_limit"):
            pair = tuple(table[name])
            if len(pair) != joints and len(set(pair)) == 1:
                table[name] = pair[0]
        safety = table
    return safety_layer.limits_of(safety, joints)


def pack_limits(limits: safety_layer.SafetyLimits) -> np.ndarray:
    head = [float(getattr(limits, name)) for name in kernel.SAFETY_FIELDS]
    return np.asarray(head + list(limits.torque_limit) + list(limits.torque_rate_limit))


class RealtimeArmPolicy:
    """A force policy on an arm from a file for a 1 kHz loop: ``act(obs) -> torque`` [N·m]
    (n,), ``reset()`` at the start of each run (the module docstring). ``arm``: the arm file
    the loop runs (none: the one named in the policy's header); ``safety``: the safety layer's
    limits (none: the policy's own, or no layer)."""

    def __init__(self, policy, safety=None, arm: str | None = None):
        self.policy = policy
        self.spec, self.model = file_arm.from_header(policy.header, arm)
        self.joints = n = int(self.model.arm.dof)
        self.observation_size = kernel.observation_size(n)
        self.safety = _limits(policy.safety if safety is None else safety, n)
        self._limits = np.zeros(0) if self.safety is None else pack_limits(self.safety)
        self._layer = np.zeros(len(kernel.SAFETY_STATE_FIELDS) + n)
        self._weights, self._sizes = flat_layers(policy.weights)
        self._scale = np.asarray(self.spec.action_scale, np.float64)
        self._params = pack_params(self.spec, self.model)
        self._surface = kernel.pack_surface(self.model.surface)
        self._state = np.zeros(len(kernel.STATE_FIELDS))
        self._torque = np.zeros(n)
        self._feats = np.zeros(int(self._sizes[0]))
        self._acts = np.zeros(2 * int(self._sizes.max()))
        self._vec = np.zeros((6, 3))
        self._task = np.zeros((6, n))
        self._gram = np.zeros((8, max(6, n)))
        self._obs = np.zeros(self.observation_size)
        self._terms = None
        self.failed = False

    @classmethod
    def load(cls, path, safety=None, arm: str | None = None) -> RealtimeArmPolicy:
        from armrl import policy as pol

        return cls(pol.load(path), safety, arm)

    @property
    def state(self) -> np.ndarray:
        """A copy of the loop state (``arm_kernel.STATE_FIELDS``)."""
        return self._state.copy()

    @state.setter
    def state(self, values) -> None:
        """Set the loop state (``arm_kernel.STATE_FIELDS``), e.g. to resume a run."""
        self._state[:] = np.asarray(values, np.float64)

    @property
    def features(self) -> np.ndarray:
        """A copy of the learner's inputs at the last decision."""
        return self._feats.copy()

    def reset(self) -> None:
        self._state[:] = 0.0
        self._layer[:] = 0.0
        self.failed = False

    def warmup(self) -> None:
        """Compile the kernel (numba caches it on disk) and leave the state as it was."""
        saved, saved_layer = self._state.copy(), self._layer.copy()
        self.act(np.zeros(self.observation_size))
        self._state[:], self._layer[:] = saved, saved_layer
        self.failed = False

    def observation(self, q, dq, force, tip, tool_axis, jacobian, rotational_jacobian, bias):
        """The measurements packed in the kernel's order (into one buffer that the next call
        overwrites): q, dq [rad, rad/s] (n,), F [N], p [m] (3,), a [-] (3,), J [m] (3, n),
        J_w [-] (3, n), c + g [N·m] (n,)."""
        at = 0
        parts = (q, dq, (force,), tip, tool_axis, jacobian, rotational_jacobian, bias)
        for (name, size), value in zip(kernel.observation_fields(self.joints), parts, strict=True):
            flat = np.ravel(np.asarray(value, np.float64))
            if flat.size != size:
                raise ConfigError(f"observation.{name}", flat.size, f"must be {size} numbers")
            self._obs[at : at + size] = flat
            at += size
        return self._obs

    def model_terms(self, q, dq) -> file_arm.ModelTerms:
        """p, a, J, J_w and c + g from the arm's model in ``armrl.sim.arms`` (one jitted JAX
        call; in simulation, in place of the robot's model)."""
        if self._terms is None:
            import jax

            self._terms = jax.jit(lambda q, dq: file_arm.model_terms(self.model.arm, q, dq))
        return self._terms(q, dq)

    def observe(self, q, dq, force) -> np.ndarray:
        """``observation`` with the model's quantities from ``model_terms``."""
        t = self.model_terms(np.asarray(q, np.float64), np.asarray(dq, np.float64))
        return self.observation(q, dq, force, *(np.asarray(x) for x in t))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The torques [N·m] (n,) for this step's observation (module docstring)."""
        if obs.shape[0] != self.observation_size:
            raise ConfigError(
                "observation", obs.shape[0],
                f"must be {self.observation_size} numbers for {self.joints} joints "
                "(q, dq, F, p, a, J, J_w, c + g)",
            )  # fmt: skip
        if self.failed or not kernel.act_step(
            self._weights, self._sizes, self._scale, self._params, self._surface, self._state,
            obs, self._torque, self._feats, self._acts, self._vec, self._task, self._gram,
            self._limits, self._layer,
        ):  # fmt: skip
            self.failed = True
            self._torque[:] = 0.0
        return self._torque


def load(source, safety=None, arm: str | None = None):
    """The real-time controller of any saved force policy (a path or a loaded policy):
    ``RealtimeArmPolicy`` where it was trained on an arm from a file, ``RealtimePolicy`` on the
    paper's arm (where ``arm`` names a file: ``ConfigError``)."""
    from armrl import policy as pol

    policy = pol.load(source) if not hasattr(source, "header") else source
    if file_arm.is_file_arm(policy.header):
        return RealtimeArmPolicy(policy, safety, arm)
    if arm is not None:
        raise ConfigError("task.arm.model", arm, "this policy was trained on the paper's arm")
    return RealtimePolicy(policy, safety)


__all__ = ["RealtimeArmPolicy", "load"]
