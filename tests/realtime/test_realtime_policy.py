"""The numba fast path of any saved policy: the same torques as its JAX step, and a 10 s
closed loop equal to the training engine's deterministic trial."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64, perturbed_actor

from armrl import config as cfg
from armrl import policy
from armrl.experiments import force as ef
from armrl.experiments import paper_force as pf
from armrl.learn import srv, td
from armrl.realtime.policy import RealtimePolicy, pack_observation
from armrl.sim import plants
from armrl.tasks import force_tracking as ft
from armrl.train import blocks as bf
from armrl.train import evaluate as ev


def _td_policy(tmp_path, preset, overrides=()):
    config = cfg.load(cfg.BeyondForceConfig, preset, list(overrides))
    setup = ef.force_setup(config, config.stiffness[0])
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(0)).actor, 0)
    path = policy.save(
        tmp_path / "p.policy", ef.policy_header(config, setup, config.stiffness[0], 0), actor
    )
    return setup, actor, policy.load(path)


def _srv_policy(tmp_path):
    config = cfg.load(cfg.ForceTrackingConfig, "paper-force")
    _, learner, _ = pf.build_section4(config)
    actor = srv.init(learner, jax.random.key(2)).actor
    path = policy.save(tmp_path / "s.policy", pf.policy_header(config, learner, 2), actor)
    return policy.load(path)


CASES = [
    ("force-td", ()),
    ("force-hybrid-pid", ()),
    ("force-td", ("tip_force_action=true", "time_feature=2.0", "force_rate_asinh=true")),
]


@pytest.mark.parametrize(("preset", "overrides"), [*CASES, ("srv", ())])
def test_numba_step_equals_the_jax_step(tmp_path, preset, overrides):
    loaded = (
        _srv_policy(tmp_path) if preset == "srv" else _td_policy(tmp_path, preset, overrides)[2]
    )
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    _, trace = jax.jit(lambda w: ev.force_trial(loaded.spec, w, task, 40))(loaded.weights)
    fast = RealtimePolicy(loaded)
    state, _ = ft.reset(task)
    pure = loaded.init_state()
    step = jax.jit(loaded.step)
    for _ in range(40):
        contact = plants.observe(task.plant, state.plant).contact
        obs = policy.ForceObservation.from_reading(state.plant.q, state.plant.dq, contact)
        expected, pure = step(pure, obs)
        torque = fast.act(pack_observation(obs))
        np.testing.assert_allclose(
            torque, np.asarray(expected), rtol=1e-9 if X64 else 2e-5, atol=1e-6
        )
        state, *_ = ft.step(task, state, jnp.asarray(expected))
    assert np.abs(np.asarray(trace[3])).max() > 1e-3  # the policy does something


@pytest.mark.precision
@pytest.mark.parametrize(("preset", "overrides"), CASES)
def test_closed_loop_equals_the_engines_deterministic_trial(tmp_path, preset, overrides):
    setup, actor, loaded = _td_policy(tmp_path, preset, overrides)
    engine_row = np.asarray(jax.jit(lambda a: bf.deterministic_trial(setup, a))(actor))
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    plant_step = jax.jit(lambda s, a: ft.step(task, s, a))
    read = jax.jit(lambda s: plants.observe(task.plant, s.plant).contact)
    fast = RealtimePolicy(loaded)
    state, _ = ft.reset(task)
    n, e_force = 0, 0.0
    for _ in range(10_000):
        c = read(state)
        obs = np.concatenate(
            [
                np.asarray(state.plant.q),
                np.asarray(state.plant.dq),
                np.asarray([c.force, c.tangential_velocity, c.normal_velocity]),
                np.asarray(c.normal),
                np.asarray(c.tangent),
            ]
        ).astype(np.float64)
        torque = fast.act(obs)
        state, _, _, failed, info = plant_step(state, jnp.asarray(torque))
        n += 1
        e_force += abs(float(task.desired_force) - float(info.force))
        if bool(failed):
            break
    assert engine_row[0] > 0.5
    np.testing.assert_allclose(n * 1e-3, engine_row[0], atol=1e-6)
    np.testing.assert_allclose(e_force / n, engine_row[1], rtol=0 if X64 else 1e-4, atol=1e-6)


def test_non_finite_measurements_give_zero_torque_and_latch(tmp_path):
    fast = RealtimePolicy(_td_policy(tmp_path, "force-hybrid-pi")[2])
    fast.warmup()
    obs = np.zeros(11)
    obs[4] = np.nan
    assert np.all(fast.act(obs) == 0.0) and fast.failed
    assert np.all(fast.act(np.zeros(11)) == 0.0)  # latched until reset
    fast.reset()
    assert not fast.failed
