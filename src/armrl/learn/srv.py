"""The stochastic real-valued (SRV) unit of paper Sec. 3, paper mode (eqs. 1-8, 12).

Two networks: the actor (unit 1) gives the mean action mu(k) = N_c[W, x(k)] (eq. 1, outputs
bounded by eqs. 10-11), the critic (unit 2) predicts the reinforcement r_hat(k) = N_e[V, x(k)]
(eq. 5). The action is a(k) ~ N(mu(k), sigma(k)) with sigma = s(r_hat) = 0.15 r_hat (eq. 12).
Smaller r is better; r lies in [0, 1].

``act`` draws a(k) and remembers x, mu, a, sigma and r_hat; ``update`` receives r(k+1) and
applies

* eqs. (2)-(4), the actor:  dW = alpha (r_hat(k) - r(k+1)) (a(k) - mu(k)) / sigma(k) · dmu/dW,
  backpropagated through the actor with ``jax.vjp`` (one cotangent per output);
* eqs. (6)-(8), the critic: dV(k) = beta (r(k+1) - r_hat(k)) dr_hat/dV + lambda dV(k-1).

Every constant is a field of ``SRVConfig`` with the paper's value as default. The unit is
generic in the input and output sizes, so the same code serves Sec. 4's force learner (6 inputs,
hidden (12, 12), outputs ±6 / ±3 N·m) and Sec. 5's compensator (hidden (10,), one output).

Both networks compute their layers with ``networks.summed_affine`` (x @ w + b as a product and
a sum, which XLA fuses with the activations): the paper's arithmetic, about 1.5x faster.

``null_control=True`` gives the control learner of the evaluation protocol
(docs/paper-readings.md, "Evaluation protocol"): the actor
step has exactly the learner's size but a random sign drawn every update.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learn.networks import MLPParams, bipolar, init_mlp, mlp, summed_affine


class SRVConfig(NamedTuple):
    """Constants of the SRV unit (static: a change recompiles)."""

    n_inputs: int = 6  #: [-] paper Sec. 3: eF, eV, theta1, theta2, dtheta1, dtheta2
    action_scale: tuple[float, ...] = (6.0, 3.0)  #: [N·m] output bounds, eqs. (10)-(11)
    hidden: tuple[int, ...] = (12, 12)  #: [-] hidden layer sizes, Fig. 3
    alpha: float = 0.01  #: [-] actor learning rate, eq. (3)
    beta: float = 0.01  #: [-] critic learning rate, eq. (8)
    momentum: float = 0.5  #: [-] critic momentum lambda, eq. (8)
    sigma_scale: float = 0.15  #: [-] eq. (12): sigma = sigma_scale · r_hat
    sigma_floor: float = (
        1e-6  #: [N·m] guards the division in eq. (4) when r_hat -> 0 (not in paper)
    )
    init_range: float = 0.5  #: [-] initial weights uniform in ±init_range
    null_control: bool = False  #: random-sign actor steps of the learner's size


class SRVState(NamedTuple):
    actor: MLPParams  #: W of eq. (1)
    critic: MLPParams  #: V of eq. (5)
    critic_step: MLPParams  #: dV(k-1), the momentum buffer of eq. (8)
    x: Array  #: x(k), the input of the last ``act``
    mu: Array  #: mu(k)
    action: Array  #: a(k)
    sigma: Array  #: sigma(k)
    r_hat: Array  #: r_hat(k)


def _n_outputs(config: SRVConfig) -> int:
    return len(config.action_scale)


def actor_mean(config: SRVConfig, actor: MLPParams, x: Array) -> Array:
    """Eqs. (1), (9)-(11): mu = N_c[W, x], hidden eq. (9), outputs eq. (10)/(11)."""
    scale = jnp.asarray(config.action_scale)
    return mlp(actor, x, output=lambda z: bipolar(z, scale), affine=summed_affine)


def critic_value(critic: MLPParams, x: Array) -> Array:
    """Eq. (5): r_hat = N_e[V, x] in (0, 1) (sigmoid output; docs/paper-readings.md,
    "Section 3 learner")."""
    return mlp(critic, x, output=jax.nn.sigmoid, affine=summed_affine)[..., 0]


def init(config: SRVConfig, key: Array) -> SRVState:
    """Fresh networks from ``key``; zero momentum; an empty last step."""
    k_actor, k_critic = jax.random.split(key)
    sizes = (config.n_inputs, *config.hidden)
    actor = init_mlp(k_actor, (*sizes, _n_outputs(config)), config.init_range)
    critic = init_mlp(k_critic, (*sizes, 1), config.init_range)
    return from_weights(config, actor, critic, jax.tree.map(jnp.zeros_like, critic))


def from_weights(
    config: SRVConfig, actor: MLPParams, critic: MLPParams, critic_step: MLPParams
) -> SRVState:
    """A state holding these weights and momentum (the last-step fields are set by ``act``)."""
    zeros_out = jnp.zeros(_n_outputs(config))
    return SRVState(
        actor=actor,
        critic=critic,
        critic_step=critic_step,
        x=jnp.zeros(config.n_inputs),
        mu=zeros_out,
        action=zeros_out,
        sigma=jnp.zeros(()),
        r_hat=jnp.zeros(()),
    )


def act(config: SRVConfig, state: SRVState, x: Array, key: Array) -> tuple[Array, SRVState]:
    """Draw a(k) ~ N(mu(k), sigma(k)), clipped to the output range; remember the step."""
    noise = jax.random.normal(key, (_n_outputs(config),), jnp.result_type(float))
    return act_with_noise(config, state, x, noise)


def act_with_noise(
    config: SRVConfig, state: SRVState, x: Array, noise: Array
) -> tuple[Array, SRVState]:
    """``act`` with the standard-normal draw given: a(k) = clip(mu + sigma · noise).

    Lets a training loop draw a whole chunk of noise in one operation instead of one per step.
    """
    mu = actor_mean(config, state.actor, x)
    r_hat = critic_value(state.critic, x)
    sigma = jnp.maximum(config.sigma_scale * r_hat, config.sigma_floor)
    scale = jnp.asarray(config.action_scale)
    action = jnp.clip(mu + sigma * noise.astype(mu.dtype), -scale, scale)
    return action, state._replace(x=x, mu=mu, action=action, sigma=sigma, r_hat=r_hat)


def counter_draw(config: SRVConfig, key: Array, n: Array) -> tuple[Array, Array]:
    """Period ``n`` of the counter-based random stream ``key``: the exploration noise ~ N(0, 1)
    per output, and the null control's ±1 sign. Training and the real-time learner share it."""
    k_noise, k_sign = jax.random.split(jax.random.fold_in(key, n))
    noise = jax.random.normal(k_noise, (_n_outputs(config),), jnp.result_type(float))
    return noise, jnp.where(jax.random.bernoulli(k_sign), 1.0, -1.0)


def act_deterministic(config: SRVConfig, state: SRVState, x: Array) -> Array:
    """The mean action mu(x): evaluation after learning (no exploration)."""
    return actor_mean(config, state.actor, x)


def update(config: SRVConfig, state: SRVState, r_next: Array, key: Array | None = None) -> SRVState:
    """Learn from r(k+1) for the step remembered by the last ``act`` (eqs. 2-4, 6-8).

    ``key`` is used only by the null control (the random sign).
    """
    sign = None
    if config.null_control:
        if key is None:
            raise ValueError("key: the null control needs a key for its random sign")
        sign = jnp.where(jax.random.bernoulli(key), 1.0, -1.0)
    return update_with_sign(config, state, r_next, sign)


def update_with_sign(
    config: SRVConfig, state: SRVState, r_next: Array, sign: Array | None = None
) -> SRVState:
    """``update`` with the null control's random sign (±1) given; ignored by the learner."""
    r_next = jnp.asarray(r_next)
    # Eq. (4): the estimate of -dr/dmu (a step along it lowers r); eq. (3) scales it by alpha.
    search = (state.r_hat - r_next) * (state.action - state.mu) / state.sigma
    if config.null_control:
        if sign is None:
            raise ValueError("sign: the null control needs its random sign")
        search = search * sign
    _, actor_vjp = jax.vjp(lambda w: actor_mean(config, w, state.x), state.actor)
    (actor_grad,) = actor_vjp(config.alpha * search)
    actor = jax.tree.map(jnp.add, state.actor, actor_grad)

    # Eq. (8): LMS toward r(k+1) with momentum.
    _, critic_vjp = jax.vjp(lambda v: critic_value(v, state.x), state.critic)
    (critic_grad,) = critic_vjp(config.beta * (r_next - state.r_hat))
    critic_step = jax.tree.map(lambda g, d: g + config.momentum * d, critic_grad, state.critic_step)
    critic = jax.tree.map(jnp.add, state.critic, critic_step)
    return state._replace(actor=actor, critic=critic, critic_step=critic_step)
