"""PPO (armrl.learn.ppo): GAE against a hand computation, the bootstrap rules, the update."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.learn import ppo, td

CFG = ppo.PPOConfig(n_inputs=3, n_actions=2, hidden=(8,), gamma=0.9, gae_lambda=0.8)
#: The update compiled, as the training loop runs it (op by op it dispatches hundreds of small
#: programs, each compiled on first use).
update = jax.jit(ppo.update, static_argnums=0)


def _rollout(T=6, E=2, seed=0):
    rng = np.random.default_rng(seed)
    f = lambda *s: jnp.asarray(rng.normal(size=s), jnp.float32)  # noqa: E731
    terminated = np.zeros((T, E), bool)
    done = np.zeros((T, E), bool)
    terminated[2, 0] = done[2, 0] = True  # a failure
    done[4, 1] = True  # a trial cut at its full length
    return ppo.Transition(
        f(T, E, 3), f(T, E, 2), f(T, E), f(T, E), f(T, E), jnp.asarray(terminated),
        jnp.asarray(done), f(T, E, 3),
    )  # fmt: skip


@pytest.mark.precision
def test_gae_is_the_backward_recursion_with_its_bootstrap_rules():
    state = ppo.init(CFG, jax.random.key(0))
    r = _rollout()
    adv, ret = ppo.advantages(CFG, state.params, r)
    v_next = np.asarray(ppo.value(state.params.critic, r.final_obs))
    rew, val = np.asarray(r.reward), np.asarray(r.value)
    term, done = np.asarray(r.terminated), np.asarray(r.done)
    expected = np.zeros_like(rew)
    for e in range(rew.shape[1]):
        a = 0.0
        for t in reversed(range(rew.shape[0])):
            # a failure: no value after it; a time-out: V(x') of the last state
            delta = rew[t, e] + CFG.gamma * v_next[t, e] * (not term[t, e]) - val[t, e]
            a = delta + CFG.gamma * CFG.gae_lambda * (not done[t, e]) * a
            expected[t, e] = a
    np.testing.assert_allclose(np.asarray(adv), expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(ret), expected + val, rtol=1e-5, atol=1e-6)


def test_the_mean_is_the_td_actors_with_unit_scale():
    state = ppo.init(CFG, jax.random.key(1))
    x = jnp.asarray([[0.3, -1.0, 2.0], [0.0, 0.5, -0.2]])
    config = td.TDConfig(action_scale=(1.0, 1.0))
    np.testing.assert_array_equal(
        np.asarray(ppo.policy_mean(state.params.actor, x)),
        np.asarray(td.policy_mean(config, state.params.actor, x)),
    )
    a, _, _ = ppo.act(CFG, state, x[0], jax.random.key(2), explore=False)
    np.testing.assert_array_equal(
        np.asarray(a), np.asarray(ppo.policy_mean(state.params.actor, x[0]))
    )


def test_log_prob_is_the_gaussian_density():
    state = ppo.init(CFG._replace(log_std_init=-0.5), jax.random.key(3))
    x = jnp.asarray([0.1, 0.2, 0.3])
    a, log_prob, _ = ppo.act(CFG, state, x, jax.random.key(4))
    mu = np.asarray(ppo.policy_mean(state.params.actor, x))
    std = np.exp(-0.5)
    expected = np.sum(-0.5 * ((np.asarray(a) - mu) / std) ** 2 - np.log(std * np.sqrt(2 * np.pi)))
    assert float(log_prob) == pytest.approx(expected, rel=1e-5)


def test_an_update_raises_the_probability_of_better_than_expected_actions():
    config = CFG._replace(minibatches=2, epochs=4, learning_rate=1e-2)
    state = ppo.init(config, jax.random.key(5))
    T, E = 8, 2
    x = jnp.tile(jnp.asarray([0.5, -0.5, 0.2]), (T, E, 1))
    a, log_prob, v = jax.vmap(jax.vmap(lambda xi, k: ppo.act(config, state, xi, k)))(
        x, jax.random.split(jax.random.key(6), T * E).reshape(T, E)
    )
    # reward the actions whose first component is above the mean, each step a trial of its own
    mu = ppo.policy_mean(state.params.actor, x[0, 0])
    reward = jnp.where(a[..., 0] > mu[0], 1.0, -1.0)
    ones = jnp.ones((T, E), bool)
    rollout = ppo.Transition(x, a, log_prob, v, reward, ones, ones, x)
    new, parts = update(config, state, rollout, jax.random.key(7))
    assert float(ppo.policy_mean(new.params.actor, x[0, 0])[0]) > float(mu[0])
    assert int(new.updates) == 1 and np.all(np.isfinite(np.asarray(parts)))
    again, _ = update(config, state, rollout, jax.random.key(7))  # same key, same numbers
    jax.tree.map(np.testing.assert_array_equal, again.params, new.params)


def test_the_null_controls_policy_steps_are_the_learners_with_a_random_sign():
    """One minibatch step: the null control's critic step is the learner's, its actor and
    log-std steps the learner's times one sign s = +-1; over eight keys both signs occur."""
    config = CFG._replace(epochs=1, minibatches=1, learning_rate=1e-2)
    null = config._replace(null_control=True)
    state = ppo.init(config, jax.random.key(3))
    rollout = _rollout(seed=4)
    signs = set()
    for k in range(8):
        key = jax.random.key(10 + k)
        learned, _ = update(config, state, rollout, key)
        moved, _ = update(null, state, rollout, key)
        jax.tree.map(np.testing.assert_array_equal, moved.params.critic, learned.params.critic)
        steps = [
            jax.tree.map(lambda new, old: np.asarray(new) - np.asarray(old), p, state.params)
            for p in (learned.params, moved.params)
        ]
        leaves = [np.concatenate([np.ravel(w) for w in jax.tree.leaves((s.actor, s.log_std))])
                  for s in steps]  # fmt: skip
        sign = np.sign(leaves[1] @ leaves[0])
        np.testing.assert_allclose(leaves[1], sign * leaves[0], rtol=1e-4, atol=1e-7)
        assert np.linalg.norm(leaves[0]) > 0
        signs.add(float(sign))
    assert signs == {-1.0, 1.0}


@pytest.mark.parametrize(("n_in", "n_out"), [(12, 64), (64, 64), (64, 2)])
def test_the_ordered_orthogonal_init_is_jaxs_orthogonal_initializer(n_in, n_out):
    """``ppo._orthogonal`` (the draw times the ordering factor, exactly 1) gives
    ``jax.nn.initializers.orthogonal``'s weights bit for bit, also with the factor computed
    from finite weights."""
    key = jax.random.key(7)
    expected = jax.nn.initializers.orthogonal(2.0)(key, (n_in, n_out), jnp.result_type(float))
    one = 1.0 + 0.0 * jnp.sum(jnp.linspace(-3.0, 3.0, 50))
    for factor in (jnp.asarray(1.0), one):
        got = jax.jit(lambda k, f: ppo._orthogonal(k, n_in, n_out, 2.0, f))(key, factor)
        np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))


@pytest.mark.parametrize("n", [3, 2048, pytest.param(65536, marks=pytest.mark.slow)])
def test_the_permutation_is_jaxs(n):
    """``ppo.permutation`` against ``jax.random.permutation`` (the independent implementation
    it replaces): the same integers for every key, at the sizes where its packing is tight
    (2,048 = 2^11, 65,536 = 2^16, the largest it packs)."""
    keys = jax.random.split(jax.random.key(n), 4)
    ours = jax.jit(jax.vmap(lambda k: ppo.permutation(k, n)))(keys)
    theirs = jax.jit(jax.vmap(lambda k: jax.random.permutation(k, n)))(keys)
    assert ours.dtype == theirs.dtype
    np.testing.assert_array_equal(np.asarray(ours), np.asarray(theirs))


def test_the_linear_decay_steps_adam_by_lr_times_the_fraction_left():
    """Closed form: under a constant gradient g Adam's bias-corrected step is
    lr_k g / (|g| + eps) (eps = 1e-5: the rtol), so its size is lr_k; with ``decay_updates`` = 2,
    1 epoch of 2 minibatches, lr_k is lr (1 - k / 4) for the steps k = 0..3, then 0. Without
    it every step is lr."""
    lr = 1e-2
    params = {"w": jnp.zeros(3)}
    grads = {"w": jnp.asarray([1.0, -2.0, 0.5])}
    for decay, expected in ((2, [lr * (1 - k / 4) for k in range(4)] + [0.0, 0.0]), (0, [lr] * 6)):
        config = CFG._replace(learning_rate=lr, epochs=1, minibatches=2, decay_updates=decay)
        opt = ppo.optimizer(config)
        state = opt.init(params)
        sizes = []
        for _ in range(6):
            step, state = opt.update(grads, state, params)
            sizes.append(np.abs(np.asarray(step["w"])))
        for k, (size, want) in enumerate(zip(sizes, expected, strict=True)):
            np.testing.assert_allclose(size, want, rtol=1e-3, atol=1e-9, err_msg=f"step {k}")
