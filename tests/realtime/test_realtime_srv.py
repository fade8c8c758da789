"""The real-time learners: equal to the training code for the same inputs, limits, failure.

Both implementations (the numba kernel and the jitted JAX step) are held to the JAX training
chunk; the kernel is also checked against ``srv.update`` on networks of other shapes."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from armrl import cli
from armrl.learn import srv
from armrl.realtime import JaxRealtimeSRV, RealtimeSRV
from armrl.realtime import srv_kernel as realtime_kernel
from armrl.tasks import force_tracking as ft
from armrl.train.srv_force import init_carry, make_chunk, traced_values

CONTROLLERS = {
    "numba": lambda *a, **k: RealtimeSRV(*a, noise_block=7, **k),  # small: refills inside
    "jax": JaxRealtimeSRV,
}


@pytest.mark.parametrize("backend", CONTROLLERS)
@pytest.mark.parametrize("null_control", [False, True])
def test_realtime_steps_equal_the_training_chunk(null_control, backend):
    task, config = ft.make_params("circle"), srv.SRVConfig(null_control=null_control)
    steps = 25  # shorter than any first trial: no reset inside
    carry = jax.vmap(lambda k: init_carry(task, config, k))(jax.random.key(5)[None])
    trained, (ended, _) = make_chunk(config, steps)(carry, task, traced_values(config), 10, 10_000)
    assert not bool(jnp.any(ended))
    seed = jax.tree.map(lambda x: x[0], carry)
    rt = CONTROLLERS[backend](config, seed.learner, seed.key)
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


@pytest.mark.parametrize("backend", CONTROLLERS)
def test_limits_failure_and_reset(backend):
    config = srv.SRVConfig()
    rt = CONTROLLERS[backend](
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
    assert rt.failure_reason == "reinforcement"
    rt.reset()
    assert not rt.failed and np.any(rt.step(obs, 0.2) != 0.0)


@pytest.mark.parametrize("backend", CONTROLLERS)
def test_non_finite_inputs_fail_safe(backend):
    """A NaN reward or observation gives zero torque and a recorded reason, never a NaN torque,
    and leaves the weights as they were."""
    config = srv.SRVConfig()
    rt = CONTROLLERS[backend](config, srv.init(config, jax.random.key(0)), jax.random.key(1))
    obs = np.linspace(-1, 1, 6).astype(np.float32)
    rt.step(obs, 0.3)
    before = np.asarray(rt.state.actor[0][0]).copy()
    assert np.all(rt.step(obs, float("nan")) == 0.0)
    assert rt.failed and rt.failure_reason == "non_finite"
    np.testing.assert_array_equal(rt.state.actor[0][0], before)
    rt.reset()
    bad = obs.copy()
    bad[2] = np.nan
    assert np.all(rt.step(bad, 0.3) == 0.0)
    assert rt.failed and rt.failure_reason == "non_finite"
    rt.reset()
    assert np.all(np.isfinite(rt.step(obs, 0.3)))


@pytest.mark.parametrize(
    ("n_inputs", "hidden", "scale"),
    [(6, (12, 12), (6.0, 3.0)), (3, (10,), (2.0,)), (4, (5, 7, 3), (1.0, 2.0))],
)
def test_kernel_equals_srv_update_and_act(n_inputs, hidden, scale):
    """One kernel step = srv.update_with_sign then srv.act_with_noise (float64 reference), for
    the paper's force learner, Sec. 5's one-layer compensator and a deeper net."""
    config = srv.SRVConfig(n_inputs=n_inputs, hidden=hidden, action_scale=scale, null_control=True)
    rng = np.random.default_rng(3)
    state = srv.init(config, jax.random.key(2))
    state = state._replace(
        critic_step=jax.tree.map(lambda w: 0.01 * jnp.ones_like(w), state.critic)
    )
    x_prev = rng.normal(size=n_inputs)
    _, state = srv.act_with_noise(
        config, state, jnp.asarray(x_prev), jnp.asarray(rng.normal(size=len(scale)))
    )
    obs, noise = rng.normal(size=n_inputs), rng.normal(size=len(scale))
    reward, sign = 0.37, -1.0
    learned = srv.update_with_sign(config, state, jnp.asarray(reward), jnp.asarray(sign))
    want_action, want = srv.act_with_noise(config, learned, jnp.asarray(obs), jnp.asarray(noise))

    flat, _unravel = ravel_pytree(state)
    s = np.asarray(flat, np.float64).copy()
    layout = realtime_kernel.make_layout((n_inputs, *hidden, len(scale)))
    assert realtime_kernel.state_size(layout) == s.size
    hyper = np.array([float(getattr(config, f)) for f in realtime_kernel.HYPER_FIELDS])
    out = np.zeros(len(scale))
    limit = np.full(len(scale), 100.0)
    status = realtime_kernel.step(
        s,
        layout,
        hyper,
        np.asarray(scale),
        limit,
        obs,
        reward,
        True,
        noise,
        sign,
        out,
        *realtime_kernel.scratch(layout),
    )
    assert status == realtime_kernel.OK
    tol = (
        {"rtol": 1e-5, "atol": 1e-6} if flat.dtype == np.float32 else {"rtol": 1e-10, "atol": 1e-12}
    )
    np.testing.assert_allclose(s, np.asarray(ravel_pytree(want)[0], np.float64), **tol)
    np.testing.assert_allclose(out, np.asarray(want_action, np.float64), **tol)


def test_numba_step_allocates_nothing_that_grows():
    import tracemalloc

    config = srv.SRVConfig()
    rt = RealtimeSRV(config, srv.init(config, jax.random.key(0)), jax.random.key(1), noise_block=64)
    rt.warmup()
    obs = np.linspace(-1, 1, 6).astype(np.float32)
    for _ in range(200):
        rt.step(obs, 0.3)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for _ in range(2000):  # about 31 refills
            rt.step(obs, 0.3)
            rt.act(obs)
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert grown < 16_384, grown


def test_from_checkpoint_loads_the_trained_learner(tmp_path):
    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "2", "--trials", "3", "--out", str(run)]) == 0
    rt = RealtimeSRV.from_checkpoint(run, seed=1)
    action = rt.act(np.zeros(6, np.float32))
    assert action.shape == (2,) and np.all(np.isfinite(action))
    rt_jax = JaxRealtimeSRV.from_checkpoint(run, seed=1)
    assert isinstance(rt_jax, JaxRealtimeSRV)
    np.testing.assert_allclose(rt_jax.act(np.zeros(6, np.float32)), action, rtol=1e-5, atol=1e-6)
    from armrl.errors import ConfigError

    with pytest.raises(ConfigError, match="seed"):
        RealtimeSRV.from_checkpoint(run, seed=5)


def test_example_loop_runs(tmp_path):
    import importlib.util
    from pathlib import Path

    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "1", "--trials", "2", "--out", str(run)]) == 0
    path = Path(__file__).resolve().parents[2] / "examples" / "realtime_loop.py"
    spec = importlib.util.spec_from_file_location("realtime_loop", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    late = module.main(str(run), seconds=0.2)
    assert 0 <= late <= 200
