"""SAC's loop on force tracking (armrl.train.sac_force): same seed, same numbers, whatever the
chunks; the replay buffer is circular and holds the env's transitions."""

from __future__ import annotations

import functools

import jax
import numpy as np

from armrl.envs import force_jax
from armrl.learn import sac
from armrl.train import compiled
from armrl.train import sac_force as sf


def _setup() -> sf.SACSetup:
    env = force_jax.make_env(contact_loss_grace=0.1, stiffness_range=(50.0, 500.0))
    params = env.default_params
    config = sac.SACConfig(n_inputs=env.n_obs(params), hidden=(16,), batch_size=16)
    return sf.SACSetup(
        env, params, config, num_envs=2, buffer_size=50, learning_starts=10, max_trials=40
    )


SETUP = _setup()
ITERATIONS = 40  # 80 transitions into a buffer of 50: it wraps
SECONDS = ITERATIONS * SETUP.block_seconds * SETUP.num_envs


@functools.cache
def _train(iterations: int, chunk: int):
    """Seeds 0 and 1 for ``iterations`` in chunks of ``chunk``: both tests run the chunk
    programs of 40, 15 and 10 iterations, each compiled once."""
    seconds = iterations * SETUP.block_seconds * SETUP.num_envs
    return compiled.train(sf.LOOP, SETUP, [0, 1], seconds, "", False, chunk=chunk)


def test_the_same_seeds_give_the_same_numbers_in_any_chunks():
    one = _train(ITERATIONS, 40)
    two = _train(ITERATIONS, 15)  # 15, 15 and 10
    jax.tree.map(np.testing.assert_array_equal, one._replace(key=None), two._replace(key=None))
    np.testing.assert_array_equal(jax.random.key_data(one.key), jax.random.key_data(two.key))
    assert np.asarray(one.steps).tolist() == [80, 80]
    assert np.asarray(one.stored).tolist() == [80, 80]
    # learning starts after 10 env steps (5 iterations): 35 updates
    assert np.asarray(one.learner.updates).tolist() == [35, 35]
    w0, w1 = (np.asarray(one.learner.params.actor[0][0][i]) for i in (0, 1))
    assert not np.array_equal(w0, w1)  # another seed, other numbers


def test_the_buffer_is_circular_and_holds_the_envs_transitions():
    # transition t = 2 i + c (iteration i, copy c) goes to slot t % 50
    filled = _train(25, 15)  # 15 and 10
    wrapped = _train(ITERATIONS, 40)
    a, b = (jax.tree.map(lambda x: np.asarray(x[0]), c.buffer) for c in (filled, wrapped))
    # slots 30-49 still hold transitions 30-49; slots 0-29 now hold 50-79
    jax.tree.map(lambda x, y: np.testing.assert_array_equal(x[30:], y[30:]), a, b)
    assert not np.array_equal(a.obs[:30], b.obs[:30])
    # a transition's next obs is its copy's next obs (slot + 2) unless its trial failed there
    for s in [*range(0, 28), *range(30, 48)]:
        if not b.terminated[s]:
            np.testing.assert_array_equal(b.next_obs[s], b.obs[s + 2])
    assert np.all(np.abs(b.action) < 1) and set(np.unique(b.terminated)) <= {0.0, 1.0}
