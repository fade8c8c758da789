"""The agent interface and the Fig. 8 hybrid (controller + learner)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armrl import agents
from armrl.control import pid
from armrl.learn import srv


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
        learn=lambda state, reward, key: state + reward,
    )
    agent = agents.hybrid(_p_controller(2.0), echo, features, ())
    state = agent.init(jax.random.key(0))
    a1, state = agent.act(state, jnp.asarray(1.0), jax.random.key(1), True)
    a2, state = agent.act(state, jnp.asarray(3.0), jax.random.key(2), True)
    assert float(a1) == 2.0 + 10.0 and float(a2) == 6.0 + 30.0
    assert [float(u) for u in seen] == [0.0, 2.0]  # the controller's previous action
    assert float(state.controller) == 2.0  # the controller's own state advanced twice
    state = agent.learn(state, jnp.asarray(0.25), jax.random.key(3))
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
