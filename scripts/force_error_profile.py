"""Where a trained force policy's error lies within its 10 s judged trial: mean |F - Fd| [N]
per second, for the base controller alone and for the learned policy of each seed.

    python scripts/force_error_profile.py CONFIG [--set key=value ...]

Trains as ``armrl train --config CONFIG`` does (the first stiffness of the config, its
seeds and budget, no null control), then replays the deterministic trial block by block.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from armrl import config as cfg
from armrl.experiments import force as eb
from armrl.learn import td
from armrl.tasks import force_blocks as fb
from armrl.train import blocks as bf


def per_second_error(setup: bf.ForceSetup, actor) -> np.ndarray:
    """Mean |F - Fd| [N] in each second of the deterministic trial (NaN once it has failed)."""
    learner = td.init(setup.learner, jax.random.key(0))._replace(actor=actor)

    def body(carry, _):
        state, feats, failed = carry
        action = td.act_deterministic(setup.learner, learner, feats)
        state, feats, _, now_failed, info = fb.step(setup.task, state, action, setup.period_steps)
        error = jax.numpy.where(failed, jax.numpy.nan, info.abs_force_error)
        return (state, feats, failed | now_failed), error

    state, feats = fb.reset(setup.task)
    carry = (state, feats, jax.numpy.zeros((), bool))
    errors = jax.lax.scan(body, carry, None, length=setup.trial_blocks)[1]
    return errors.reshape(10, -1).mean(axis=1)  # a second with a failure in it is NaN


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    args = parser.parse_args()
    config = cfg.load(cfg.ForceConfig, args.config, args.overrides)
    setup = eb.force_setup(config, config.task.stiffness[0])
    carry = bf.train_force(setup, list(range(config.seeds)), config.simulated_seconds, "", False)
    profile = jax.jit(lambda a: per_second_error(setup, a))
    untrained = td.init(setup.learner, jax.random.key(0)).actor  # outputs zero: the base alone
    rows = [("alone", profile(untrained))]
    rows += [
        (f"seed {i}", profile(jax.tree.map(lambda w, i=i: w[i], carry.learner.actor)))
        for i in range(config.seeds)
    ]
    print(f"base {config.base}, k = {config.task.stiffness[0]:g} N/m; mean |F - Fd| [N] per second")
    print("(nan: the trial failed by then; with no base, the policy 'alone' is zero torque)")
    print("policy   trial   0-1 s   1-10 s  " + " ".join(f"{s:>5d}" for s in range(10)))
    for name, e in rows:
        e = np.asarray(e)
        print(
            f"{name:8s} {np.mean(e):.4f}  {e[0]:.4f}  {np.mean(e[1:]):.4f}  "
            + " ".join(f"{v:.3f}" for v in e)
        )


if __name__ == "__main__":
    main()
