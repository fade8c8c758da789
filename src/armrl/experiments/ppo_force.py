"""PPO on force tracking (`armrl train --config force-ppo`): trained inside one compiled program
(``armrl.train.ppo_force``) on ``armrl/ForceTracking-v0``'s rules, judged by the success
criterion (10 s, mean |F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s) with the mean action; the
run, summary and policy header are ``armrl.experiments.compiled_force``'s.

Besides the final deterministic run, the relapse check is a deterministic run of the actor
after each of the last ``RELAPSE_UPDATES`` updates (``armrl.train.ppo_force``); with
``final_policy = "best"`` a seed keeps the one of those actors that passes its run with the
least mean |F - Fd| (``armrl.experiments.compiled_force.kept_actors``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from armrl.experiments import compiled_force as cf
from armrl.train import ppo_force as pf
from armrl.train import programs

KIND = "ppo-force"

#: Fields of a ``PPOForceConfig`` that ``ppo_setup`` does not read.
RUN_ONLY_FIELDS = {
    "seeds": True,
    "seeds_per_group": True,
    "simulated_seconds": True,
    "chunk_updates": True,
    "unseen_stiffness": True,
    "null_control": True,
    "final_policy": True,
    "task": {"stiffness"},
}

#: The numeric criteria of a force-ppo run (``armrl.experiments.compiled_force.criteria``):
#: what its summary holds and a sweep may optimise.
CRITERIA = cf.CRITERIA

#: Setup fields a ppo-force policy header's ``learner`` adds to PPO's constants.
HEADER_FIELDS = ("num_envs", "rollout_steps")


def _decays(config) -> bool:
    return config.learner.learning_rate_decay == "linear"


@programs.memoized(lambda config, stiffness, null_control=False: (
    type(config).__name__, config.model_dump_json(exclude=RUN_ONLY_FIELDS), float(stiffness),
    bool(null_control), config.simulated_seconds if _decays(config) else None,
))  # fmt: skip
def ppo_setup(config, stiffness: float, null_control: bool = False) -> pf.PPOSetup:
    """The run of a ``PPOForceConfig`` at one stiffness (of its null control where
    ``null_control``); equal configurations get the same setup object, and so the same compiled
    programs. A linear ``learning_rate_decay`` runs over the budget's updates."""
    env = cf.force_env(config, stiffness)
    params = cf.block_task(config, stiffness)
    learner = config.learner
    setup = pf.PPOSetup(
        env,
        params,
        learner.ppo_config(env.n_obs(params))._replace(null_control=null_control),
        learner.num_envs,
        learner.rollout_steps,
        config.max_trials,
    )
    if _decays(config):
        decay = setup.updates(config.simulated_seconds)
        setup = setup._replace(learner=setup.learner._replace(decay_updates=decay))
    return setup


def policy_header(config, setup: pf.PPOSetup, stiffness: float, seed: int) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's PPO force policy."""
    learner = cf.learner_header(config, setup, HEADER_FIELDS)
    return cf.policy_header(config, setup, stiffness, seed, KIND, learner)


def policy_arrays(params) -> dict[str, np.ndarray]:
    """One seed's PPO parameters as a policy file's arrays: the actor ``layer<i>/w``, ``/b``,
    the critic ``critic/layer<i>/...`` and ``log_std``."""
    from armrl.policy import force as force_policy

    arrays = force_policy.named_arrays(params.actor)
    arrays.update({f"critic/{k}": v for k, v in force_policy.named_arrays(params.critic).items()})
    arrays["log_std"] = np.asarray(params.log_std)
    return arrays


def criteria_names(config) -> tuple[str, ...]:
    """The criteria a ``PPOForceConfig`` run's summary holds (the registry's ``criteria``)."""
    return CRITERIA


LEARNER = cf.CompiledForceLearner(
    "ppo",
    KIND,
    ppo_setup,
    pf.LOOP,
    lambda config: config.chunk_updates,
    lambda carry: carry.learner.params.actor,
    HEADER_FIELDS,
    policy_arrays,
    CRITERIA,
    pf.snapshot_actors,
)


def run_ppo_force(out, config, progress: bool = True) -> dict[str, Path]:
    """Train PPO at each stiffness; judge; write the run (``compiled_force.run_compiled_force``)."""
    return cf.run_compiled_force(out, config, LEARNER, progress)
