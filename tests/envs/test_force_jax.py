"""The gymnax-style force env (armrl.envs.force_jax): the Gymnasium env's steps, its draws."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import armrl.envs  # noqa: F401  (registers the ids)
from armrl.envs import force_jax

KW = {"control_period": 0.02, "stiffness": 300.0, "contact_loss_grace": 0.1}


def _trajectory(steps: int, seed: int = 3) -> np.ndarray:
    """Actions that hold contact a while and then push the arm off (a terminated trial)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-0.3, 0.3, (steps, 2)).astype(np.float32)
    actions[steps // 2 :] += np.float32([1.5, -1.5])  # clipped to [-1, 1] by both envs
    return actions


def test_the_adapters_steps_are_the_gymnasium_envs():
    gym_env = gymnasium.make("armrl/ForceTracking-v0", **KW)
    env = force_jax.make_env(**KW)
    params = env.default_params
    actions = _trajectory(60)
    obs, _ = gym_env.reset(seed=0)
    jobs, state = env.reset(params, jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(jobs), obs)
    step = jax.jit(lambda s, a: env.step(params, s, a, jax.random.key(1)))
    ended = False
    for k, a in enumerate(actions):
        obs, reward, terminated, truncated, info = gym_env.step(a)
        _, state, jreward, done, jinfo = step(state, a)
        np.testing.assert_allclose(np.asarray(jinfo.final_obs), obs, rtol=1e-6, atol=1e-6)
        assert float(jreward) == pytest.approx(reward, abs=1e-6), k
        assert bool(jinfo.terminated) == terminated and bool(jinfo.truncated) == truncated, k
        assert bool(done) == (terminated or truncated)
        if done:
            ended = True
            assert float(jinfo.trial_row[0]) == pytest.approx(
                (k * 20 + info["live_steps"]) * 1e-3, abs=1e-6
            )
            break
    assert ended, "the trajectory was meant to end its trial"


def test_reset_draws_the_stiffness_and_the_force_profile_from_the_key():
    env = force_jax.make_env(
        stiffness_range=(30.0, 1500.0), force_draw=(0.5, 1.5, 3, 1.0), contact_loss_grace=0.1
    )
    params = env.default_params
    keys = jax.random.split(jax.random.key(5), 64)
    reset = jax.jit(lambda k: env.reset(params, k))
    _, states = jax.jit(jax.vmap(reset))(keys)
    k = np.asarray(states.stiffness)
    assert k.min() >= 30.0 and k.max() <= 1500.0 and np.ptp(np.log(k)) > 2.0
    levels = np.asarray(states.profile.values)
    assert levels.min() >= 0.5 and levels.max() <= 1.5 and levels.std() > 0.1
    # the same key, the same trial
    _, again = reset(keys[7])
    assert float(again.stiffness) == float(k[7])


def test_reset_draws_the_whole_task_from_a_distribution():
    """With ``distribution`` each reset draws the task (``armrl.tasks.distribution.draw`` of
    ``fold_in(key, 5)``) and the trial runs on ``dist.trial_params`` of that draw: the
    surface kind, stiffness, Vd and surface mass vary over keys, the plant's sensor and
    surface-mass models are there, and the same key gives the same trial."""
    from armrl import config as cfg
    from armrl.tasks import distribution as dist

    spread = cfg.load_dict(
        cfg.DistributionConfig,
        {
            "surface": {"choices": ["circle", "line", "disc"]},
            "stiffness": {"low": 30.0, "high": 3000.0, "log": True},
            "desired_speed": {"low": 2.0, "high": 8.0},
            "contact": {"surface_mass": {"low": 0.02, "high": 1.0}},
            "sensor": {"noise": {"low": 0.0, "high": 0.05}},
        },
    ).spec()
    env = force_jax.make_env(contact_loss_grace=0.1, distribution=spread)
    params = env.default_params
    keys = jax.random.split(jax.random.key(5), 32)
    reset = jax.jit(lambda k: env.reset(params, k))
    _, states = jax.jit(jax.vmap(reset))(keys)
    drawn = states.drawn
    assert set(np.asarray(drawn.surface).tolist()) == {0, 1, 2}
    k = np.asarray(drawn.stiffness)
    assert k.min() >= 30.0 and k.max() <= 3000.0 and np.ptp(np.log(k)) > 2.0
    assert np.ptp(np.asarray(drawn.surface_mass)) > 0.3
    # the trial's task is the draw's, with the models it needs
    one = jax.tree.map(lambda x: x[7], states)
    task = env.trial_task(params, one).task
    expected = dist.trial_params(dist.with_models(params.task, spread), one.drawn)
    assert task.plant.contact.massive and task.plant.sensor is not None
    assert float(task.plant.contact.mass) == float(expected.plant.contact.mass)
    assert float(task.plant.surface.stiffness) == pytest.approx(float(k[7]))
    _, again = reset(keys[7])
    assert float(again.drawn.stiffness) == float(k[7])
    with pytest.raises(ValueError, match="one draw"):
        force_jax.make_env(stiffness_range=(30.0, 300.0), distribution=spread)


def test_a_step_that_ends_a_trial_resets_it():
    env = force_jax.make_env(contact_loss_grace=0.1)
    params = env.default_params
    obs0, state = env.reset(params, jax.random.key(0))
    push_off = jnp.asarray([1.0, -1.0])
    step = jax.jit(lambda s, k: env.step(params, s, push_off, k))
    for i in range(200):
        obs, state, _, done, info = step(state, jax.random.key(i))
        if done:
            break
    assert bool(done) and bool(info.terminated)
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(obs0))
    assert int(state.env.t) == 0 and float(state.sums[3]) == 0.0
