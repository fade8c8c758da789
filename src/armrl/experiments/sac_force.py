"""SAC on force tracking (`armrl train --config force-sac`): trained inside one compiled program
(``armrl.train.sac_force``) on ``armrl/ForceTracking-v0``'s rules, judged by the success
criterion (10 s, mean |F - Fd| <= 0.1 N, mean |V - Vd| <= 0.5 cm/s) with the deterministic
action tanh(m(x)); the run, summary and policy header are ``armrl.experiments.compiled_force``'s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import numpy as np

from armrl.envs.force_jax import make_env
from armrl.experiments import compiled_force as cf
from armrl.experiments.force import task_json
from armrl.experiments.ppo_force import block_task
from armrl.train import programs
from armrl.train import sac_force as sf

KIND = "sac-force"

#: Fields of a ``SACForceConfig`` that ``sac_setup`` does not read.
RUN_ONLY_FIELDS = {
    "seeds": True,
    "simulated_seconds": True,
    "chunk_iterations": True,
    "unseen_stiffness": True,
    "task": {"stiffness"},
}


@programs.memoized(lambda config, stiffness: (
    type(config).__name__, config.model_dump_json(exclude=RUN_ONLY_FIELDS),
    float(stiffness), float(config.simulated_seconds),
))  # fmt: skip
def sac_setup(config, stiffness: float) -> sf.SACSetup:
    """The run of a ``SACForceConfig`` at one stiffness, its buffer capped at the budget's
    transitions (the numbers of SB3's 1e6 buffer where that holds more); equal configurations
    get the same setup object, and so the same compiled programs."""
    k_range = config.train_stiffness_range
    draw = config.train_desired_force
    learner = config.learner
    env = make_env(
        task_json(config.task, stiffness),
        config.control_period,
        tuple(learner.torque_scale),
        "survival",
        None if k_range is None else tuple(k_range),
        None if draw is None else (draw.low, draw.high, draw.segments, draw.min_hold),
    )
    params = block_task(config, stiffness)
    setup = sf.SACSetup(
        env,
        params,
        learner.sac_config(env.n_obs(params)),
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
    learner: dict[str, Any] = {
        k: list(v) if isinstance(v, tuple) else v for k, v in setup.learner._asdict().items()
    }
    learner["action_scale"] = list(config.learner.torque_scale)
    for name in ("num_envs", "buffer_size", "learning_starts", "gradient_steps"):
        learner[name] = getattr(setup, name)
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


def write_policies(folder: Path, config, setup: sf.SACSetup, carry, seeds, stiffness) -> None:
    """One policy file per seed, ``folder/seed<N>.policy`` (``armrl.policy``)."""
    from armrl import policy

    for i, seed in enumerate(seeds):
        params = jax.tree.map(lambda w, i=i: w[i], carry.learner.params)
        header = policy_header(config, setup, stiffness, seed)
        policy.save(Path(folder) / f"seed{seed}.policy", header, policy_arrays(params))


def _train(setup, seeds, config, label, progress, checkpoint, run_id):
    return sf.train(
        setup,
        seeds,
        config.simulated_seconds,
        label,
        progress,
        checkpoint=checkpoint,
        run_id=run_id,
        chunk_iterations=config.chunk_iterations,
    )


LEARNER = cf.CompiledForceLearner(
    "sac",
    sac_setup,
    _train,
    sf.judge,
    lambda carry: carry.learner.params.actor,
    write_policies,
)


def run_sac_force(out, config, progress: bool = True) -> dict[str, Path]:
    """Train SAC at each stiffness; judge; write the run (``compiled_force.run_compiled_force``)."""
    return cf.run_compiled_force(out, config, LEARNER, block_task, progress)
