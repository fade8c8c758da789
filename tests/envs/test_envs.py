"""Gymnasium envs: the checker, determinism, equality with the task code, FuncEnv under jit/vmap,
make_vec, rendering."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import RTOL
from gymnasium.utils.env_checker import check_env

import armrl.envs
from armrl.envs.force_tracking import ForceTrackingFuncEnv
from armrl.envs.tracking import TrackingFuncEnv
from armrl.sim import plants
from armrl.tasks import force_tracking as ft


@pytest.fixture(scope="module", params=armrl.envs.ENV_IDS)
def env(request):
    return gymnasium.make(request.param, render_mode="rgb_array")


def test_check_env(env):
    check_env(env.unwrapped, skip_render_check=False)


def test_spaces_normalised_and_float32(env):
    assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert np.all(np.isfinite(env.observation_space.low))
    assert np.all(np.isfinite(env.observation_space.high))


def _rollout(env, actions):
    obs, _ = env.reset(seed=3)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append(np.append(obs, reward))
        if terminated or truncated:
            break
    return out


def test_same_seed_same_rollout(env):
    actions = np.random.default_rng(0).uniform(-1, 1, (40, *env.action_space.shape))
    first, second = _rollout(env, actions), _rollout(env, actions)
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_render_draws_an_image(env):
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.shape[0] > 100
    assert frame.std() > 0  # not a blank canvas


def test_force_env_equals_the_task_code_at_1ms():
    """Four 20 ms blocks of a held torque equal 80 calls of the paper-mode ``ft.step``."""
    env = gymnasium.make("armrl/ForceTracking-v0", contact_loss_grace=None)
    env.reset(seed=0)
    action = np.array([0.3, -0.2], np.float32)
    for _ in range(4):
        env.step(action)
    got = env.unwrapped.state.inner.task.plant
    params = ft.make_params("circle", 100.0)
    state, _ = ft.reset(params)
    torque = jnp.asarray(action) * jnp.array([1.0, 0.5])
    for _ in range(80):
        state, *_ = ft.step(params, state, torque)
    np.testing.assert_allclose(got.q, state.plant.q, rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(got.dq, state.plant.dq, rtol=RTOL, atol=1e-5)
    assert int(got.k) == int(state.plant.k) == 80


def test_tracking_env_with_zero_action_is_the_controller_alone():
    """Zero compensation: the env's per-block RMS equals ``run_alone``'s over the same steps."""
    from armrl.control.joint import paper_pid
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train.srv_tracking import run_alone

    func = TrackingFuncEnv(experiment=1)
    env = armrl.envs.OneLinkTrackingEnv()
    env.reset(seed=0)
    squared = []
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        squared.append(info["rms_error_deg_joint1"] ** 2 * func.period_steps)
        if terminated or truncated:
            break
    ours = np.sqrt(np.sum(squared) / func.task.theta_d.shape[0])
    alone = float(rms(run_alone(func.task, paper_pid()).e)[0])
    np.testing.assert_allclose(ours, alone, rtol=1e-4)


def test_funcenv_jit_vmap_equals_stateful_env():
    func = ForceTrackingFuncEnv()
    env = armrl.envs.ForceTrackingEnv()
    actions = np.random.default_rng(1).uniform(-1, 1, (3, 10, 2)).astype(np.float32)

    def rollout(a):
        def body(s, act):
            n = func.transition(s, act, None)
            return n, (func.observation(n), func.reward(s, act, n))

        return jax.lax.scan(body, func.initial(None), a)[1]

    obs, rewards = jax.jit(jax.vmap(rollout))(jnp.asarray(actions))
    for i in range(3):
        env.reset(seed=0)
        for k in range(10):
            o, r, terminated, _, _ = env.step(actions[i, k])
            np.testing.assert_allclose(o, obs[i, k], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(r, rewards[i, k], rtol=1e-6, atol=1e-6)
            if terminated:
                break


def test_make_vec_equals_single_envs_and_autoresets():
    vec = gymnasium.make_vec("armrl/ForceTracking-v0", num_envs=4)
    assert isinstance(vec, armrl.envs.base.ArmVectorEnv)
    single = gymnasium.make("armrl/ForceTracking-v0")
    actions = np.random.default_rng(2).uniform(-1, 1, (30, 4, 2)).astype(np.float32)
    obs, _ = vec.reset(seed=0)
    ended = np.zeros(4, bool)
    for k in range(30):
        obs, _, terminated, _, _ = vec.step(actions[k])
        if k == 0:
            first_obs = obs
        ended |= terminated
    assert ended.any()  # random torques fail quickly, so autoreset was exercised
    assert np.all(np.isfinite(obs))
    for i in range(4):
        single.reset(seed=0)
        o, *_ = single.step(actions[0, i])
        np.testing.assert_allclose(o, first_obs[i], rtol=1e-6, atol=1e-6)


def test_survival_reward_is_one_minus_cost_and_cost_form_is_minus_cost():
    a = np.array([0.1, 0.1], np.float32)
    survival = gymnasium.make("armrl/ForceTracking-v0")
    cost = gymnasium.make("armrl/ForceTracking-v0", reward="cost")
    survival.reset(seed=0)
    cost.reset(seed=0)
    r_survival, r_cost = survival.step(a)[1], cost.step(a)[1]
    assert 0.0 <= r_survival <= 1.0
    np.testing.assert_allclose(r_survival, 1.0 + r_cost, rtol=1e-6)


def test_contact_loss_terminates_when_the_arm_pulls_away():
    env = gymnasium.make("armrl/ForceTracking-v0", contact_loss_grace=0.05)
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, _, info = env.step(np.array([1.0, 1.0], np.float32))
        if terminated:
            break
    assert terminated
    assert info["reason"] in (ft.TrialEnd.CONTACT_LOSS, ft.TrialEnd.REINFORCEMENT)


def test_truncation_at_10_s_under_the_conventional_controller():
    """With the damped force controller (docs/paper-readings.md, "Force tracking,
    conventional") as base and no action, the trial runs 10 s."""
    env = gymnasium.make("armrl/ForceTracking-v0", base="pid")
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == 500
    assert info["abs_force_error"] < 0.1  # docs/paper-readings.md: about 0.04 N


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"stiffness": -1.0}, "stiffness"),
        ({"base": "pd"}, "base"),
        ({"reward": "profit"}, "reward"),
        ({"control_period": 0.0}, "control_period"),
        ({"task": {"surface": "square"}}, "surface"),
        ({"desired_force": {"kind": "steps", "times": [0.0], "values": [1, 2]}}, "desired_force"),
    ],
)
def test_bad_env_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        gymnasium.make("armrl/ForceTracking-v0", **kwargs)


STEPS = {"kind": "steps", "times": [0.0, 0.1], "values": [1.0, 1.5]}


def test_a_task_table_and_its_keywords_make_the_same_env():
    """``task={...}`` (a config's [task] table) and the same fields as keywords: one rollout."""
    table = {"surface": "disc", "stiffness": 300.0, "desired_force": STEPS, "duration": 0.2}
    rollouts = []
    for kwargs in ({"task": table}, table):
        env = gymnasium.make("armrl/ForceTracking-v0", base="pid", **kwargs)
        obs, _ = env.reset(seed=0)
        rows = [obs]
        while True:
            obs, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
            rows.append(obs)
            if terminated or truncated:
                break
        rollouts.append(np.array(rows))
    np.testing.assert_array_equal(rollouts[0], rollouts[1])
    # duration = 0.2 s: 10 blocks of 20 ms, then truncation.
    assert len(rollouts[0]) == 11 and truncated and not terminated


def test_the_observation_reads_a_stepped_desired_force():
    """Fd steps 1.0 -> 1.5 N at 0.1 s: the force error (obs[0] = Fd - F) jumps by the step
    (0.5 N, less what F moves in one 20 ms block) exactly at block 5, and not before."""
    env = gymnasium.make("armrl/ForceTracking-v0", base="pid", desired_force=STEPS)
    ref = gymnasium.make("armrl/ForceTracking-v0", base="pid", desired_force=1.0)
    errors = []
    for e in (env, ref):
        e.reset(seed=0)
        errors.append([e.step(np.zeros(2, np.float32))[0][0] for _ in range(6)])
    stepped, constant = np.array(errors)
    np.testing.assert_allclose(stepped[:4], constant[:4], atol=1e-6)
    assert 0.3 < stepped[4] - constant[4] <= 0.5 + 1e-6


def test_episode_gif(tmp_path):
    from armrl.envs.render import save_gif

    env = gymnasium.make("armrl/TwoLinkTracking-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frames = []
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
        frames.append(env.render())
    path = save_gif(frames, tmp_path / "episode.gif")
    assert path.read_bytes()[:6] == b"GIF89a"


def test_plant_failure_is_termination():
    func = TrackingFuncEnv(experiment=2)
    state = func.initial(None)
    bad = state.inner._replace(plant=state.inner.plant._replace(q=jnp.full(2, jnp.nan)))
    nxt = func.transition(state._replace(inner=bad), jnp.zeros(2), None)
    assert bool(func.terminal(nxt))
    assert int(plants.Failure.NON_FINITE) == 1


def test_module_prefixed_id_registers_on_demand():
    import subprocess
    import sys

    code = (
        "import gymnasium as g; e = g.make('armrl.envs:armrl/ForceTracking-v0'); "
        "print(type(e.unwrapped).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ForceTrackingEnv"
