"""The training loop: chunking does not change the numbers, an interrupted run resumes to the
same carry, and seeds share one compilation."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import config as cfg
from armrl.experiments import force as ef
from armrl.train import blocks as bf
from armrl.train import engine


def _setup():
    # 100 recorded trials, as in the suite's force runs (conftest.FORCE_SHAPE): with 500-block
    # chunks on 2 seeds the chunk is the program those runs compile
    config = cfg.load(cfg.ForceConfig, "force-td", ["max_trials=100"])
    return ef.force_setup(config, 100.0)


def test_fixed_chunks_cut_a_run_into_equal_chunks_and_a_tail():
    sizes = []

    def chunk_of(n):
        sizes.append(n)
        return lambda carry: carry + n

    advance = engine.fixed_chunks(chunk_of, total=10, size=4)
    carry, done = 0, 0
    while done < 10:
        carry, _, n = advance(carry, done)
        done += n
    assert carry == 10 and sizes == [4, 2]  # each length compiled once


def test_chunk_length_and_interruption_leave_the_numbers_as_they_are(tmp_path, monkeypatch):
    setup = _setup()
    seconds = 6.0  # 1200 blocks of 5 ms
    whole = bf.train_force(setup, [0, 1], seconds, "", False, chunk_blocks=1200)
    chunked = bf.train_force(setup, [0, 1], seconds, "", False, chunk_blocks=500)
    jax.tree.map(np.testing.assert_array_equal, whole.metrics, chunked.metrics)
    jax.tree.map(np.testing.assert_array_equal, whole.learner.actor, chunked.learner.actor)
    ckpt = tmp_path / "c.ckpt"
    reports = []

    class Stop(Exception):
        pass

    def report(done, text):  # the progress bar's call after each chunk: stop after two
        reports.append(done)
        if len(reports) == 2:
            raise Stop

    monkeypatch.setattr("armrl.progress.Progress", lambda *args, **kwargs: report)
    with pytest.raises(Stop):
        bf.train_force(setup, [0, 1], seconds, "", True, ckpt, "id", chunk_blocks=500)
    monkeypatch.undo()
    assert ckpt.is_file() and reports == [500, 1000]
    resumed = bf.train_force(setup, [0, 1], seconds, "", False, ckpt, "id", chunk_blocks=500)
    jax.tree.map(np.testing.assert_array_equal, resumed.metrics, whole.metrics)
    jax.tree.map(np.testing.assert_array_equal, resumed.snapshots, whole.snapshots)
    with pytest.raises(cfg.ConfigError, match="another configuration"):
        bf.train_force(setup, [0, 1], seconds, "", False, ckpt, "other", chunk_blocks=500)


def test_seeds_share_one_compilation():
    setup = _setup()
    chunk = jax.jit(jax.vmap(lambda c: bf.train_chunk(setup, c, 50)))
    for seeds in ([0, 1], [7, 9], [123, 4]):
        keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
        carry = jax.jit(jax.vmap(lambda k: bf.init_carry(setup, k)))(keys)
        jax.block_until_ready(chunk(carry))
    assert chunk._cache_size() == 1
