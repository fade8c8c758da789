"""Proximal policy optimisation (Schulman et al. 2017) with a clipped surrogate, generalised
advantage estimation and Adam (``optax``), as pure ``init`` / ``act`` / ``update`` functions over
an explicit state, for rollouts collected inside one compiled program (``armrl.train.ppo_force``).

Networks (``armrl.learn.networks.mlp``, tanh hidden units, orthogonal initial weights, zero
biases)
    actor: mu(x) = tanh(N_mu(x)), the mean action in (-1, 1) (the env scales it by its
    ``torque_scale``), output layer initialised at gain 0.01 so the first policy is near zero;
    a ~ N(mu, exp(log_std)^2), ``log_std`` one learned number per action, not a function of x.
    critic: V(x) = N_V(x), linear output (gain 1).

Advantages (GAE)
    delta_t = r_t + gamma V(x'_t) (1 - terminated_t) - V(x_t), with x'_t the observation after
    step t before any reset: a trial cut at its full length (truncated) bootstraps from it, a
    failure does not; A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}; the return target
    R_t = A_t + V(x_t).

Minibatches: each pass draws the order of the rollout's blocks with ``permutation``, the
integers of ``jax.random.permutation`` computed in fewer, faster sorts.

Loss per minibatch (advantages normalised within it)
    L = -mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A)) + c_V mean((V - R)^2) - c_H H,
    rho = pi(a|x) / pi_old(a|x); gradients clipped to global norm ``max_grad_norm``; Adam.

Null control (``null_control``): every Adam step of the policy (the actor N_mu and ``log_std``)
is multiplied by a sign s = +-1 drawn anew each minibatch, p <- p + s dp; the critic's step, the
rollouts, the advantages and the optimiser's moments are the learner's. The steps keep the
learner's sizes and number, so the policy moves as far as the learner's does, but in a direction
that does not follow the objective: what the learner owes to its gradient, the TD learner's null
control (``armrl.learn.srv``) for PPO. A learning rate of zero (the initial policy) would leave
the policy where it starts, a weaker control than one that moves as much as the learner.

The deterministic action is mu(x) (``policy_mean``): the same function as the TD actor's mean
(``armrl.learn.td.policy_mean``) with a_max = 1, so a trained actor is a ``td-force``-shaped
network.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import Array

from armrl.learn.networks import MLPParams, mlp


class PPOConfig(NamedTuple):
    """Constants of PPO (static; defaults: Stable-Baselines3's PPO)."""

    n_inputs: int = 8  #: [-] observation size
    n_actions: int = 2  #: [-] action size
    hidden: tuple[int, ...] = (64, 64)  #: [-] tanh units per hidden layer, actor and critic
    learning_rate: float = 3e-4  #: [-] Adam step
    adam_eps: float = 1e-5  #: [-] Adam epsilon
    gamma: float = 0.99  #: [-] discount per env step
    gae_lambda: float = 0.95  #: [-] GAE lambda
    clip_range: float = 0.2  #: [-] eps of the clipped ratio
    entropy_coef: float = 0.0  #: [-] c_H
    value_coef: float = 0.5  #: [-] c_V
    max_grad_norm: float = 0.5  #: [-] global gradient norm bound
    epochs: int = 10  #: [-] passes over each rollout
    minibatches: int = 32  #: [-] minibatches per pass
    log_std_init: float = 0.0  #: [-] initial log of the exploration std (in action units)
    null_control: bool = False  #: the policy's steps with random signs (module docstring)
    #: [updates] > 0: the Adam step falls linearly from ``learning_rate`` to 0 over this many
    #: updates (PureJaxRL's ``ANNEAL_LR``); 0: constant (SB3's default)
    decay_updates: int = 0


class PPOParams(NamedTuple):
    actor: MLPParams
    critic: MLPParams
    log_std: Array  #: (n_actions,)


class PPOState(NamedTuple):
    params: PPOParams
    opt: Any  #: the optimiser's state
    updates: Array  #: int32 updates done


class Transition(NamedTuple):
    """One env step of a rollout (a rollout stacks them, time first)."""

    obs: Array  #: x_t
    action: Array  #: a_t as sampled (before the env clips it)
    log_prob: Array  #: log pi_old(a_t | x_t)
    value: Array  #: V_old(x_t)
    reward: Array  #: r_t
    terminated: Array  #: bool: the trial failed at this step (no bootstrap)
    done: Array  #: bool: the trial ended at this step (failed or reached its full length)
    final_obs: Array  #: x'_t, the observation after the step, before any reset


def optimizer(config: PPOConfig) -> optax.GradientTransformation:
    """Adam after the global norm bound; with ``decay_updates`` its step is
    lr (1 - k / (decay_updates x epochs x minibatches)), k the minibatch steps taken, held at 0
    after."""
    rate: float | optax.Schedule = config.learning_rate
    if config.decay_updates > 0:
        steps = config.decay_updates * config.epochs * config.minibatches
        rate = optax.linear_schedule(config.learning_rate, 0.0, steps)
    return optax.chain(
        optax.clip_by_global_norm(config.max_grad_norm),
        optax.adam(rate, eps=config.adam_eps),
    )


def _orthogonal(key: Array, n_in: int, n_out: int, gain: float, one: Array) -> Array:
    """``jax.nn.initializers.orthogonal(gain)(key, (n_in, n_out))`` written out (the sign-fixed
    Q of the QR of a normal draw, jax.random.orthogonal's), the draw times ``one``."""
    dtype = jnp.result_type(float)
    z = one.astype(dtype) * jax.random.normal(key, (max(n_in, n_out), min(n_in, n_out)), dtype)
    q, r = jnp.linalg.qr(z)
    x = q * jnp.expand_dims(jnp.sign(jnp.diagonal(r)), -2)
    return jnp.array(gain, dtype) * (x.T if n_in < n_out else x)


def _orthogonal_mlp(key: Array, sizes: tuple[int, ...], out_gain: float, after: Array) -> MLPParams:
    """Orthogonal weights, one layer after the other: each layer's normal draw is multiplied
    by 1 + 0 * (the sum of the weights before it: ``after``, then the previous layer's),
    exactly 1 for finite weights, so the values are jax.nn.initializers.orthogonal's. The
    data dependency orders the QR factorisations: XLA's CPU runtime can run independent ones
    at once on its thread pool, each then waiting for pool threads the other holds (a hang
    seen with a batch of seeds on 2 cores)."""
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
        gain = out_gain if i == len(sizes) - 2 else math.sqrt(2.0)
        w = _orthogonal(k, n_in, n_out, gain, 1.0 + 0.0 * jnp.sum(after))
        layers.append((w, jnp.zeros(n_out, w.dtype)))
        after = w
    return tuple(layers)


def init(config: PPOConfig, key: Array) -> PPOState:
    k_actor, k_critic = jax.random.split(key)
    sizes = (config.n_inputs, *config.hidden)
    actor = _orthogonal_mlp(k_actor, (*sizes, config.n_actions), 0.01, jnp.zeros(()))
    params = PPOParams(
        actor,
        _orthogonal_mlp(k_critic, (*sizes, 1), 1.0, actor[-1][0]),
        jnp.full(config.n_actions, config.log_std_init, jnp.result_type(float)),
    )
    return PPOState(params, optimizer(config).init(params), jnp.zeros((), jnp.int32))


def policy_mean(actor: MLPParams, x: Array) -> Array:
    """mu(x) = tanh(N_mu(x)) in (-1, 1)."""
    return jnp.tanh(mlp(actor, x, hidden=jnp.tanh))


def value(critic: MLPParams, x: Array) -> Array:
    """V(x), the critic's estimate of the discounted return."""
    return mlp(critic, x, hidden=jnp.tanh)[..., 0]


def _log_prob(mu: Array, log_std: Array, a: Array) -> Array:
    z = (a - mu) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * math.log(2.0 * math.pi), axis=-1)


def act(
    config: PPOConfig, state: PPOState, x: Array, key: Array, explore: bool = True
) -> tuple[Array, Array, Array]:
    """``(action, log pi(action | x), V(x))``: a draw of N(mu, std^2), or mu itself where not
    ``explore``."""
    p = state.params
    mu = policy_mean(p.actor, x)
    a = mu
    if explore:
        a = mu + jnp.exp(p.log_std) * jax.random.normal(key, mu.shape, mu.dtype)
    return a, _log_prob(mu, p.log_std, a), value(p.critic, x)


def permutation(key: Array, n: int) -> Array:
    """``jax.random.permutation(key, n)``, the same integers, computed faster on the CPU.

    jax shuffles ``arange(n)`` in R = ceil(3 ln n / ln(2^32 - 1)) rounds, each a stable sort
    by fresh 32-bit keys k: element i goes before j when (k_i, i) < (k_j, j). XLA's CPU sort
    of two arrays (keys and values) calls a compiled comparator per comparison; a sort of one
    uint32 array does not (about 6x faster for 2,048 elements). With b = bits of n - 1, each
    round here is two sorts of one uint32 array whose values are distinct, so their order is
    exact: first by (k_i mod 2^(32-b), i), packed as k_lo * 2^b + i, then, stably in that
    order, by (k_i >> (32 - b), rank): the order by (k_hi, k_lo, i) = (k, i), jax's. It needs
    2b <= 32 (n <= 65,536); larger n takes ``jax.random.permutation`` itself.
    """
    bits = max(1, (n - 1).bit_length())
    if 2 * bits > 32:
        return jax.random.permutation(key, n)
    rounds = math.ceil(3 * math.log(max(1, n)) / math.log(2**32 - 1))
    low = 32 - bits
    mask = jnp.uint32((1 << bits) - 1)
    position = jnp.arange(n, dtype=jnp.uint32)
    x = jnp.arange(n)
    for _ in range(rounds):
        key, sub = jax.random.split(key)
        k = jax.random.bits(sub, (n,), jnp.uint32)
        first = jnp.sort(((k & jnp.uint32((1 << low) - 1)) << bits) | position) & mask
        second = jnp.sort(((k[first] >> low) << bits) | position) & mask
        x = x[first[second]]
    return x


def advantages(config: PPOConfig, params: PPOParams, rollout: Transition) -> tuple[Array, Array]:
    """GAE advantages and return targets of a time-first rollout (see the module docstring)."""
    next_value = value(params.critic, rollout.final_obs)
    live = 1.0 - rollout.terminated.astype(next_value.dtype)
    go_on = 1.0 - rollout.done.astype(next_value.dtype)
    delta = rollout.reward + config.gamma * next_value * live - rollout.value

    def back(a_next, step):
        d, g = step
        a = d + config.gamma * config.gae_lambda * g * a_next
        return a, a

    _, adv = jax.lax.scan(back, jnp.zeros_like(delta[0]), (delta, go_on), reverse=True)
    return adv, adv + rollout.value


def loss(config: PPOConfig, params: PPOParams, batch: Transition, adv: Array, ret: Array):
    """The minibatch loss (see the module docstring) and its parts."""
    mu = policy_mean(params.actor, batch.obs)
    log_prob = _log_prob(mu, params.log_std, batch.action)
    ratio = jnp.exp(log_prob - batch.log_prob)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    clipped = jnp.clip(ratio, 1.0 - config.clip_range, 1.0 + config.clip_range)
    policy_loss = -jnp.mean(jnp.minimum(ratio * adv, clipped * adv))
    value_loss = jnp.mean((value(params.critic, batch.obs) - ret) ** 2)
    entropy = jnp.sum(params.log_std + 0.5 * math.log(2.0 * math.pi * math.e))
    total = policy_loss + config.value_coef * value_loss - config.entropy_coef * entropy
    return total, (policy_loss, value_loss, entropy)


def update(
    config: PPOConfig, state: PPOState, rollout: Transition, key: Array
) -> tuple[PPOState, Array]:
    """``epochs`` passes over ``rollout`` (time first, then any batch axes), each in
    ``minibatches`` shuffled minibatches; returns the state and the mean (policy loss, value
    loss, entropy) of the last pass. The null control draws its signs from ``key`` too."""
    adv, ret = advantages(config, state.params, rollout)
    flat = jax.tree.map(lambda a: a.reshape(-1, *a.shape[2:]), (rollout, adv, ret))
    n = flat[1].shape[0]
    size = n // config.minibatches
    opt = optimizer(config)
    grad = jax.grad(lambda p, b, a, r: loss(config, p, b, a, r), has_aux=True)

    def minibatch(carry, xs):
        params, opt_state = carry
        index, sign = xs if config.null_control else (xs, None)
        batch, a, r = jax.tree.map(lambda x: x[index], flat)
        g, parts = grad(params, batch, a, r)
        step, opt_state = opt.update(g, opt_state, params)
        if sign is not None:
            signed = jax.tree.map(lambda d: sign * d, (step.actor, step.log_std))
            step = step._replace(actor=signed[0], log_std=signed[1])
        return (optax.apply_updates(params, step), opt_state), jnp.stack(parts)

    def epoch(carry, k):
        order = permutation(k, n)[: size * config.minibatches]
        xs = order.reshape(config.minibatches, size)
        if config.null_control:
            draws = jax.random.bernoulli(jax.random.fold_in(k, 1), shape=(config.minibatches,))
            xs = (xs, jnp.where(draws, 1.0, -1.0).astype(flat[1].dtype))
        carry, parts = jax.lax.scan(minibatch, carry, xs)
        return carry, parts.mean(0)

    (params, opt_state), parts = jax.lax.scan(
        epoch, (state.params, state.opt), jax.random.split(key, config.epochs)
    )
    return PPOState(params, opt_state, state.updates + 1), parts[-1]
