"""Section 5's TD compensator at other settings: RMS error / the controller alone after the
preset's iterations (100 or 180), one deterministic run per seed.

    python scripts/td_compensator_sweep.py EXPERIMENT SEEDS A_MAX... ALPHA

e.g. ``python scripts/td_compensator_sweep.py 1 5 8 0.0003`` (a_max 8 N·m, actor step 3e-4) or
``python scripts/td_compensator_sweep.py 2 10 100 20 0.00002``. It runs what ``armrl
tracking --set 'methods=["td"]' --set td_torque_scale=[...] --set td_alpha=...`` runs
for the compensator, without the peers.
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

from armrl.tasks.trajectory_tracking import rms
from armrl.train import iterations as bt
from armrl.train import td_tracking as tdt
from armrl.train.srv_tracking import run_alone


def main() -> None:
    experiment, seeds = int(sys.argv[1]), int(sys.argv[2])
    *scale, alpha = (float(v) for v in sys.argv[3:])
    task, ctrl = bt.experiment_task(experiment)
    base = rms(run_alone(task, ctrl).e)
    cfg = tdt.td_config(task, False, alpha=alpha)._replace(action_scale=tuple(scale))
    iterations = 100 if experiment == 1 else 180
    keys = jax.vmap(jax.random.key)(jnp.arange(seeds, dtype=jnp.uint32))
    learn = jax.vmap(lambda k: tdt.learn_td(task, ctrl, cfg, k, iterations, 10)[0])
    states = jax.jit(learn)(keys)
    judge = jax.vmap(
        lambda s: tdt.td_iteration(task, ctrl, cfg, s, jax.random.key(0), 10, False)[1]
    )
    ratios = np.asarray(bt.ratio(jax.jit(judge)(states), base))
    for joint in range(ratios.shape[1]):
        r = ratios[:, joint]
        print(
            f"experiment {experiment}, a_max {scale}, alpha {alpha:g}, joint {joint + 1}: "
            f"{r.min():.3f}-{r.max():.3f} over {seeds} seeds, mean {r.mean():.3f}"
        )


if __name__ == "__main__":
    main()
