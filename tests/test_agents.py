"""The agent interface and the Fig. 8 hybrid (controller + learner)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armrl import agents
from armrl.control import pid
from armrl.learn import srv, td


def _p_controller(gain):
    return agents.controller(lambda: jnp.zeros(()), lambda s, obs: (gain * obs, s + 1.0))


def test_hybrid_adds_actions_and_feeds_the_previous_controller_action():
    seen = []

    def features(obs, u_prev):
        seen.append(u_prev)
        return obs

    echo = agents.Agent(
        init=lambda key: jnp.zeros(()),
        act=lambda state, x, key, explore: (10.0 * x, state),
        update=lambda state, outcome, key: state + outcome.cost,
    )
    agent = agents.hybrid(_p_controller(2.0), echo, features, ())
    state = agent.init(jax.random.key(0))
    a1, state = agent.act(state, jnp.asarray(1.0), jax.random.key(1), True)
    a2, state = agent.act(state, jnp.asarray(3.0), jax.random.key(2), True)
    assert float(a1) == 2.0 + 10.0 and float(a2) == 6.0 + 30.0
    assert [float(u) for u in seen] == [0.0, 2.0]  # the controller's previous action
    assert float(state.controller) == 2.0  # the controller's own state advanced twice
    state = agent.update(state, agents.Outcome(jnp.asarray(0.25)), jax.random.key(3))
    assert float(state.learner) == 0.25 and float(state.controller) == 2.0


def test_hybrid_with_a_silent_learner_is_the_controller():
    params = pid.IncrementalPID(3.0, 0.005, 1.5)
    ctrl = agents.controller(
        lambda: pid.incremental_init((1,)), lambda s, e: pid.incremental_update(params, s, e)
    )
    config = srv.SRVConfig(n_inputs=2, action_scale=(3.0,), hidden=(4,))
    silent = srv.init(config, jax.random.key(0))
    silent = silent._replace(actor=jax.tree.map(jnp.zeros_like, silent.actor))
    learner = agents.srv_agent(config, initial=silent)
    agent = agents.hybrid(ctrl, learner, lambda e, u: jnp.concatenate([e, u]), (1,))
    h_state, c_state = agent.init(jax.random.key(1)), ctrl.init(jax.random.key(1))
    for k, e in enumerate(np.linspace(-2, 2, 9)):
        e = jnp.array([e])
        a, h_state = agent.act(h_state, e, jax.random.key(k), False)
        u, c_state = ctrl.act(c_state, e, jax.random.key(k), False)
        np.testing.assert_allclose(a, u, atol=1e-6)  # zero actor weights: mu = 0 exactly


def test_srv_agent_explore_flag():
    config = srv.SRVConfig(n_inputs=3, action_scale=(1.0,), hidden=(5,))
    agent = agents.srv_agent(config)
    state = agent.init(jax.random.key(0))
    x = jnp.array([0.1, -0.2, 0.3])
    mean, _ = agent.act(state, x, jax.random.key(1), False)
    np.testing.assert_allclose(mean, srv.actor_mean(config, state.actor, x))
    noisy = [float(agent.act(state, x, jax.random.key(i), True)[0][0]) for i in range(20)]
    assert np.std(noisy) > 0


def test_srv_stream_agent_is_the_srv_agent_on_the_counter_stream():
    """The stream agent given srv.counter_draw's noise and sign takes the same steps as the
    keyed agent given the keys that draw them (counter_draw: split(fold_in(key, n)))."""
    config = srv.SRVConfig(n_inputs=3, action_scale=(1.0,), hidden=(5,), null_control=True)
    keyed, stream = agents.srv_agent(config), agents.srv_stream_agent(config)
    a = b = keyed.init(jax.random.key(0))
    key = jax.random.key(7)
    for n in range(3):
        x = jnp.array([0.1, -0.2, 0.3]) * (n + 1)
        k_noise, k_sign = jax.random.split(jax.random.fold_in(key, n))
        noise, sign = srv.counter_draw(config, key, jnp.uint32(n))
        u_a, a = keyed.act(a, x, k_noise, True)
        u_b, b = stream.act(b, x, noise, True)
        a = keyed.update(a, agents.Outcome(jnp.asarray(0.3)), k_sign)
        b = stream.update(b, agents.Outcome(jnp.asarray(0.3)), sign)
        np.testing.assert_array_equal(u_a, u_b)
    for wa, wb in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(wa, wb)


def test_td_agent_bootstraps_from_the_outcome():
    config = td.TDConfig(n_inputs=2, action_scale=(1.0,))
    agent = agents.td_agent(config)
    state = agent.init(jax.random.key(0))
    x, x_next = jnp.array([0.2, -0.1]), jnp.array([0.3, 0.0])
    u, acted = agent.act(state, x, jax.random.key(1), True)
    want_u, want = td.act(config, state, x, jax.random.key(1))
    np.testing.assert_array_equal(u, want_u)
    outcome = agents.Outcome(jnp.asarray(0.5), x_next, jnp.bool_(False), jnp.bool_(True))
    got = agent.update(acted, outcome, jax.random.key(2))
    want = td.update(
        config, want, 0.5, x_next, jnp.bool_(False), jnp.bool_(True), jax.random.key(2)
    )
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_array_equal(a, b)
    # An update at another next observation learns something else: the outcome is read.
    other = agent.update(acted, outcome._replace(obs=-x_next), jax.random.key(2))
    assert not all(
        np.array_equal(a, b)
        for a, b in zip(jax.tree.leaves(other.critic), jax.tree.leaves(got.critic), strict=True)
    )
