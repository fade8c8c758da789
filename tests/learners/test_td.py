"""The TD actor-critic: the critic's fixed point on a chain, the actor's direction, guards."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.learn import td

GAMMA = 0.9
COSTS = np.array([0.1, 0.3, 0.5, 0.2, 0.4])


def true_values(costs: np.ndarray, gamma: float) -> np.ndarray:
    """V_i = (1 - gamma) sum_k gamma^k c_{(i + k) mod n}: solve V = (1 - gamma) c + gamma P V."""
    n = len(costs)
    shift = np.roll(np.eye(n), 1, axis=1)  # state i goes to i + 1
    return np.linalg.solve(np.eye(n) - gamma * shift, (1 - gamma) * costs)


def _chain_critic(lam: float, sweeps: int = 3000) -> np.ndarray:
    cfg = td.TDConfig(
        n_inputs=5, action_scale=(1.0,), hidden=8, gamma=GAMMA, lam=lam, alpha=0.0, beta=0.05
    )
    state = td.init(cfg, jax.random.key(0))
    eye = jnp.eye(5)

    def visit(state, i):
        state = state._replace(x=eye[i], mu=jnp.zeros(1), action=jnp.zeros(1), sigma=jnp.ones(1))
        nxt = (i + 1) % 5
        state = td.update(
            cfg,
            state,
            jnp.asarray(COSTS)[i],
            eye[nxt],
            jnp.array(False),
            jnp.array(False),
            jax.random.key(1),
        )
        return state, None

    order = jnp.tile(jnp.arange(5), sweeps)
    state, _ = jax.jit(lambda s: jax.lax.scan(visit, s, order))(state)
    return np.asarray(td.value(state.critic, eye))


@pytest.mark.precision
def test_td0_critic_converges_to_the_true_value_of_the_chain():
    np.testing.assert_allclose(_chain_critic(0.0), true_values(COSTS, GAMMA), atol=0.01)


@pytest.mark.precision
def test_td_lambda_critic_converges_to_the_same_values():
    np.testing.assert_allclose(_chain_critic(0.7), true_values(COSTS, GAMMA), atol=0.015)


@pytest.mark.precision
def test_failure_counts_as_cost_one_forever():
    """A state that always fails with cost c has V = (1 - gamma) c + gamma."""
    cfg = td.TDConfig(n_inputs=1, action_scale=(1.0,), hidden=4, gamma=GAMMA, lam=0.0, beta=0.05)
    state = td.init(cfg, jax.random.key(0))
    x = jnp.ones(1)

    def visit(s, _):
        s = s._replace(x=x, mu=jnp.zeros(1), action=jnp.zeros(1), sigma=jnp.ones(1))
        return td.update(
            cfg, s, jnp.array(0.2), x, jnp.array(True), jnp.array(True), jax.random.key(0)
        ), None

    state, _ = jax.lax.scan(visit, state, None, length=4000)
    np.testing.assert_allclose(td.value(state.critic, x), (1 - GAMMA) * 0.2 + GAMMA, atol=0.01)


def _one_step(cost: float) -> tuple[float, float, float]:
    cfg = td.TDConfig(n_inputs=3, action_scale=(1.0,), hidden=4, alpha=0.05)
    state = td.init(cfg, jax.random.key(3))
    x = jnp.array([0.2, -0.4, 0.7])
    action, state = td.act(cfg, state, x, jax.random.key(4))
    mu_before = float(state.mu[0])
    v = float(td.value(state.critic, x))
    new = td.update(
        cfg, state, jnp.array(cost), x, jnp.array(False), jnp.array(False), jax.random.key(5)
    )
    mu_after = float(td.policy_mean(cfg, new.actor, x)[0])
    del v
    return float(action[0]), mu_before, mu_after


@pytest.mark.precision
def test_actor_moves_toward_a_better_than_expected_action():
    a, before, after = _one_step(cost=0.0)  # d < 0: cheaper than the critic predicted
    assert np.sign(after - before) == np.sign(a - before) and after != before


@pytest.mark.precision
def test_actor_moves_away_from_a_worse_than_expected_action():
    a, before, after = _one_step(cost=1.0)  # d > 0
    assert np.sign(after - before) == -np.sign(a - before)


def test_outputs_start_at_zero_and_stay_bounded():
    cfg = td.TDConfig(n_inputs=4, action_scale=(1.0, 0.5))
    state = td.init(cfg, jax.random.key(0))
    x = jax.random.normal(jax.random.key(1), (100, 4)) * 10
    np.testing.assert_array_equal(td.policy_mean(cfg, state.actor, x), 0.0)
    big = jax.tree.map(lambda w: w + 100.0, state.actor)
    assert np.all(np.abs(td.policy_mean(cfg, big, x)) <= np.array([1.0, 0.5]))


def test_non_finite_update_is_dropped():
    cfg = td.TDConfig(n_inputs=2, action_scale=(1.0,), hidden=3)
    state = td.init(cfg, jax.random.key(0))
    _, state = td.act(cfg, state, jnp.ones(2), jax.random.key(1))
    new = td.update(
        cfg,
        state,
        jnp.array(jnp.nan),
        jnp.ones(2),
        jnp.array(False),
        jnp.array(False),
        jax.random.key(2),
    )
    for a, b in zip(jax.tree.leaves(new.actor), jax.tree.leaves(state.actor), strict=True):
        np.testing.assert_array_equal(a, b)


def test_annealing_shrinks_exploration_with_successes():
    cfg = td.TDConfig(n_inputs=2, action_scale=(1.0,), anneal_depth=0.9, anneal_rate=1.0)
    state = td.init(cfg, jax.random.key(0))
    _, fresh = td.act(cfg, state, jnp.ones(2), jax.random.key(1))
    learned = td.end_trial(cfg, state, jnp.array(True))
    _, annealed = td.act(cfg, learned, jnp.ones(2), jax.random.key(1))
    np.testing.assert_allclose(annealed.sigma, 0.1 * fresh.sigma, rtol=1e-5)
