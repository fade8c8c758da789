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
    config = cfg.load(cfg.ForceConfig, preset, list(overrides))
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(0)).actor, 0)
    path = policy.save(
        tmp_path / "p.policy", ef.policy_header(config, setup, config.task.stiffness[0], 0), actor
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
    (
        "force-hybrid-pid",
        ("gain_action=true", "learner.torque_scale=[0.7, 2.8]", "base_gains.speed_ramp=0.02"),
    ),
    ("force-td", ("tip_force_action=true", "time_feature=2.0", "force_rate_asinh=true")),
    (
        "force-td",
        (
            "tip_force_action=true",
            "contact_frame=true",
            "time_feature=2.0",
            "learner.torque_scale=[2.0, 1.0]",
        ),
    ),
    (
        "force-hybrid-pid",
        (
            'task.desired_force={kind="steps", times=[0.0, 0.012, 0.025], values=[1.0, 1.3, 0.8]}',
            'task.desired_speed={kind="sine", offset=5.0, amplitude=1.0, frequency=8.0}',
            "set_point_lookahead=0.01",
            "time_feature=0.5",
        ),
    ),
    (
        "force-td",
        (
            'task.desired_force={kind="ramp", times=[0.0, 0.03], values=[1.0, 1.4]}',
            "set_point_lookahead=0.02",
        ),
    ),
    (
        "force-td",
        (
            "speed_integral=true",
            "contact_frame=true",
            "tip_force_action=true",
            "time_feature=2.0",
            'task.desired_speed={kind="ramp", times=[0.0, 0.03], values=[5.0, 4.0]}',
            "set_point_lookahead=0.01",
            "learner.torque_scale=[2.0, 1.0]",
        ),
    ),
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
        obs = policy.ForceObservation.of_task(task, state)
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
    read = jax.jit(lambda s: policy.ForceObservation.of_task(task, s))
    fast = RealtimePolicy(loaded)
    state, _ = ft.reset(task)
    n, e_force = 0, 0.0
    for _ in range(10_000):
        obs = pack_observation(read(state))
        torque = fast.act(obs)
        state, _, _, failed, info = plant_step(state, jnp.asarray(torque))
        n += 1
        e_force += abs(float(info.desired_force) - float(info.force))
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


def _tracking_policies(tmp_path, experiment: int):
    """One policy per compensator on ``experiment``, with made-up learned values."""
    from armrl.control.computed_torque import regressor_parameters
    from armrl.experiments import tracking as et
    from armrl.learn import fel
    from armrl.train import iterations as it
    from armrl.train import srv_tracking as st
    from armrl.train import td_tracking as tdt

    task, ctrl = it.experiment_task(experiment)
    n = int(task.theta_d.shape[-1])
    rng = np.random.default_rng(experiment)
    with_state = experiment == 2
    p = fel.init(it.fel_config(task, with_state), jax.random.key(1))
    p = p._replace(net=perturbed_actor(p.net, 3), skip=p.skip + 0.01)
    u = 0.2 * rng.standard_normal(task.theta_d.shape)
    w = 0.5 * regressor_parameters(task.plant.arm)
    cfg = tdt.td_config(task)
    actor = perturbed_actor(td.init(cfg, jax.random.key(2)).actor, 4)
    learned = {
        "ilc": {"u_ff": u},
        "fel": {"fel": p},
        "fel_ilc": {"fel": p, "u_ff": u},
        "fel_model": {"w": w},
        "fel_model_ilc": {"w": w, "u_ff": u},
        "adaptive_ff": {"w": w},
        "td": {"actor": actor},
        "srv": {"actor": srv.init(st.compensator_config(n, (3.0,) * n), jax.random.key(5)).actor},
    }
    extra = {
        "fel": {"fel_with_state": with_state},
        "fel_ilc": {"fel_with_state": with_state},
        "td": {"period_steps": 10, "action_scale": list(cfg.action_scale)},
        "srv": {"action_scale": [3.0] * n},
    }
    out = {}
    for name, values in learned.items():
        header = et.tracking_policy_header(name, experiment, task, ctrl, 0, **extra.get(name, {}))
        arrays = et.tracking_policy_arrays(task, ctrl, **values)
        path = policy.save(tmp_path / f"{name}{experiment}.policy", header, arrays)
        out[name] = policy.load(path)
    assert n == experiment
    return task, out


@pytest.mark.precision
@pytest.mark.parametrize("experiment", [1, 2])
def test_numba_tracking_step_equals_the_jax_step(tmp_path, experiment):
    from armrl.policy.tracking import TrackingObservation
    from armrl.realtime.tracking import RealtimeTrackingPolicy

    task, policies = _tracking_policies(tmp_path, experiment)
    plant_step = jax.jit(lambda s, a: plants.step(task.plant, s, a))
    for name, loaded in policies.items():
        fast = RealtimeTrackingPolicy(loaded)
        step = jax.jit(loaded.step)
        s = plants.initial_state(task.plant, task.q0)
        pure = loaded.init_state()
        moved = 0.0
        for _ in range(60):  # six TD blocks
            expected, pure = step(pure, TrackingObservation(s.q, s.dq))
            torque = fast.act(np.asarray(s.q, np.float64), np.asarray(s.dq, np.float64))
            # float32: e = theta_d - theta cancels near -90 deg (1e-5 deg), times Ka Kp = 30.
            np.testing.assert_allclose(
                torque,
                np.asarray(expected),
                rtol=1e-7 if X64 else 3e-5,
                atol=1e-8 if X64 else 1e-3,
                err_msg=name,
            )
            s = plant_step(s, jnp.asarray(expected))
            moved = max(moved, float(np.abs(np.asarray(expected)).max()))
        assert moved > 0.0, name


@pytest.mark.parametrize(("preset", "overrides"), CASES)
def test_kernel_features_are_the_tasks_features_by_name(tmp_path, preset, overrides):
    """The numba kernel writes the inputs of ``armrl.tasks.force_features`` one by one: at
    every decision of a 40-step run each named feature equals the table's (through the
    policy's JAX step), and there are as many. A feature added to the table and not to the
    kernel fails here, by name."""
    from armrl.policy import force as pforce
    from armrl.tasks import force_features as ff

    loaded = _td_policy(tmp_path, preset, overrides)[2]
    spec = loaded.spec
    names = ff.names(ff.options_of(spec))
    assert len(names) == ff.n_features(ff.options_of(spec)) == loaded.weights[0][0].shape[0]
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    fast = RealtimePolicy(loaded)
    state, _ = ft.reset(task)
    pure = loaded.init_state()
    step = jax.jit(loaded.step)
    table = jax.jit(lambda s, o: pforce.features(spec, s, o))
    decisions = 0
    for k in range(40):
        obs = policy.ForceObservation.of_task(task, state)
        expected = np.asarray(table(pure, obs))
        torque, pure = step(pure, obs)
        fast._feats[:] = np.nan
        fast.act(pack_observation(obs))
        if k % spec.period_steps == 0:
            decisions += 1
            for i, name in enumerate(names):
                tol = {"rel": 1e-9, "abs": 1e-12} if X64 else {"rel": 2e-5, "abs": 1e-6}
                assert fast._feats[i] == pytest.approx(expected[i], **tol), name
            assert np.isnan(fast._feats[len(names) :]).all(), "the kernel writes more inputs"
        state, *_ = ft.step(task, state, torque)
    assert decisions >= 2


@pytest.mark.parametrize("kind", ["td", "srv"])
def test_kernel_mlp_is_the_networks_forward(kind):
    """The kernels' forward pass (``_mlp`` over ``flat_layers``) is ``armrl.learn.networks``'s:
    the TD actor's mean (tanh layers, a_max tanh out) and the SRV actor's (eqs. 9-11), for
    one and two hidden layers."""
    from armrl.learn import networks
    from armrl.realtime.policy import SRV, TD, _mlp, flat_layers

    rng = np.random.default_rng(3)
    scale = np.array([1.0, 0.5])
    for sizes in ((8, 16, 2), (6, 12, 12, 2)):
        layers = networks.init_mlp(jax.random.key(len(sizes)), sizes, 0.8)
        x = rng.normal(size=sizes[0])
        if kind == "td":
            expected = td.policy_mean(td.TDConfig(action_scale=tuple(scale)), layers, x)
        else:
            expected = srv.actor_mean(srv.SRVConfig(action_scale=tuple(scale)), layers, x)
        flat, packed = flat_layers(layers)
        out = np.zeros(2)
        _mlp(flat, packed, TD if kind == "td" else SRV, scale, x, np.zeros(2 * max(sizes)), out)
        np.testing.assert_allclose(out, np.asarray(expected), rtol=1e-9 if X64 else 2e-5, atol=1e-6)
