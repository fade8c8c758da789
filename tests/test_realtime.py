"""The real-time learner: equal to the training code for the same inputs, limits, failure."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import cli
from armrl.experiments_force import init_carry, make_chunk, traced_values
from armrl.learners import srv
from armrl.realtime import RealtimeSRV
from armrl.tasks import force_tracking as ft


@pytest.mark.parametrize("null_control", [False, True])
def test_realtime_steps_equal_the_training_chunk(null_control):
    task, config = ft.make_params("circle"), srv.SRVConfig(null_control=null_control)
    steps = 25  # shorter than any first trial: no reset inside
    carry = jax.vmap(lambda k: init_carry(task, config, k))(jax.random.key(5)[None])
    trained, (ended, _) = make_chunk(config, steps)(carry, task, traced_values(config), 10, 10_000)
    assert not bool(jnp.any(ended))
    seed = jax.tree.map(lambda x: x[0], carry)
    rt = RealtimeSRV(config, seed.learner, seed.key)
    state, obs = ft.reset(task)
    reward = 0.0
    for _ in range(steps):
        action = rt.step(np.asarray(obs), reward)
        state, obs, reward, failed, _ = ft.step(task, state, jnp.asarray(action))
        assert not bool(failed)
        reward = float(reward)
    rt.step(np.asarray(obs), reward)  # delivers the last reward
    expected = jax.tree.map(lambda x: x[0], trained.learner)
    for got, want in (
        (rt.state.actor, expected.actor),
        (rt.state.critic, expected.critic),
        (rt.state.critic_step, expected.critic_step),
    ):
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6), got, want)


def test_limits_failure_and_reset():
    config = srv.SRVConfig()
    rt = RealtimeSRV(
        config,
        srv.init(config, jax.random.key(0)),
        jax.random.key(1),
        torque_limit=np.array([0.2, 0.1]),
    )
    rt.warmup()
    obs = np.linspace(-1, 1, 6).astype(np.float32)
    for _ in range(50):
        action = rt.step(obs, 0.3)
        assert np.all(np.abs(action) <= np.array([0.2, 0.1]) + 1e-7)
    assert np.all(np.abs(rt.act(obs)) <= np.array([0.2, 0.1]) + 1e-7)
    before = rt.state.actor[0][0].copy()
    assert np.all(rt.step(obs, 1.0) == 0.0) and rt.failed
    assert np.all(rt.step(obs, 0.2) == 0.0)
    np.testing.assert_array_equal(rt.state.actor[0][0], before)  # no learning while failed
    rt.reset()
    assert not rt.failed and np.any(rt.step(obs, 0.2) != 0.0)


def test_from_checkpoint_loads_the_trained_learner(tmp_path):
    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "2", "--trials", "3", "--out", str(run)]) == 0
    rt = RealtimeSRV.from_checkpoint(run, seed=1)
    action = rt.act(np.zeros(6, np.float32))
    assert action.shape == (2,) and np.all(np.isfinite(action))
    from armrl.errors import ConfigError

    with pytest.raises(ConfigError, match="seed"):
        RealtimeSRV.from_checkpoint(run, seed=5)


def test_example_loop_runs(tmp_path):
    import importlib.util
    from pathlib import Path

    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "1", "--trials", "2", "--out", str(run)]) == 0
    path = Path(__file__).resolve().parents[1] / "examples" / "realtime_loop.py"
    spec = importlib.util.spec_from_file_location("realtime_loop", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    late = module.main(str(run), seconds=0.2)
    assert 0 <= late <= 200
