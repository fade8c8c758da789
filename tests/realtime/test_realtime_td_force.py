"""The TD force learner on line: the numba update and act equal ``td.update`` then ``td.act``,
and a loaded run's learner keeps learning in the 1 kHz loop."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import FORCE_SHORT, X64, perturbed_actor

from armrl.learn import td
from armrl.realtime import td_force as rt


def _state(config: td.TDConfig, seed: int) -> td.TDState:
    """A learner mid-trial: weights moved, traces and the last act filled in."""
    s = td.init(config, jax.random.key(seed))
    keys = jax.random.split(jax.random.key(seed + 1), 6)
    x = jax.random.normal(keys[0], (config.n_inputs,))
    s = s._replace(actor=perturbed_actor(s.actor, seed), success=jnp.asarray(0.3))
    _, s = td.act(config, s, x, keys[1])
    trace = jax.tree.map(lambda w: 0.1 * jax.random.normal(keys[2], w.shape), s.actor)
    ctrace = jax.tree.map(lambda w: 0.1 * jax.random.normal(keys[3], w.shape), s.critic)
    return s._replace(actor_trace=trace, critic_trace=ctrace)


def _packed(config, s):
    state, offsets, sizes = rt.pack(s.actor, s.critic, float(s.success))
    lay = rt.unpack(state, offsets, sizes)
    for name, tree in (("e_W1", s.actor_trace[0][0]), ("e_b1", s.actor_trace[0][1]),
                       ("e_W2", s.actor_trace[1][0]), ("e_b2", s.actor_trace[1][1]),
                       ("e_V1", s.critic_trace[0][0]), ("e_c1", s.critic_trace[0][1]),
                       ("e_V2", s.critic_trace[1][0]), ("e_c2", s.critic_trace[1][1]),
                       ("x", s.x), ("mu", s.mu), ("a", s.action), ("sigma", s.sigma)):  # fmt: skip
        lay[name][...] = np.asarray(tree, np.float64).reshape(lay[name].shape)
    return state, offsets, sizes


@pytest.mark.precision
@pytest.mark.parametrize(("failed", "end", "null"), [(False, False, False), (True, True, False),
                                                    (False, True, True)])  # fmt: skip
def test_update_and_act_equal_td_update_then_act(failed, end, null):
    config = td.TDConfig(n_inputs=8, hidden=16, anneal_depth=0.6, null_control=null)
    s = _state(config, 3)
    state, offsets, sizes = _packed(config, s)
    x_next = jax.random.normal(jax.random.key(9), (8,))
    eps = jax.random.normal(jax.random.key(10), (2,))
    key = jax.random.key(11)
    sign = 1.0 if bool(jax.random.bernoulli(key)) else -1.0
    learned = td.update(config, s, jnp.asarray(0.2), x_next, jnp.asarray(failed),
                        jnp.asarray(end), key)  # fmt: skip
    _, acted = td.act(config, learned, x_next, None, eps)
    hyper = rt.hyper_vector({**config._asdict(), "anneal_alpha": float(config.anneal_alpha),
                             "null_control": float(null)})  # fmt: skip
    width = 16
    dropped = rt.update_and_act(
        state, offsets, sizes, np.asarray(config.action_scale, np.float64), hyper, 0.2,
        np.asarray(x_next, np.float64), failed, end, sign, np.asarray(eps, np.float64), True,
        np.zeros(width), np.zeros(width), np.zeros(width),
    )  # fmt: skip
    assert dropped == 0
    got = rt.unpack(state, offsets, sizes)
    tol = {"rtol": 1e-9, "atol": 1e-12} if X64 else {"rtol": 2e-5, "atol": 2e-6}
    pairs = [("W1", acted.actor[0][0]), ("b1", acted.actor[0][1]), ("W2", acted.actor[1][0]),
             ("b2", acted.actor[1][1]), ("V1", acted.critic[0][0]), ("c1", acted.critic[0][1]),
             ("V2", acted.critic[1][0]), ("c2", acted.critic[1][1]),
             ("e_W1", acted.actor_trace[0][0]), ("e_V1", acted.critic_trace[0][0]),
             ("mu", acted.mu), ("sigma", acted.sigma), ("a", acted.action),
             ("x", acted.x)]  # fmt: skip
    for name, want in pairs:
        np.testing.assert_allclose(got[name], np.asarray(want).reshape(got[name].shape),
                                   err_msg=name, **tol)  # fmt: skip


def test_a_trained_policy_keeps_learning_in_the_loop(tmp_path):
    from armrl import cli, policy
    from armrl.realtime.policy import pack_observation
    from armrl.tasks import force_tracking as ft
    from armrl.train import evaluate as ev

    run = tmp_path / "run"
    args = ["train", "--config", "force-td", *FORCE_SHORT, "--set", "simulated_seconds=10"]
    args += ["--out", str(run)]
    assert cli.main(args) == 0
    learner = rt.RealtimeTDForce.load(run / "policies" / "k100" / "seed0.policy", seed=1)
    before = {k: v.copy() for k, v in learner.weights().items()}
    header = learner.policy.header
    task = ev.force_task(header, ev.task_config(header))
    step = jax.jit(lambda s, a: ft.step(task, s, a))
    read = jax.jit(lambda s: policy.ForceObservation.of_task(task, s))
    state, _ = ft.reset(task)
    for _ in range(400):
        obs = pack_observation(read(state))
        torque = learner.step(obs)
        assert np.all(np.isfinite(torque))
        state, _, _, failed, _ = step(state, jnp.asarray(torque))
        if bool(failed):
            learner.end_trial(failed=True, succeeded=False)
            state, _ = ft.reset(task)
    after = learner.weights()
    assert not np.array_equal(after["V1"], before["V1"])  # the critic learned
    assert not np.array_equal(after["W2"], before["W2"])  # and the actor
    assert learner.dropped_updates == 0


def test_the_kernels_cost_is_eq17_of_the_task():
    """``rt.cost`` (numba, the learner's per-step cost) against the task's one definition of
    eq. 17 (``armrl.tasks.force_tracking.reinforcement``, in NumPy), at random set points and
    readings on both sides of the saturation at 1."""
    from armrl.tasks import force_tracking as ft

    rng = np.random.default_rng(0)
    fd, vd = rng.uniform(0.0, 3.0, 2000), rng.uniform(-10.0, 15.0, 2000)
    force, speed = rng.uniform(-1.0, 4.0, 2000), rng.uniform(-20.0, 20.0, 2000)
    kernel = np.array([rt.cost(*v) for v in zip(fd, vd, force, speed, strict=True)])
    task = ft.ForceTrackingParams(plant=None, q0=None, desired_force=fd, desired_speed=vd)
    np.testing.assert_array_equal(kernel, ft.reinforcement(task, force, speed, np))
    assert 0 < np.mean(kernel == 1.0) < 1
