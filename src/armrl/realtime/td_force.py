"""The TD force learner acting and learning on line in a 1 kHz loop (numba).

``RealtimeTDForce.load(PATH)`` takes a ``td-force`` policy file (the engine saves the critic and
the annealing level beside the actor) and ``step(obs)`` returns the torque [N·m] for this
step's measurements (the 11 numbers of ``armrl.realtime.policy``), exploring and learning as
in training (``armrl.learn.td``, ``armrl.train.blocks``): every control block it takes the
block's mean cost (eq. 17 from the measurements), makes the TD(lambda) update and draws the
next action; ``end_trial(failed, succeeded)`` closes a trial (V' = 1 after a failure, traces
cleared, the success average that anneals the exploration updated) and ``reset()`` starts the
next one from the arm's start.

The update and the action are one numba call (``update_and_act``), tested equal to
``td.update`` then ``td.act``. The exploration draws come from a seeded NumPy stream
(``seed``), not from training's JAX keys: a loop is repeatable, not a replay of training.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from armrl.realtime.policy import KERNEL_SOURCES as POLICY_SOURCES
from armrl.realtime.policy import (
    N_OBS,
    P_DT,
    P_L1,
    P_L2,
    P_PERIOD,
    RealtimePolicy,
    _set_points,
    finite,
)
from armrl.realtime.policy import step as policy_step
from armrl.realtime.safety import apply_safety

#: The files this file's cached kernels compile in (``armrl.realtime.policy``'s
#: ``KERNEL_SOURCES``: why) and their digest.
KERNEL_SOURCES = (*POLICY_SOURCES, "realtime/policy.py")
KERNEL_DIGEST = "590e5972e0b7327d814c44e4731c658bc93e0e0cebfda8a450e80b3b8da674e1"

#: ``hyper``: alpha, beta, gamma, lam, td_clip, noise, noise_floor, noise_slope, anneal_depth,
#: anneal_rate, anneal_alpha (0/1), weight_clip, null_control (0/1).
HYPER_FIELDS = (
    "alpha",
    "beta",
    "gamma",
    "lam",
    "td_clip",
    "noise",
    "noise_floor",
    "noise_slope",
    "anneal_depth",
    "anneal_rate",
    "anneal_alpha",
    "weight_clip",
    "null_control",
)


def layout(n_in: int, hidden: int, n_out: int) -> dict[str, tuple[int, int]]:
    """Offsets and sizes of each part in the packed float64 learner state."""
    parts = [
        ("W1", n_in * hidden),
        ("b1", hidden),
        ("W2", hidden * n_out),
        ("b2", n_out),
        ("V1", n_in * hidden),
        ("c1", hidden),
        ("V2", hidden),
        ("c2", 1),
    ]
    parts += [(f"e_{name}", size) for name, size in parts]
    parts += [("x", n_in), ("mu", n_out), ("a", n_out), ("sigma", n_out), ("success", 1)]
    out, offset = {}, 0
    for name, size in parts:
        out[name] = (offset, size)
        offset += size
    out["size"] = (offset, 0)
    return out


@njit(cache=True)
def _hidden(w, w0, b0, n_in, n_h, x, h):
    for j in range(n_h):
        z = w[b0 + j]
        for i in range(n_in):
            z += x[i] * w[w0 + i * n_h + j]
        h[j] = math.tanh(z)


@njit(cache=True)
def _value(s, o, n_in, n_h, x, h):
    """V(x) = sigmoid(V2 . tanh(V1 x + c1) + c2) with the critic at offsets ``o``."""
    _hidden(s, o[4], o[5], n_in, n_h, x, h)
    z = s[o[7]]
    for j in range(n_h):
        z += h[j] * s[o[6] + j]
    return 1.0 / (1.0 + math.exp(-z))


@njit(cache=True)
def _mean(s, o, n_in, n_h, n_out, scale, x, h, za, out):
    _hidden(s, o[0], o[1], n_in, n_h, x, h)
    for k in range(n_out):
        z = s[o[3] + k]
        for j in range(n_h):
            z += h[j] * s[o[2] + j * n_out + k]
        za[k] = z
        out[k] = scale[k] * math.tanh(z)


@njit(cache=True)
def update_and_act(s, o, sizes, scale, hyper, cost, x_next, failed, end, sign, eps, act, h, g, za):
    """``td.update`` for the block that followed the last act (cost, next features, failed,
    trial end, the null control's sign), then, if ``act``, ``td.act`` at ``x_next`` with the
    standard normal draw ``eps``. ``o``: offsets (W1, b1, W2, b2, V1, c1, V2, c2, the same for
    the traces, x, mu, a, sigma, success). Returns 1 if the update was dropped (non-finite)."""
    n_in, n_h, n_out = sizes[0], sizes[1], sizes[2]
    alpha, beta, gamma, lam, td_clip = hyper[0], hyper[1], hyper[2], hyper[3], hyper[4]
    wclip = hyper[11]
    x = s[o[16] : o[16] + n_in]
    # critic value and gradient at x
    v = _value(s, o, n_in, n_h, x, h)
    dz = v * (1.0 - v)
    v_next = 1.0 if failed else _value(s, o, n_in, n_h, x_next, g)
    d = cost + (gamma * v_next - v) / (1.0 - gamma)
    d = min(max(d, -td_clip), td_clip)
    decay = gamma * lam
    for j in range(n_h):  # h: the critic's hidden units at x, from _value above
        back = dz * s[o[6] + j] * (1.0 - h[j] * h[j])
        for i in range(n_in):
            k = i * n_h + j
            s[o[12] + k] = decay * s[o[12] + k] + x[i] * back
        s[o[13] + j] = decay * s[o[13] + j] + back
        s[o[14] + j] = decay * s[o[14] + j] + dz * h[j]
    s[o[15]] = decay * s[o[15]] + dz
    # actor score (dmu/dw)^T (a - mu) / sigma at x
    _mean(s, o, n_in, n_h, n_out, scale, x, h, za, g)
    for k in range(n_out):
        t = math.tanh(za[k])
        direction = (s[o[18] + k] - s[o[17] + k]) / s[o[19] + k]
        za[k] = direction * scale[k] * (1.0 - t * t)
    for j in range(n_h):
        back = 0.0
        for k in range(n_out):
            idx = j * n_out + k
            s[o[10] + idx] = decay * s[o[10] + idx] + h[j] * za[k]
            back += s[o[2] + idx] * za[k]
        back *= 1.0 - h[j] * h[j]
        for i in range(n_in):
            idx = i * n_h + j
            s[o[8] + idx] = decay * s[o[8] + idx] + x[i] * back
        s[o[9] + j] = decay * s[o[9] + j] + back
    for k in range(n_out):
        s[o[11] + k] = decay * s[o[11] + k] + za[k]
    direction = abs(d) * sign if hyper[12] > 0 else d
    anneal = 1.0 - hyper[8] * s[o[20]]
    step = alpha * (anneal if hyper[10] > 0 else 1.0) * direction
    # new weights (actor parts 0-3 with traces 8-11, critic parts 4-7 with traces 12-15)
    finite = True
    for part in range(8):
        start, stop = o[part], o[part + 1]
        for i in range(start, stop):
            e = s[o[part + 8] + i - start]
            w = s[i] - step * e if part < 4 else s[i] + beta * d * e
            if not math.isfinite(min(max(w, -wclip), wclip)):  # NaN survives the clip
                finite = False
    dropped = 0
    if finite:
        for part in range(8):
            start, stop = o[part], o[part + 1]
            for i in range(start, stop):
                e = s[o[part + 8] + i - start]
                w = s[i] - step * e if part < 4 else s[i] + beta * d * e
                s[i] = min(max(w, -wclip), wclip)
    else:
        dropped = 1
    if end:
        for i in range(o[8], o[16]):
            s[i] = 0.0
    if act:
        act_only(s, o, sizes, scale, hyper, x_next, eps, h, g, za)
    return dropped


@njit(cache=True)
def act_only(s, o, sizes, scale, hyper, x, eps, h, g, za):
    """``td.act`` at ``x``: a ~ N(mu, sigma) with the draw ``eps``; remembers x, mu, a, sigma."""
    n_in, n_h, n_out = sizes[0], sizes[1], sizes[2]
    _mean(s, o, n_in, n_h, n_out, scale, x, h, za, g)
    v = _value(s, o, n_in, n_h, x, h)
    anneal = 1.0 - hyper[8] * s[o[20]]
    for k in range(n_out):
        sigma = scale[k] * hyper[5] * anneal * (hyper[6] + hyper[7] * v)
        s[o[17] + k] = g[k]
        s[o[19] + k] = sigma
        s[o[18] + k] = g[k] + sigma * eps[k]
    for i in range(n_in):
        s[o[16] + i] = x[i]


@njit(cache=True)
def cost(fd: float, vd: float, force: float, speed_cm_s: float) -> float:
    """Eq. (17) in the kernel: ``armrl.tasks.force_tracking.reinforcement`` at Fd [N], Vd
    [cm/s], F [N] and V [cm/s] (tested equal to it, tests/realtime/test_realtime_td_force.py)."""
    return min(1.0, 0.5 * (abs(fd - force) + abs((vd - speed_cm_s) / 5.0)))


@njit(cache=True)
def learn_act_step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts, acc):
    """``RealtimeTDForce.step``'s part of every step: if a measurement is not finite, touches
    nothing and returns -1; otherwise adds this step's cost (eq. 17, Fd and Vd at this step's
    time) to the block's sum ``acc[0]`` (from the second step on), runs the policy's step
    (``armrl.realtime.policy.step``: features, held action, base) and returns 2 if this was the
    first step (the learner's first act follows), 1 at a later block's first step (its update
    and act follow), else 0."""
    if not finite(obs):
        return -1
    k = state[0]
    if k > 0:
        fd, vd = _set_points(params, k * params[P_DT])
        acc[0] += cost(fd, vd, obs[4], 100.0 * obs[5])
    policy_step(weights, sizes, kind, scale, params, state, obs, torque, feats, acts)
    if k % params[P_PERIOD] != 0:
        return 0
    return 2 if k == 0 else 1


@njit(cache=True)
def block_step(s, o, sizes, scale, hyper, acc, period, first, sign, eps, x, feats, state,
               torque, h, g, za):  # fmt: skip
    """The learner at a block's first step, after ``learn_act_step``: the block's features
    become ``x``; the first act (``first``) or the update for the block before with its mean
    cost ``acc[0] / period`` then the act; the exploring action replaces the policy's mean in
    ``torque`` and the held action ``state[1:3]``; the cost sum restarts. Returns 1 if the
    update was dropped (non-finite)."""
    for i in range(x.shape[0]):
        x[i] = feats[i]
    dropped = 0
    if first:
        act_only(s, o, sizes, scale, hyper, x, eps, h, g, za)
    else:
        dropped = update_and_act(s, o, sizes, scale, hyper, acc[0] / period, x, False, False,
                                 sign, eps, True, h, g, za)  # fmt: skip
    acc[0] = 0.0
    for j in range(torque.shape[0]):
        a = s[o[18] + j]
        torque[j] += a - state[1 + j]
        state[1 + j] = a
    return dropped


def pack(actor, critic, success: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The packed state (traces zero, no last act), its offsets and (n_in, hidden, n_out)."""
    (w1, b1), (w2, b2) = (tuple(np.asarray(a, np.float64) for a in layer) for layer in actor)
    (v1, c1), (v2, c2) = (tuple(np.asarray(a, np.float64) for a in layer) for layer in critic)
    n_in, n_h = w1.shape
    n_out = w2.shape[1]
    lay = layout(n_in, n_h, n_out)
    state = np.zeros(lay["size"][0])
    for name, value in (
        ("W1", w1), ("b1", b1), ("W2", w2), ("b2", b2),
        ("V1", v1), ("c1", c1), ("V2", v2), ("c2", c2),
    ):  # fmt: skip
        start, size = lay[name]
        state[start : start + size] = value.ravel()
    state[lay["sigma"][0] : lay["sigma"][0] + n_out] = 1.0
    state[lay["success"][0]] = success
    names = ["W1", "b1", "W2", "b2", "V1", "c1", "V2", "c2"]
    names += [f"e_{n}" for n in names] + ["x", "mu", "a", "sigma", "success"]
    offsets = np.asarray([lay[n][0] for n in names] + [lay["size"][0]], np.int64)
    # o[k + 1] is where part k ends for the weight parts 0-7 (their order in the layout)
    return state, offsets, np.asarray([n_in, n_h, n_out], np.int64)


def unpack(state: np.ndarray, offsets: np.ndarray, sizes: np.ndarray) -> dict[str, np.ndarray]:
    n_in, n_h, n_out = (int(v) for v in sizes)
    shapes = {
        "W1": (n_in, n_h), "b1": (n_h,), "W2": (n_h, n_out), "b2": (n_out,),
        "V1": (n_in, n_h), "c1": (n_h,), "V2": (n_h, 1), "c2": (1,),
    }  # fmt: skip
    names = list(shapes) + [f"e_{n}" for n in shapes] + ["x", "mu", "a", "sigma", "success"]
    extra = {"x": (n_in,), "mu": (n_out,), "a": (n_out,), "sigma": (n_out,), "success": ()}
    out = {}
    for i, name in enumerate(names):
        shape = shapes.get(name.removeprefix("e_"), extra.get(name))
        size = int(np.prod(shape)) if shape else 1
        out[name] = state[offsets[i] : offsets[i] + size].reshape(shape)
    return out


def hyper_vector(learner: dict) -> np.ndarray:
    return np.asarray([float(learner[name]) for name in HYPER_FIELDS], np.float64)


class RealtimeTDForce(RealtimePolicy):
    """The TD force learner on line: ``step(obs) -> torque`` [N·m] (see the module docstring)."""

    def __init__(self, policy, critic, success: float = 0.0, seed: int = 0, safety=None):
        if policy.spec.tip_force_action or policy.spec.gain_action or policy.kind != "td-force":
            raise ValueError("RealtimeTDForce: a td-force policy with joint-torque actions")
        super().__init__(policy, safety)
        learner = dict(policy.header["learner"])
        self._state_td, self._offsets, self._sizes = pack(policy.weights, critic, success)
        self._hyper = hyper_vector(learner)
        self._hold = int(policy.header.get("noise_hold", 1))
        self._rng = np.random.default_rng(seed)
        width = int(self._sizes.max())
        self._h, self._g, self._za = np.zeros(width), np.zeros(width), np.zeros(width)
        self._eps = np.zeros(int(self._sizes[2]))
        self._x = np.zeros(int(self._sizes[0]))
        self._period = float(int(self._params[P_PERIOD]))
        self._acc = np.zeros(1)  # the block's cost sum
        self._blocks = 0
        self.dropped_updates = 0

    @classmethod
    def load(cls, path, seed: int = 0, safety=None) -> RealtimeTDForce:
        from armrl import policy as pol

        loaded = pol.load(path, safety)
        if loaded.critic is None:
            from armrl.errors import ConfigError

            raise ConfigError("policy", str(path), "holds no critic (not a td-force run's file)")
        return cls(loaded, loaded.critic, float(loaded.success), seed, loaded.safety)

    def reset(self) -> None:
        super().reset()
        self._acc[0], self._blocks = 0.0, 0

    def warmup(self) -> None:
        """Compile the kernels (numba caches them on disk) on copies: the state stays as it was."""
        super().warmup()
        state, torque, acc = self._state.copy(), self._torque.copy(), self._acc.copy()
        feats, acts = self._feats.copy(), self._acts.copy()
        learn_act_step(self._weights, self._sizes, self._kind, self._scale, self._params, state,
                       np.zeros(N_OBS), torque, feats, acts, acc)  # fmt: skip
        block_step(self._state_td.copy(), self._offsets, self._sizes, self._scale, self._hyper,
                   acc, self._period, False, 1.0, self._eps.copy(), self._x.copy(), feats,
                   state, torque, self._h.copy(), self._g.copy(), self._za.copy())  # fmt: skip

    def _draw(self) -> None:
        if self._blocks % self._hold == 0:
            self._eps[:] = self._rng.standard_normal(self._eps.size)

    def step(self, obs: np.ndarray) -> np.ndarray:
        """Act and learn for this step's observation (float64, 11 numbers); with ``safety``
        the torque sent is the safety layer's (the learner keeps its own action)."""
        code = -1 if self.failed else learn_act_step(
            self._weights, self._sizes, self._kind, self._scale, self._params, self._state, obs,
            self._torque, self._feats, self._acts, self._acc,
        )  # fmt: skip
        if code < 0:
            self.failed = True
            self._torque[:] = 0.0
        elif code:  # a block starts: draw, then update (after the first block) and act
            self._draw()
            sign = self._sign() if code == 1 else 1.0
            self.dropped_updates += block_step(
                self._state_td, self._offsets, self._sizes, self._scale, self._hyper,
                self._acc, self._period, code == 2, sign, self._eps, self._x, self._feats,
                self._state, self._torque, self._h, self._g, self._za,
            )  # fmt: skip
            self._blocks += 1
        if code >= 0 and self._limits is not None:  # the safety layer on what is sent
            p = self._params
            apply_safety(self._limits, self._safety_state, obs, self._torque, p[P_DT], p[P_L1],
                         p[P_L2])  # fmt: skip
        return self._torque

    def _sign(self) -> float:
        return 1.0 if self._rng.random() < 0.5 else -1.0

    def end_trial(self, failed: bool, succeeded: bool) -> None:
        """Close the trial: the last block's update (V' = 1 if it failed), traces cleared, the
        success average moved toward ``succeeded``."""
        s, o = self._state_td, self._offsets
        period = int(self._params[P_PERIOD])
        steps = int(self._state[0]) % period or period
        self.dropped_updates += update_and_act(
            s, o, self._sizes, self._scale, self._hyper, self._acc[0] / steps, self._x,
            failed, True, self._sign(), self._eps, False, self._h, self._g, self._za,
        )  # fmt: skip
        rate = self._hyper[9]
        s[o[20]] += rate * (float(succeeded) - s[o[20]])
        self.reset()

    def weights(self) -> dict[str, np.ndarray]:
        return unpack(self._state_td, self._offsets, self._sizes)
