"""The agent interface, and the hybrid of Fig. 8: a conventional controller plus a learner.

An agent is three pure functions over an explicit state pytree, keys passed in:

* ``init(key) -> state``
* ``act(state, obs, key, explore) -> (action, state)``; ``explore=False`` is the deterministic
  evaluation (no exploration noise);
* ``update(state, outcome, key) -> state``, the reinforcement of the last ``act`` from the
  ``Outcome`` of its step: the cost r(k+1) and, for a learner that bootstraps (TD), the next
  observation and whether the step failed or ended the trial.

A controller is an agent that never learns (``controller``). The learners are agents: the SRV
unit of Sec. 3 (``srv_agent``; ``srv_stream_agent`` where the loop draws the exploration of a
whole chunk of periods at once from the counter-based stream, ``srv.counter_draw``, and hands
each period its draw in place of a key), the TD actor-critic (``td_agent``). ``hybrid(controller,
learner, features)`` composes the two the way ``optax.chain`` composes transformations: the
result is again an agent, its action the controller's plus the learner's, its state the pair.
The learner sees ``features(obs, previous controller action)``: in the paper's Fig. 8 the
compensator gets the errors e(k), e(k-1), e(k-2), the PID output u(k-1), theta and dtheta, so
that it can estimate what the PID is doing and compensate.

The loops that run these agents live in ``armrl.train``: the paper's SRV on force tracking
(``train.srv_force``, through ``srv_stream_agent``), the Fig. 8 hybrid on trajectory tracking
(``train.srv_tracking``), the TD compensator on trajectory tracking (``train.td_tracking``).
Learners that do not fit a per-step ``update`` are composed over runs instead:

* ILC (``armrl.learn.ilc``) learns between runs of the trajectory, from the whole error trace
  of the last run, a time-indexed feed-forward u_ff(k): it is an agent over iterations, its
  "act" one run of the controller with u_ff added and its "update" ``ilc.update(u, e)``
  (``train.iterations.learn_ilc``);
* FEL (``armrl.learn.fel``), the regressor FEL and the adaptive feed-forward (RLS) learn every
  step, but from the controller's own output U_fb(k) (FEL) or from the applied torque and the
  measured motion (RLS), not from a cost: their runs call the learner's update with those
  inside the rollout (``train.iterations``), and the runs are chained over iterations as
  ILC's are (``train.iterations.over_iterations``);
* the TD force learner (``train.blocks``) runs ``td_agent`` in 10-20 ms blocks, with its two
  block options: an exploration draw held across blocks (``noise_hold``: ``act``'s ``eps``)
  and an actor score accumulated over sub-steps (``actor_substeps``: ``Outcome.score``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from armrl.learn import srv, td


class Outcome(NamedTuple):
    """What ``update`` learns from: the step that followed the last ``act``."""

    cost: Array  #: r(k+1) (eq. 17 or eq. 20), the cost of the step
    obs: Any = None  #: the next observation (a learner that bootstraps reads it)
    failed: Any = False  #: the step failed (the trial's cost-to-go is its maximum)
    done: Any = False  #: the step ended the trial (failure or time-out): traces reset
    score: Any = None  #: TD: the actor's eligibility increment where the loop acted several
    #: times in the step (``actor_substeps``); None: the one action of the last ``act``


class Agent(NamedTuple):
    init: Callable[[Array], Any]
    act: Callable[[Any, Any, Array, bool], tuple[Array, Any]]
    update: Callable[[Any, Outcome, Array], Any]


def controller(init: Callable[[], Any], update: Callable[[Any, Any], tuple[Array, Any]]) -> Agent:
    """An agent from a controller's ``init() -> state`` and ``update(state, obs) -> (u, state)``."""
    return Agent(
        init=lambda key: init(),
        act=lambda state, obs, key, explore: update(state, obs),
        update=lambda state, outcome, key: state,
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
        update=lambda state, outcome, key: srv.update(config, state, outcome.cost, key),
    )


def srv_stream_agent(config: srv.SRVConfig) -> Agent:
    """The SRV unit fed from the counter-based stream: ``act``'s key is the period's standard
    normal draw, ``update``'s the null control's ±1 sign, both from ``srv.counter_draw`` (the
    loop draws a chunk of periods in one batched operation). ``init`` takes a key."""

    def act(state: srv.SRVState, x: Array, noise: Array, explore: bool):
        if explore:
            return srv.act_with_noise(config, state, x, noise)
        return srv.act_deterministic(config, state, x), state

    return Agent(
        init=lambda key: srv.init(config, key),
        act=act,
        update=lambda state, outcome, sign: srv.update_with_sign(config, state, outcome.cost, sign),
    )


def td_agent(config: td.TDConfig, initial: td.TDState | None = None) -> Agent:
    """The TD actor-critic (``armrl.learn.td``) as an agent: ``update`` bootstraps from the
    outcome's next observation, V' = 1 where the step failed, traces reset where it ended."""

    def act(state: td.TDState, x: Array, key: Array, explore: bool, eps: Array | None = None):
        """``eps``: the standard normal draw to explore with (a held noise), else from ``key``."""
        if explore:
            return td.act(config, state, x, key, eps)
        return td.act_deterministic(config, state, x), state

    def update(state: td.TDState, outcome: Outcome, key: Array) -> td.TDState:
        return td.update(
            config,
            state,
            outcome.cost,
            outcome.obs,
            outcome.failed,
            outcome.done,
            key,
            outcome.score,
        )

    return Agent(
        init=(lambda key: initial) if initial is not None else (lambda key: td.init(config, key)),
        act=act,
        update=update,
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
    """Fig. 8: action = controller(obs) + learner(features(obs, previous controller action)).

    The learner's outcome carries the next observation as its features (with this period's
    controller action, the one the next ``act`` will see)."""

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

    def update(state: HybridState, outcome: Outcome, key: Array) -> HybridState:
        k_ctrl, k_learn = jax.random.split(key)
        seen = outcome
        if outcome.obs is not None:
            seen = outcome._replace(obs=features(outcome.obs, state.controller_action))
        return HybridState(
            ctrl.update(state.controller, outcome, k_ctrl),
            learner.update(state.learner, seen, k_learn),
            state.controller_action,
        )

    return Agent(init, act, update)
