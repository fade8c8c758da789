"""The SRV unit in actor-critic form: a bounded TD(lambda) critic, eligibility traces, annealing
(armrl mode; docs/paper-readings.md, "What made learning work").

The paper's unit (eqs. 1-8) learns from the immediate reinforcement r(k+1) against its own
prediction r_hat(k). At 1 ms the immediate cost barely depends on the action, so it cannot assign
credit. Here the critic predicts the discounted future cost instead, and its TD error takes the
place of (r_hat - r) in eq. (4):

* critic: V(x) = sigmoid(N_V(x)) in [0, 1] estimates (1 - gamma) sum_k gamma^k c_k; a failure
  counts as cost 1 forever (V' = 1), a timeout bootstraps from V(x'). A linear output diverged
  in the measured runs (V near 16), which made failure look better than going on.
* TD error: d = c + (gamma V(x') - V(x)) / (1 - gamma), clipped to ±``td_clip``.
* actor: mu = a_max · tanh(N_mu(x)) (tanh hidden units; output weights start at 0, so the
  first policy adds no torque); a ~ N(mu, sigma), sigma = a_max · noise · (floor + slope · V).
* traces: e_V <- gamma lambda e_V + dV/dV_w; e_mu <- gamma lambda e_mu + ((a - mu)/sigma) dmu/dw
  (eq. 4's direction, through the network by ``jax.vjp``); V_w += beta d e_V,
  w -= alpha d e_mu (costs: a negative d means better than expected, so mu moves toward a).
* annealing: an exponential average s of the trial successes scales both the actor step and
  the exploration by (1 - ``anneal_depth`` · s), so a learned policy stops wandering.
* guards: weights are clipped to ±``weight_clip``; a non-finite update is dropped.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learn.networks import MLPParams, init_mlp, mlp


class TDConfig(NamedTuple):
    """Constants of the TD actor-critic (static; "measured": docs/paper-readings.md)."""

    n_inputs: int = 8  #: [-] feature size
    action_scale: tuple[float, ...] = (1.0, 0.5)  #: [N·m] a_max per output (measured: 0.3-0.7)
    hidden: int = 16  #: [-] tanh units of the actor and of the critic
    gamma: float = 0.98  #: [-] discount per control block
    lam: float = 0.9  #: [-] trace decay lambda
    alpha: float = 2e-3  #: [-] actor step (measured: 4e-3 unstable, 1e-3 1.8x slower)
    beta: float = 0.01  #: [-] critic step
    td_clip: float = 5.0  #: [-] bound on |d|
    noise: float = 1.0  #: [-] exploration scale
    noise_floor: float = 0.05  #: [-] sigma / a_max at V = 0
    noise_slope: float = 0.3  #: [-] extra sigma / a_max per unit V
    anneal_depth: float = 0.0  #: [-] 0: constant alpha and sigma; 0.9: down to 10% when learned
    anneal_rate: float = 0.05  #: [-] weight of the latest trial in the success average
    anneal_on: str = "success"  #: what counts as a success: "success" or "survival" (10 s)
    anneal_alpha: bool = True  #: anneal the actor step too (False: only the exploration)
    weight_clip: float = 50.0  #: [-] bound on every weight
    init_range: float = 0.5  #: [-] initial weights uniform in ±init_range (actor output: 0)
    null_control: bool = False  #: actor steps of the learner's size with a random sign


class TDState(NamedTuple):
    actor: MLPParams
    critic: MLPParams
    actor_trace: MLPParams
    critic_trace: MLPParams
    x: Array  #: features of the last ``act``
    mu: Array  #: mean action of the last ``act`` [N·m]
    action: Array  #: action taken [N·m]
    sigma: Array  #: exploration std [N·m]
    success: Array  #: exponential average of trial successes (the annealing signal)


def _scale(config: TDConfig) -> Array:
    return jnp.asarray(config.action_scale)


def policy_mean(config: TDConfig, actor: MLPParams, x: Array) -> Array:
    """mu = a_max · tanh(N_mu(x)) [N·m]."""
    return _scale(config) * jnp.tanh(mlp(actor, x, hidden=jnp.tanh))


def value(critic: MLPParams, x: Array) -> Array:
    """V(x) = sigmoid(N_V(x)) in (0, 1): the normalised discounted future cost."""
    return jax.nn.sigmoid(mlp(critic, x, hidden=jnp.tanh))[..., 0]


def init(config: TDConfig, key: Array) -> TDState:
    k_actor, k_critic = jax.random.split(key)
    n_out = len(config.action_scale)
    actor = init_mlp(k_actor, (config.n_inputs, config.hidden, n_out), config.init_range)
    actor = (actor[0], jax.tree.map(jnp.zeros_like, actor[1]))  # outputs start at zero
    critic = init_mlp(k_critic, (config.n_inputs, config.hidden, 1), config.init_range)
    zeros = jnp.zeros(n_out)
    return TDState(
        actor,
        critic,
        jax.tree.map(jnp.zeros_like, actor),
        jax.tree.map(jnp.zeros_like, critic),
        jnp.zeros(config.n_inputs),
        zeros,
        zeros,
        jnp.ones(n_out),
        jnp.zeros(()),
    )


def _anneal(config: TDConfig, state: TDState) -> Array:
    return 1.0 - config.anneal_depth * state.success


def act(
    config: TDConfig, state: TDState, x: Array, key: Array, eps: Array | None = None
) -> tuple[Array, TDState]:
    """Exploring action a ~ N(mu, sigma) [N·m]; remembers x, mu, a, sigma for ``update``.

    ``eps``: the standard normal draw to use (a held noise); by default drawn from ``key``."""
    mu = policy_mean(config, state.actor, x)
    v = value(state.critic, x)
    sigma = (
        _scale(config)
        * config.noise
        * _anneal(config, state)
        * (config.noise_floor + config.noise_slope * v)
    )
    if eps is None:
        eps = jax.random.normal(key, mu.shape, mu.dtype)
    a = mu + sigma * eps
    return a, state._replace(x=x, mu=mu, action=a, sigma=sigma)


def act_deterministic(config: TDConfig, state: TDState, x: Array) -> Array:
    return policy_mean(config, state.actor, x)


def actor_score(config: TDConfig, actor: MLPParams, x: Array, direction: Array) -> MLPParams:
    """(dmu/dw)^T direction at x: eq. (4)'s search direction through the network, with
    direction = (a - mu) / sigma."""
    _, pullback = jax.vjp(lambda w: policy_mean(config, w, x), actor)
    return pullback(direction)[0]


def td_error(config: TDConfig, v: Array, cost: Array, v_next: Array) -> Array:
    """d = c + (gamma V' - V) / (1 - gamma), clipped."""
    d = cost + (config.gamma * v_next - v) / (1.0 - config.gamma)
    return jnp.clip(d, -config.td_clip, config.td_clip)


def update(
    config: TDConfig,
    state: TDState,
    cost: Array,
    x_next: Array,
    failed: Array,
    episode_end: Array,
    key: Array,
    score: MLPParams | None = None,
) -> TDState:
    """Learn from the block that followed the last ``act``: its cost, the next features, and
    whether it failed (V' = 1) or ended the episode another way (bootstrap, then traces reset).

    ``score``: the actor's eligibility increment for the block, if the caller acted more than
    once in it (``actor_score`` summed); by default the one action of the last ``act``."""
    v, v_grad = jax.value_and_grad(value)(state.critic, state.x)
    v_next = jnp.where(failed, 1.0, value(state.critic, x_next))
    d = td_error(config, v, cost, v_next)
    decay = config.gamma * config.lam
    critic_trace = jax.tree.map(lambda e, g: decay * e + g, state.critic_trace, v_grad)
    if score is None:
        score = actor_score(config, state.actor, state.x, (state.action - state.mu) / state.sigma)
    mu_grad = score
    actor_trace = jax.tree.map(lambda e, g: decay * e + g, state.actor_trace, mu_grad)
    direction = d
    if config.null_control:
        direction = jnp.abs(d) * jnp.where(jax.random.bernoulli(key), 1.0, -1.0)
    step = config.alpha * (_anneal(config, state) if config.anneal_alpha else 1.0) * direction
    clip = config.weight_clip
    critic = jax.tree.map(
        lambda w, e: jnp.clip(w + config.beta * d * e, -clip, clip), state.critic, critic_trace
    )
    actor = jax.tree.map(lambda w, e: jnp.clip(w - step * e, -clip, clip), state.actor, actor_trace)
    finite = jnp.all(
        jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree.leaves((actor, critic))])
    )
    actor = jax.tree.map(lambda new, old: jnp.where(finite, new, old), actor, state.actor)
    critic = jax.tree.map(lambda new, old: jnp.where(finite, new, old), critic, state.critic)
    keep = 1.0 - episode_end.astype(d.dtype)  # traces do not cross a reset
    return state._replace(
        actor=actor,
        critic=critic,
        actor_trace=jax.tree.map(lambda e: keep * e, actor_trace),
        critic_trace=jax.tree.map(lambda e: keep * e, critic_trace),
    )


def end_trial(config: TDConfig, state: TDState, succeeded: Array) -> TDState:
    """Update the success average that drives the annealing."""
    s = state.success + config.anneal_rate * (succeeded.astype(state.success.dtype) - state.success)
    return state._replace(success=s)
