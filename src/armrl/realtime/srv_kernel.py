"""The SRV learner's real-time step as one compiled loop (numba): eqs. 1-8 and 12 for one period.

The same equations as `armrl.learn.srv` (which the training code runs under JAX), written as
plain loops over a packed float64 state, so that one call costs about a microsecond. Departure
from the JAX code, and why: a jitted JAX call from Python costs 11 us here for ``x + 1`` and
23 us once it carries a state in and out (docs/realtime.md), above the 1 kHz loop's latency
goals; the backprop is therefore hand-written here. ``tests/realtime/test_realtime_srv.py`` holds
this kernel equal to the JAX training step for the same inputs.

Packed state (the order of ``jax.flatten_util.ravel_pytree(srv.SRVState)``): actor, critic,
critic momentum (each layer ``W`` (n_in, n_out) row-major, then ``b``), then the last ``act``'s
x, mu, a, sigma, r_hat. ``layout`` holds the offsets (see ``make_layout``).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit

#: ``hyper`` vector: alpha, beta, momentum, sigma_scale, sigma_floor, null_control (0/1).
HYPER_FIELDS = ("alpha", "beta", "momentum", "sigma_scale", "sigma_floor", "null_control")

#: Status codes returned by ``step``.
OK, NON_FINITE = 0, 1


def make_layout(sizes: tuple[int, ...]) -> np.ndarray:
    """Offsets into the packed state for layer sizes ``(n_in, *hidden, n_out)``.

    Returns int64 ``[n_layers, actor, critic, critic_step, x, mu, action, sigma, r_hat, width,
    *sizes_actor, *sizes_critic]``; the critic has the same sizes with one output.
    """
    sizes_c = (*sizes[:-1], 1)

    def count(s):
        return sum(a * b + b for a, b in itertools.pairwise(s))

    n_in, n_out = sizes[0], sizes[-1]
    actor = 0
    critic = actor + count(sizes)
    step = critic + count(sizes_c)
    x = step + count(sizes_c)
    mu = x + n_in
    action = mu + n_out
    sigma = action + n_out
    r_hat = sigma + 1
    return np.array(
        [
            len(sizes) - 1,
            actor,
            critic,
            step,
            x,
            mu,
            action,
            sigma,
            r_hat,
            max(sizes),
            *sizes,
            *sizes_c,
        ],
        np.int64,
    )


def state_size(layout: np.ndarray) -> int:
    return int(layout[8]) + 1


@njit(cache=True, error_model="numpy")
def _forward(s, w0, sizes, n_layers, x, acts):
    """acts[l] = layer l's output; hidden units eq. (9), the last layer's pre-activation."""
    for j in range(sizes[0]):
        acts[0, j] = x[j]
    off = w0
    for layer in range(n_layers):
        n_in, n_out = sizes[layer], sizes[layer + 1]
        z = acts[layer + 1]
        for j in range(n_out):
            z[j] = s[off + n_in * n_out + j]
        for i in range(n_in):  # row by row: the inner loop runs along contiguous W[i, :]
            a = acts[layer, i]
            row = off + i * n_out
            for j in range(n_out):
                z[j] += a * s[row + j]
        if layer < n_layers - 1:
            for j in range(n_out):
                z[j] = 1.0 / (1.0 + math.exp(-2.0 * z[j]))
        off += n_in * n_out + n_out


@njit(cache=True, error_model="numpy")
def _backward(s, w0, sizes, n_layers, acts, delta, grad, spare):
    """grad = d(delta · z_out)/dW for the network at ``w0`` (the vjp of eqs. 2 and 7)."""
    end = 0  # parameters before the layer being visited (walked from the last layer down)
    for layer in range(n_layers):
        end += sizes[layer] * sizes[layer + 1] + sizes[layer + 1]
    cur, nxt = delta, spare
    for layer in range(n_layers - 1, -1, -1):
        n_in, n_out = sizes[layer], sizes[layer + 1]
        off = end - (n_in * n_out + n_out)
        end = off
        for i in range(n_in):
            for j in range(n_out):
                grad[off + i * n_out + j] = acts[layer, i] * cur[j]
        for j in range(n_out):
            grad[off + n_in * n_out + j] = cur[j]
        if layer > 0:
            for i in range(n_in):
                g = 0.0
                for j in range(n_out):
                    g += s[w0 + off + i * n_out + j] * cur[j]
                h = acts[layer, i]
                nxt[i] = g * 2.0 * h * (1.0 - h)  # eq. (9): d/du 1/(1+e^{-2u}) = 2h(1-h)
            cur, nxt = nxt, cur


@njit(cache=True, error_model="numpy")
def _sigmoid(z):
    return 1.0 / (1.0 + math.exp(-z))


@njit(cache=True, error_model="numpy")
def act_mean(s, layout, scale, limit, obs, out, acts):
    """Eqs. (1), (9)-(11): out = clip(mu(obs), ±limit), no exploration. Returns a status."""
    n_layers = layout[0]
    sizes_a = layout[10 : 10 + n_layers + 1]
    _forward(s, layout[1], sizes_a, n_layers, obs, acts)
    status = OK
    for j in range(sizes_a[n_layers]):
        mu = (1.0 - 2.0 * _sigmoid(acts[n_layers, j])) * scale[j]
        if not math.isfinite(mu):
            status = NON_FINITE
        out[j] = min(max(mu, -limit[j]), limit[j])
    if status != OK:
        out[:] = 0.0
    return status


@njit(cache=True, error_model="numpy")
def step(
    s, layout, hyper, scale, limit, obs, reward, learn, noise, sign, out, acts, delta, spare, grad
):
    """One period: learn from ``reward`` = r(k) for the remembered step (eqs. 2-4, 6-8) if
    ``learn``, then act on ``obs`` with ``noise`` ~ N(0, 1) (eqs. 1, 5, 12). ``sign`` is the null
    control's ±1 for the remembered step. Writes the torque, clipped to ±limit, into ``out``.

    Returns NON_FINITE (and writes zero torque) if the new action or any weight it used is not
    finite; the state then holds what was computed, for inspection.
    """
    n_layers = layout[0]
    a0, c0, m0 = layout[1], layout[2], layout[3]
    x0, mu0, act0, sig0, rh0 = layout[4], layout[5], layout[6], layout[7], layout[8]
    sizes_a = layout[10 : 10 + n_layers + 1]
    sizes_c = layout[10 + n_layers + 1 : 10 + 2 * (n_layers + 1)]
    n_out = sizes_a[n_layers]
    n_c = m0 - c0
    alpha, beta, momentum = hyper[0], hyper[1], hyper[2]
    if learn:
        x = s[x0 : x0 + sizes_a[0]]
        r_hat, sigma = s[rh0], s[sig0]
        # Eqs. (2)-(4): actor step along (r_hat - r)(a - mu)/sigma, through bipolar eq. (10).
        _forward(s, a0, sizes_a, n_layers, x, acts)
        for j in range(n_out):
            search = (r_hat - reward) * (s[act0 + j] - s[mu0 + j]) / sigma
            if hyper[5] > 0.5:
                search *= sign
            sg = _sigmoid(acts[n_layers, j])
            delta[j] = alpha * search * (-2.0 * sg * (1.0 - sg) * scale[j])
        _backward(s, a0, sizes_a, n_layers, acts, delta, grad, spare)
        for i in range(c0 - a0):
            s[a0 + i] += grad[i]
        # Eq. (8): critic LMS toward r with momentum, through the sigmoid output.
        _forward(s, c0, sizes_c, n_layers, x, acts)
        delta[0] = beta * (reward - r_hat) * r_hat * (1.0 - r_hat)
        _backward(s, c0, sizes_c, n_layers, acts, delta, grad, spare)
        for i in range(n_c):
            s[m0 + i] = grad[i] + momentum * s[m0 + i]
            s[c0 + i] += s[m0 + i]
    # Eqs. (1), (5), (12): act.
    for i in range(sizes_a[0]):
        s[x0 + i] = obs[i]
    _forward(s, c0, sizes_c, n_layers, obs, acts)
    r_hat = _sigmoid(acts[n_layers, 0])
    sigma = max(hyper[3] * r_hat, hyper[4])
    s[rh0], s[sig0] = r_hat, sigma
    _forward(s, a0, sizes_a, n_layers, obs, acts)
    status = OK if math.isfinite(r_hat) else NON_FINITE
    for j in range(n_out):
        mu = (1.0 - 2.0 * _sigmoid(acts[n_layers, j])) * scale[j]
        a = min(max(mu + sigma * noise[j], -scale[j]), scale[j])
        s[mu0 + j], s[act0 + j] = mu, a
        if not math.isfinite(mu):
            status = NON_FINITE
        out[j] = min(max(a, -limit[j]), limit[j])
    if status != OK:
        out[:n_out] = 0.0
    return status


def scratch(layout: np.ndarray) -> tuple[np.ndarray, ...]:
    """Preallocated work buffers of ``step``: (acts, delta, spare, grad); ``act_mean`` uses
    acts only."""
    n_layers, width = int(layout[0]), int(layout[9])
    n_params = max(int(layout[2] - layout[1]), int(layout[3] - layout[2]))  # one network
    return np.zeros((n_layers + 1, width)), np.zeros(width), np.zeros(width), np.zeros(n_params)
