"""SAC on force tracking (`armrl train --config force-sac`): trained inside one compiled program
(``armrl.train.sac_force``) on ``armrl/ForceTracking-v0``'s rules, judged by the success
criterion (10 s, mean |F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s) with the deterministic
action tanh(m(x)); the run, summary and policy header are ``armrl.experiments.compiled_force``'s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from armrl.experiments import compiled_force as cf
from armrl.train import programs
from armrl.train import sac_force as sf

KIND = "sac-force"

#: Fields of a ``SACForceConfig`` that ``sac_setup`` does not read.
RUN_ONLY_FIELDS = {
    "seeds": True,
    "seeds_per_group": True,
    "simulated_seconds": True,
    "chunk_iterations": True,
    "unseen_stiffness": True,
    "null_control": True,
    "task": {"stiffness"},
}

#: The numeric criteria of a force-sac run (``armrl.experiments.compiled_force.criteria``):
#: what its summary holds and a sweep may optimise (all but PPO's relapse check).
CRITERIA = tuple(name for name in cf.CRITERIA if name != "relapse_pass_rate")

#: Setup fields a sac-force policy header's ``learner`` adds to SAC's constants.
HEADER_FIELDS = ("num_envs", "buffer_size", "learning_starts", "gradient_steps")


@programs.memoized(lambda config, stiffness, null_control=False: (
    type(config).__name__, config.model_dump_json(exclude=RUN_ONLY_FIELDS),
    float(stiffness), float(config.simulated_seconds), bool(null_control),
))  # fmt: skip
def sac_setup(config, stiffness: float, null_control: bool = False) -> sf.SACSetup:
    """The run of a ``SACForceConfig`` at one stiffness (of its null control where
    ``null_control``), its buffer capped at the budget's
    transitions (the numbers of SB3's 1e6 buffer where that holds more); equal configurations
    get the same setup object, and so the same compiled programs."""
    env = cf.force_env(config, stiffness)
    params = cf.block_task(config, stiffness)
    learner = config.learner
    setup = sf.SACSetup(
        env,
        params,
        learner.sac_config(env.n_obs(params))._replace(null_control=null_control),
        learner.num_envs,
        1,
        learner.learning_starts,
        learner.gradient_steps,
        config.max_trials,
    )
    budget = setup.iterations(config.simulated_seconds) * setup.num_envs
    return setup._replace(buffer_size=min(learner.buffer_size, budget))


def policy_header(config, setup: sf.SACSetup, stiffness: float, seed: int) -> dict[str, Any]:
    """The ``armrl.policy`` header of one seed's SAC force policy."""
    learner = cf.learner_header(config, setup, HEADER_FIELDS)
    return cf.policy_header(config, setup, stiffness, seed, KIND, learner)


def policy_arrays(params) -> dict[str, np.ndarray]:
    """One seed's SAC parameters as a policy file's arrays: the actor (trunk and mean head)
    ``layer<i>/w``, ``/b``, the log-std head ``log_std_head/w``, ``/b``, the critics
    ``critic<j>/layer<i>/...``, their targets ``target<j>/layer<i>/...`` and ``log_alpha``."""
    from armrl.learn import networks

    arrays = networks.named_arrays(params.actor)
    arrays["log_std_head/w"], arrays["log_std_head/b"] = map(np.asarray, params.log_std_head)
    for j, (q, t) in enumerate(zip(params.critics, params.targets, strict=True), start=1):
        arrays.update(networks.named_arrays(q, f"critic{j}/"))
        arrays.update(networks.named_arrays(t, f"target{j}/"))
    arrays["log_alpha"] = np.asarray(params.log_alpha).reshape(1)
    return arrays


def criteria_names(config) -> tuple[str, ...]:
    """The criteria a ``SACForceConfig`` run's summary holds (the registry's ``criteria``)."""
    return CRITERIA


LEARNER = cf.CompiledForceLearner(
    "sac",
    KIND,
    sac_setup,
    sf.LOOP,
    lambda config: config.chunk_iterations,
    lambda carry: carry.learner.params.actor,
    HEADER_FIELDS,
    policy_arrays,
    CRITERIA,
)


def run_sac_force(out, config, progress: bool = True) -> dict[str, Path]:
    """Train SAC at each stiffness; judge; write the run (``compiled_force.run_compiled_force``)."""
    return cf.run_compiled_force(out, config, LEARNER, progress)
