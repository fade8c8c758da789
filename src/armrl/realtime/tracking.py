"""Any saved tracking policy (``armrl.policy.tracking``: a PID / PD with its learned
compensator, Sec. 5) in a real control loop: one numba call per step, the same numbers as the
policy's JAX rollout (tested, tests/realtime/test_realtime_policy.py). The force policies'
kernel, and the MLP forward pass both use, are in ``armrl.realtime.policy``."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from armrl.learn import networks
from armrl.realtime.policy import KERNEL_SOURCES as POLICY_SOURCES
from armrl.realtime.policy import SRV, _mlp, finite, flat_layers

#: The files this file's cached kernels compile in (``armrl.realtime.policy``'s
#: ``KERNEL_SOURCES``: why) and their digest.
KERNEL_SOURCES = (*POLICY_SOURCES, "realtime/policy.py")
KERNEL_DIGEST = "590e5972e0b7327d814c44e4731c658bc93e0e0cebfda8a450e80b3b8da674e1"

#: Compensator codes of the tracking kernel.
_COMPENSATOR_CODES = {
    "ilc": 0,
    "fel": 1,
    "fel_ilc": 2,
    "fel_model": 3,
    "fel_model_ilc": 4,
    "adaptive_ff": 3,  # frozen: the regressor feed-forward with the identified estimate
    "td": 5,
    "srv": 6,
}


@njit(cache=True, fastmath=False)
def _dense(weights, offset, n_in, n_out, x, out, hidden):
    """out = x W + b (tanh where ``hidden``); returns the offset after the layer."""
    bias = offset + n_in * n_out
    for j in range(n_out):
        z = weights[bias + j]
        for i in range(n_in):
            z += x[i] * weights[offset + i * n_out + j]
        out[j] = math.tanh(z) if hidden else z
    return bias + n_out


@njit(cache=True, fastmath=False)
def tracking_step(
    code, is_pid, with_state, steps, period, dt, theta_d, u_ff, gains, z_table, y_table,
    w_model, net, net_sizes, skip, actor, actor_sizes, scale, state, q, dq, torque, x, hidden,
    out, err,
):  # fmt: skip
    """One 1 ms step of a tracking policy (``armrl.policy.tracking.step``).

    gains: rows kp, ki, kd, Ka, U clamp, torque limit (6, n). state: k, then per joint U(k-1),
    e(k-1), e(k-2), the held TD action, the previous step's Ka U (1 + 5 n numbers).
    """
    n = q.shape[0]
    k = int(state[0])
    kk = min(k, steps - 1)
    for j in range(n):
        e = theta_d[kk, j] - q[j] * (180.0 / math.pi)
        err[j] = e
        e1, e2 = state[1 + n + j], state[1 + 2 * n + j]
        if is_pid:
            u = state[1 + j] + gains[0, j] * (e - e1) + gains[1, j] * e
            u += gains[2, j] * (e - 2.0 * e1 + e2)
        else:
            u = gains[0, j] * e + gains[2, j] * (e - e1)
        u = min(max(u, -gains[4, j]), gains[4, j])
        state[1 + j] = u
        torque[j] = gains[3, j] * u
    if code == 5:  # TD: the held compensator torque, refreshed every ``period`` steps
        if k % period == 0:
            k1 = min(kk + 1, steps - 1)
            k0 = max(kk - 1, 0)
            for j in range(n):
                de = (err[j] - state[1 + n + j]) / dt
                x[j] = err[j] / 2.0
                x[n + j] = min(max(de / 50.0, -10.0), 10.0)
                x[2 * n + j] = theta_d[kk, j] / 90.0
                x[3 * n + j] = (theta_d[k1, j] - theta_d[kk, j]) / dt / 180.0
                x[4 * n + j] = dq[j] / 3.0
                acc = (theta_d[k1, j] - 2.0 * theta_d[kk, j] + theta_d[k0, j]) / (dt * dt)
                x[5 * n + 1 + j] = acc / 360.0
            x[5 * n] = k / steps
            offset = _dense(actor, 0, actor_sizes[0], actor_sizes[1], x, hidden, True)
            _dense(actor, offset, actor_sizes[1], actor_sizes[2], hidden, out, False)
            for j in range(n):
                state[1 + 3 * n + j] = scale[j] * math.tanh(out[j])
        for j in range(n):
            torque[j] += state[1 + 3 * n + j]
    elif code == 6:  # the paper's Fig. 8 SRV compensator on e(k), e(k-1), e(k-2), U(k-1), q, dq
        for j in range(n):
            x[j] = err[j]
            x[n + j] = state[1 + n + j]
            x[2 * n + j] = state[1 + 2 * n + j]
            x[3 * n + j] = state[1 + 4 * n + j] / gains[3, j]
            x[4 * n + j] = q[j]
            x[5 * n + j] = dq[j]
        _mlp(actor, actor_sizes, SRV, scale, x, hidden, out)
        for j in range(n):
            torque[j] += out[j]
    elif code == 3 or code == 4:  # the regressor feed-forward Y_d(k) w (+ Ka u_ff(k)), saturated
        for j in range(n):
            ff = 0.0
            for p in range(w_model.shape[0]):
                ff += y_table[kk, j, p] * w_model[p]
            uff = u_ff[kk, j] if code == 4 else 0.0
            t = torque[j] + ff + gains[3, j] * uff
            torque[j] = min(max(t, -gains[5, j]), gains[5, j])
    else:  # the ILC table and / or the FEL network: tau = Ka (U_fb + u_ff(k) + N(z_k))
        for j in range(n):
            out[n + j] = u_ff[kk, j] if code != 1 else 0.0
        if code != 0:
            nz = z_table.shape[1]
            for i in range(nz):
                x[i] = z_table[kk, i]
            if with_state:
                for j in range(n):
                    x[nz + j] = q[j] * (180.0 / math.pi) / 90.0
                    x[nz + n + j] = dq[j] * (180.0 / math.pi) / 180.0
            n_in = net_sizes[0]
            offset = _dense(net, 0, n_in, net_sizes[1], x, hidden, True)
            _dense(net, offset, net_sizes[1], net_sizes[2], hidden, out, False)
            for j in range(n):
                lin = 0.0
                for i in range(n_in):
                    lin += x[i] * skip[i, j]
                out[n + j] += out[j] + lin
        for j in range(n):
            torque[j] = gains[3, j] * (torque[j] / gains[3, j] + out[n + j])
    for j in range(n):
        state[1 + 2 * n + j] = state[1 + n + j]
        state[1 + n + j] = err[j]
        state[1 + 4 * n + j] = gains[3, j] * state[1 + j]
    state[0] = k + 1.0


@njit(cache=True, fastmath=False)
def tracking_act_step(
    code, is_pid, with_state, steps, period, dt, theta_d, u_ff, gains, z_table, y_table,
    w_model, net, net_sizes, skip, actor, actor_sizes, scale, state, q, dq, torque, x, hidden,
    out, err,
):  # fmt: skip
    """``tracking_step`` if every joint reading is finite (returns True); otherwise touches
    nothing and returns False."""
    if not (finite(q) and finite(dq)):
        return False
    tracking_step(
        code, is_pid, with_state, steps, period, dt, theta_d, u_ff, gains, z_table, y_table,
        w_model, net, net_sizes, skip, actor, actor_sizes, scale, state, q, dq, torque, x,
        hidden, out, err,
    )  # fmt: skip
    return True


class RealtimeTrackingPolicy:
    """A loaded tracking policy (``armrl.policy.tracking``) for a 1 kHz loop: ``act(q, dq)``
    returns the motor torques [N·m] (float64 arrays of the driven joints). With
    ``compensate=False``, the policy's controller alone (its PID / PD on the same trajectory)."""

    def __init__(self, policy, compensate: bool = True):
        spec, arrays = policy.spec, {k: np.asarray(v, np.float64) for k, v in policy.arrays.items()}
        derived = {k: np.asarray(v, np.float64) for k, v in policy.derived.items()}
        theta_d = arrays["theta_d"]
        steps, n = theta_d.shape
        self.policy = policy
        self._n = n
        arm = policy.plant.arm
        limits = [arm.tau_max2] if n == 1 else [arm.tau_max1, arm.tau_max2]
        self._gains = np.stack(
            [arrays["kp"], arrays["ki"], arrays["kd"], arrays["ka"], arrays["u_max"], limits]
        ).astype(np.float64)

        def mlp(prefix):
            layers = networks.from_named_arrays(arrays, f"{prefix}/")
            return flat_layers(layers) if layers else (np.zeros(1), np.zeros(3, np.int64))

        self._net, self._net_sizes = mlp("fel")
        self._actor, self._actor_sizes = mlp("actor")
        widest = 2 * int(max(self._net_sizes.max(), self._actor_sizes.max(), 6 * n + 1))
        self._args = (
            _COMPENSATOR_CODES[spec.compensator] if compensate else _COMPENSATOR_CODES["ilc"],
            spec.controller == "pid",
            spec.fel_with_state,
            steps,
            spec.period_steps,
            float(policy.plant.dt),
            theta_d,
            arrays.get("u_ff", np.zeros((1, n))) if compensate else np.zeros((steps, n)),
            self._gains,
            derived.get("z", np.zeros((1, 1))),
            derived.get("y", np.zeros((1, n, 1))),
            arrays.get("w", np.zeros(1)),
            self._net,
            self._net_sizes,
            arrays.get("fel/skip", np.zeros((1, n))),
            self._actor,
            self._actor_sizes,
            np.asarray(spec.action_scale or (0.0,) * n, np.float64),
        )
        self._state = np.zeros(1 + 5 * n)
        self._torque = np.zeros(n)
        self._x = np.zeros(widest)
        self._hidden = np.zeros(widest)
        self._out = np.zeros(2 * n)
        self._err = np.zeros(n)
        self.failed = False

    def reset(self) -> None:
        self._state[:] = 0.0
        self.failed = False

    def warmup(self) -> None:
        saved = self._state.copy()
        self.act(np.zeros(self._n), np.zeros(self._n))
        self._state[:] = saved
        self.failed = False

    def act(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        if self.failed or not tracking_act_step(
            *self._args,
            self._state,
            q,
            dq,
            self._torque,
            self._x,
            self._hidden,
            self._out,
            self._err,
        ):
            self.failed = True
            self._torque[:] = 0.0
        return self._torque
