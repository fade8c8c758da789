"""PPO's loop on force tracking (armrl.train.ppo_force): same seed, same numbers, whatever the
chunks; the trial records are the env's."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from armrl.envs import force_jax
from armrl.learn import ppo
from armrl.train import blocks as bf
from armrl.train import compiled
from armrl.train import ppo_force as pf


def _setup() -> pf.PPOSetup:
    env = force_jax.make_env(contact_loss_grace=0.1, stiffness_range=(50.0, 500.0))
    params = env.default_params
    config = ppo.PPOConfig(n_inputs=env.n_obs(params), hidden=(16,), epochs=2, minibatches=2)
    return pf.PPOSetup(env, params, config, num_envs=2, rollout_steps=32, max_trials=40)


SETUP = _setup()
SECONDS = 4 * SETUP.block_seconds * SETUP.num_envs * SETUP.rollout_steps  # 4 updates


def test_the_same_seeds_give_the_same_numbers_in_any_chunks():
    one = compiled.train(pf.LOOP, SETUP, [0, 1], SECONDS, "", False, chunk=4)
    two = compiled.train(pf.LOOP, SETUP, [0, 1], SECONDS, "", False, chunk=3)  # chunks of 3 and 1
    jax.tree.map(np.testing.assert_array_equal, one._replace(key=None), two._replace(key=None))
    np.testing.assert_array_equal(jax.random.key_data(one.key), jax.random.key_data(two.key))
    assert int(one.learner.updates[0]) == 4
    # the ring of actor snapshots: update u in slot u - 1, the last one the final actor
    last = jax.tree.map(lambda s: s[:, 3], one.snapshots)
    jax.tree.map(np.testing.assert_array_equal, last, one.learner.params.actor)
    unused = jax.tree.leaves(jax.tree.map(lambda s: s[:, 4:], one.snapshots))
    assert all(not np.any(np.asarray(w)) for w in unused)
    assert np.asarray(one.steps).tolist() == [4 * 2 * 32] * 2
    # another seed, other numbers
    w0, w1 = (np.asarray(one.learner.params.actor[0][0][i]) for i in (0, 1))
    assert not np.array_equal(w0, w1)


@pytest.mark.slow
def test_seed_groups_give_each_seed_its_groups_numbers():
    """``seeds_per_group=1`` on 2 seeds: two groups of one (run on JAX's devices in turn),
    each seed's carry that of its own one-seed run, put back in seed order."""
    grouped = compiled.train(pf.LOOP, SETUP, [0, 1], SECONDS, "", False, seeds_per_group=1)
    assert compiled.seed_index(3, 1).tolist() == [[0], [1], [2]]
    assert compiled.seed_index(10, 5).tolist() == [list(range(5)), list(range(5, 10))]
    assert compiled.seed_index(3).tolist() == [[0, 1, 2]]
    for i, seed in enumerate([0, 1]):
        alone = compiled.train(pf.LOOP, SETUP, [seed], SECONDS, "", False)
        mine = jax.tree.map(lambda x, i=i: x[i : i + 1], grouped._replace(key=None))
        jax.tree.map(np.testing.assert_array_equal, mine, alone._replace(key=None))


def test_the_recorded_trials_are_the_envs_trials():
    carry = compiled.train(pf.LOOP, SETUP, [3], SECONDS, "", False)
    n = int(carry.trial[0])
    rows = np.asarray(carry.metrics[0, :n])
    assert 4 <= n <= SETUP.max_trials
    # every trial ended (a failure or 10 s), and lived what its end code says
    full = np.asarray(bf.full_trial(rows))
    assert np.all(full | (rows[:, 4] > 0))
    assert np.all((rows[:, 0] > 0) & (rows[:, 0] <= 10.0 + 1e-6))
    assert np.all((rows[:, 3] >= 0) & (rows[:, 3] <= 1))
    # with this little learning no trial succeeds: the first-success record stays empty
    assert not np.any(np.asarray(bf.passes(rows)))
    assert int(carry.first_success_steps[0]) == -1 and int(carry.first_success_trial[0]) == -1


def test_the_deterministic_trial_is_the_mean_actions_run_of_the_env():
    state = ppo.init(SETUP.learner, jax.random.key(0))
    actor = state.params.actor
    row = np.asarray(jax.jit(lambda a: compiled.deterministic_trial(SETUP, a))(actor))
    env = force_jax.ForceTrackingJaxEnv(SETUP.env.func_env)
    obs, s = env.reset(SETUP.params, jax.random.key(0))
    step = jax.jit(lambda s, a: env.step(SETUP.params, s, a, jax.random.key(0)))
    for _ in range(env.episode_blocks):
        obs, s, _, done, info = step(s, ppo.policy_mean(actor, obs))
        if done:
            break
    np.testing.assert_allclose(row, np.asarray(info.trial_row), rtol=1e-6, atol=1e-7)
