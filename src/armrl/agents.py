"""The agent interface, and the hybrid of Fig. 8: a conventional controller plus a learner.

An agent is three pure functions over an explicit state pytree, keys passed in:

* ``init(key) -> state``
* ``act(state, obs, key, explore) -> (action, state)``; ``explore=False`` is the deterministic
  evaluation (no exploration noise);
* ``learn(state, reward, key) -> state``, the reinforcement of the last ``act``.

A controller is an agent that never learns. ``hybrid(controller, learner, features)`` composes
the two the way ``optax.chain`` composes transformations: the result is again an agent, its
action the controller's plus the learner's, its state the pair. The learner sees
``features(obs, previous controller action)``: in the paper's Fig. 8 the compensator gets the
errors e(k), e(k-1), e(k-2), the PID output u(k-1), theta and dtheta, so that it can estimate
what the PID is doing and compensate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learn import srv


class Agent(NamedTuple):
    init: Callable[[Array], Any]
    act: Callable[[Any, Any, Array, bool], tuple[Array, Any]]
    learn: Callable[[Any, Array, Array], Any]


def controller(init: Callable[[], Any], update: Callable[[Any, Any], tuple[Array, Any]]) -> Agent:
    """An agent from a controller's ``init() -> state`` and ``update(state, obs) -> (u, state)``."""
    return Agent(
        init=lambda key: init(),
        act=lambda state, obs, key, explore: update(state, obs),
        learn=lambda state, reward, key: state,
    )


def srv_agent(config: srv.SRVConfig, initial: srv.SRVState | None = None) -> Agent:
    """The SRV unit (eqs. 1-12) as an agent; ``initial`` overrides ``init``'s fresh weights."""

    def act(state: srv.SRVState, x: Array, key: Array, explore: bool):
        if explore:
            return srv.act(config, state, x, key)
        return srv.act_deterministic(config, state, x), state

    return Agent(
        init=(lambda key: initial) if initial is not None else (lambda key: srv.init(config, key)),
        act=act,
        learn=lambda state, reward, key: srv.update(config, state, reward, key),
    )


class HybridState(NamedTuple):
    controller: Any
    learner: Any
    controller_action: Array  #: the controller's action of the previous period


def hybrid(
    ctrl: Agent,
    learner: Agent,
    features: Callable[[Any, Array], Array],
    action_shape: tuple[int, ...],
) -> Agent:
    """Fig. 8: action = controller(obs) + learner(features(obs, previous controller action))."""

    def init(key: Array) -> HybridState:
        k_ctrl, k_learn = jax.random.split(key)
        return HybridState(ctrl.init(k_ctrl), learner.init(k_learn), jnp.zeros(action_shape))

    def act(state: HybridState, obs: Any, key: Array, explore: bool):
        k_ctrl, k_learn = jax.random.split(key)
        u, c_state = ctrl.act(state.controller, obs, k_ctrl, explore)
        extra, l_state = learner.act(
            state.learner, features(obs, state.controller_action), k_learn, explore
        )
        return u + extra, HybridState(c_state, l_state, u)

    def learn(state: HybridState, reward: Array, key: Array) -> HybridState:
        k_ctrl, k_learn = jax.random.split(key)
        return HybridState(
            ctrl.learn(state.controller, reward, k_ctrl),
            learner.learn(state.learner, reward, k_learn),
            state.controller_action,
        )

    return Agent(init, act, learn)
