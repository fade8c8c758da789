"""The SRV unit (paper Sec. 3): hand-computed update, search direction, critic, determinism."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.learn import srv
from armrl.learn.networks import bipolar, paper_sigmoid

TINY = srv.SRVConfig(n_inputs=1, action_scale=(3.0,), hidden=(1,), alpha=0.1, beta=0.2)
TOL = dict(rtol=1e-10, atol=1e-12) if X64 else dict(rtol=2e-5, atol=1e-6)


def _sig(z):
    return 1.0 / (1.0 + np.exp(-z))


def _tiny_state(w1, b1, w2, b2, v1, c1, v2, c2):
    net = lambda a, b, c, d: (  # noqa: E731
        (jnp.array([[a]]), jnp.array([b])),
        (jnp.array([[c]]), jnp.array([d])),
    )
    state = srv.init(TINY, jax.random.key(0))
    return state._replace(actor=net(w1, b1, w2, b2), critic=net(v1, c1, v2, c2))


@pytest.mark.precision
def test_activations_match_equations():
    x = np.linspace(-3, 3, 13)
    np.testing.assert_allclose(paper_sigmoid(x), 1.0 / (1.0 + np.exp(-2.0 * x)), rtol=1e-6)
    np.testing.assert_allclose(bipolar(x, 6.0), (1.0 - 2.0 / (1.0 + np.exp(-x))) * 6.0, atol=1e-6)


@pytest.mark.precision
def test_update_matches_hand_computation():
    """Eqs. (3)-(4) and (8) by the chain rule, written out in numpy for a 1-1-1 network."""
    w1, b1, w2, b2 = 0.3, -0.2, 0.7, 0.1
    v1, c1, v2, c2 = -0.4, 0.25, 0.6, -0.3
    x, r_next, prev_step = 0.8, 0.2, 0.05
    state = _tiny_state(w1, b1, w2, b2, v1, c1, v2, c2)
    state = state._replace(
        critic_step=jax.tree.map(lambda p: jnp.full_like(p, prev_step), state.critic)
    )
    _, state = srv.act(TINY, state, jnp.array([x]), jax.random.key(7))
    a, mu, sigma, r_hat = (
        float(np.asarray(v).ravel()[0]) for v in (state.action, state.mu, state.sigma, state.r_hat)
    )

    # Forward pass by hand.
    h = _sig(2 * (x * w1 + b1))
    z = h * w2 + b2
    assert mu == pytest.approx((1 - 2 * _sig(z)) * 3.0, rel=1e-6)
    g = _sig(2 * (x * v1 + c1))
    assert r_hat == pytest.approx(_sig(g * v2 + c2), rel=1e-6)
    assert sigma == pytest.approx(0.15 * r_hat, rel=1e-6)

    # Actor: dW = alpha (r_hat - r) (a - mu) / sigma * dmu/dW.
    dmu_dz = -2 * _sig(z) * (1 - _sig(z)) * 3.0
    dmu_dpre = dmu_dz * w2 * 2 * h * (1 - h)
    grads = {"w1": dmu_dpre * x, "b1": dmu_dpre, "w2": dmu_dz * h, "b2": dmu_dz}
    e = 0.1 * (r_hat - r_next) * (a - mu) / sigma
    # Critic: dV = beta (r - r_hat) dr_hat/dV + lambda dV(k-1).
    dr_dz = r_hat * (1 - r_hat)
    dr_dpre = dr_dz * v2 * 2 * g * (1 - g)
    cgrads = {"w1": dr_dpre * x, "b1": dr_dpre, "w2": dr_dz * g, "b2": dr_dz}
    d = 0.2 * (r_next - r_hat)

    new = srv.update(TINY, state, jnp.array(r_next))
    (nw1, nb1), (nw2, nb2) = new.actor
    got = {"w1": nw1[0, 0], "b1": nb1[0], "w2": nw2[0, 0], "b2": nb2[0]}
    start = {"w1": w1, "b1": b1, "w2": w2, "b2": b2}
    for name in got:
        np.testing.assert_allclose(float(got[name]) - start[name], e * grads[name], **TOL)
    (cw1, cb1), (cw2, cb2) = new.critic
    cgot = {"w1": cw1[0, 0], "b1": cb1[0], "w2": cw2[0, 0], "b2": cb2[0]}
    cstart = {"w1": v1, "b1": c1, "w2": v2, "b2": c2}
    for name in cgot:
        expected = d * cgrads[name] + 0.5 * prev_step
        np.testing.assert_allclose(float(cgot[name]) - cstart[name], expected, **TOL)


@pytest.mark.precision
@pytest.mark.parametrize("better", [True, False])
def test_mu_moves_toward_action_when_better_and_away_when_worse(better):
    config = srv.SRVConfig(alpha=0.01)
    x = jnp.linspace(-0.5, 0.5, 6)
    for seed in range(5):
        state = srv.init(config, jax.random.key(seed))
        _, state = srv.act(config, state, x, jax.random.key(100 + seed))
        r_next = state.r_hat - 0.1 if better else state.r_hat + 0.1
        new = srv.update(config, state, r_next)
        moved = srv.actor_mean(config, new.actor, x) - state.mu
        alignment = float(jnp.sum(moved * (state.action - state.mu)))
        assert alignment > 0 if better else alignment < 0


@pytest.mark.precision
def test_critic_converges_on_fixed_target():
    config = srv.SRVConfig(beta=0.05)
    state = srv.init(config, jax.random.key(1))
    x = jnp.array([0.2, -0.1, 0.7, -0.7, 0.0, 0.3])

    def body(s, k):
        _, s = srv.act(config, s, x, k)
        return srv.update(config, s, jnp.array(0.3)), None

    state, _ = jax.lax.scan(body, state, jax.random.split(jax.random.key(2), 3000))
    assert float(srv.critic_value(state.critic, x)) == pytest.approx(0.3, abs=1e-3)


def _run(config, key, steps=200):
    """A toy task: r = |a - 1| / 6 clipped, same input each step."""
    k_init, k_run = jax.random.split(key)
    state = srv.init(config, k_init)
    x = jnp.full(config.n_inputs, 0.1)

    def body(s, k):
        k_act, k_sign = jax.random.split(k)
        a, s = srv.act(config, s, x, k_act)
        r = jnp.clip(jnp.mean(jnp.abs(a - 1.0)) / 6.0, 0.0, 1.0)
        return srv.update(config, s, r, k_sign), r

    return jax.lax.scan(body, state, jax.random.split(k_run, steps))


def test_same_seed_same_numbers_and_jit_vmap_equal_plain():
    config = srv.SRVConfig()
    a_state, a_r = _run(config, jax.random.key(5))
    b_state, b_r = _run(config, jax.random.key(5))
    jax.tree.map(np.testing.assert_array_equal, (a_state, a_r), (b_state, b_r))
    c_state, _ = _run(config, jax.random.key(6))
    assert not np.allclose(a_state.actor[0][0], c_state.actor[0][0])
    jitted = jax.jit(lambda k: _run(config, k))
    keys = jax.random.split(jax.random.key(9), 3)
    batched = jax.vmap(lambda k: _run(config, k))(keys)
    for i in range(3):
        plain = _run(config, keys[i])
        jax.tree.map(
            lambda u, v, i=i: np.testing.assert_allclose(u[i], v, rtol=1e-5, atol=1e-6),
            batched,
            plain,
        )
        jax.tree.map(
            lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-5, atol=1e-6),
            jitted(keys[i]),
            plain,
        )


def test_null_control_steps_have_the_learners_size():
    learner = srv.SRVConfig()
    null = learner._replace(null_control=True)
    state = srv.init(learner, jax.random.key(3))
    x = jnp.linspace(-1, 1, 6)
    _, state = srv.act(learner, state, x, jax.random.key(4))
    r_next = state.r_hat - 0.05
    real = srv.update(learner, state, r_next)
    signs = []
    for i in range(20):
        fake = srv.update(null, state, r_next, jax.random.key(i))
        d_real = jax.tree.map(jnp.subtract, real.actor, state.actor)
        d_fake = jax.tree.map(jnp.subtract, fake.actor, state.actor)
        norm = lambda t: float(jnp.sqrt(sum(jnp.sum(v**2) for v in jax.tree.leaves(t))))  # noqa: E731
        assert norm(d_fake) == pytest.approx(norm(d_real), rel=1e-5)
        signs.append(
            np.sign(
                float(jax.tree.leaves(d_fake)[0].ravel()[0] / jax.tree.leaves(d_real)[0].ravel()[0])
            )
        )
    assert {-1.0, 1.0} <= set(signs)
    with pytest.raises(ValueError, match="key"):
        srv.update(null, state, r_next)


def test_generic_sizes_section5_compensator():
    config = srv.SRVConfig(n_inputs=6, action_scale=(15.0,), hidden=(10,))
    state = srv.init(config, jax.random.key(0))
    a, state = srv.act(config, state, jnp.zeros(6), jax.random.key(1))
    assert a.shape == (1,) and abs(float(a[0])) <= 15.0
    assert len(state.actor) == 2 and state.actor[0][0].shape == (6, 10)
