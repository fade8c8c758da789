"""A per-step learner for a real control loop (e.g. 1 kHz), loaded from a training checkpoint.

``RealtimeSRV.step(observation, reward)`` is one compiled call: it learns from the reward that
followed the previous action (eqs. 2-8), then returns the next action (eqs. 1, 12), saturated
at the torque limits. ``act`` alone is the deterministic policy (no exploration, no learning).
The learner state lives in one packed device array that each call replaces in place (its buffer
is donated), so a call allocates nothing that grows. The exploration noise of call n is drawn
from ``fold_in(key, n)``: the same stream as training, so a loop can be replayed exactly.

Failure: a reward of 1 or more is eq. 17's failure signal. The call that receives it returns
zero torque, sets ``failed`` and stops learning until ``reset()``, which the loop calls once
the plant is back at its start (the paper's reset, weights kept).

Latency settings that matter on a CPU (see docs/realtime.md): pin the process to one core
(``taskset -c 1``), ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false``, and call ``warmup()``
before the loop so that compilation never happens inside it.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from armrl.learners import srv


class RealtimeSRV:
    def __init__(
        self,
        config: srv.SRVConfig,
        state: srv.SRVState,
        key: jax.Array,
        torque_limit: np.ndarray | None = None,
        start_step: int = 0,
    ):
        self.config = config
        flat, self._unravel = ravel_pytree(state)
        self._state = flat
        self._key = key
        self._n = np.uint32(start_step)
        limit = np.asarray(
            config.action_scale if torque_limit is None else torque_limit, np.float32
        )
        self._limit = jnp.asarray(limit)
        self.failed = False
        self._has_previous = False  # no action yet to learn from
        self._step = jax.jit(self._step_impl, donate_argnums=0)
        self._act = jax.jit(self._act_impl)

    @classmethod
    def from_checkpoint(
        cls, run: str | Path, seed: int = 0, torque_limit: np.ndarray | None = None
    ) -> RealtimeSRV:
        """The learner of seed index ``seed`` at the end of an `armrl force-tracking` run."""
        from armrl import config as cfg
        from armrl.experiments_force import build_section4, init_carry
        from armrl.runs import load_checkpoint

        run = Path(run)
        conf = cfg.load(cfg.ForceTrackingConfig, run / "config.toml")
        task, learner_cfg, _ = build_section4(conf)
        keys = jax.vmap(jax.random.key)(jnp.arange(conf.seeds, dtype=jnp.uint32))
        template = (
            jax.vmap(lambda k: init_carry(task, learner_cfg, k))(keys),
            [np.zeros((0, 5))] * conf.seeds,
        )
        (carry, _), _ = load_checkpoint(run / "checkpoint.npz", template)
        if not 0 <= seed < conf.seeds:
            from armrl.errors import ConfigError

            raise ConfigError("seed", seed, f"the run has seeds 0..{conf.seeds - 1}")
        pick = jax.tree.map(lambda x: x[seed], carry)
        return cls(learner_cfg, pick.learner, pick.key, torque_limit, int(pick.step))

    def _step_impl(self, flat, obs, reward, learn, key, n):
        state = self._unravel(flat)
        noise, _ = srv.counter_draw(self.config, key, n)
        _, sign = srv.counter_draw(self.config, key, n - 1)  # the update belongs to period n-1
        learned = srv.update_with_sign(self.config, state, reward, sign)
        state = jax.tree.map(lambda a, b: jnp.where(learn, a, b), learned, state)
        action, state = srv.act_with_noise(self.config, state, obs, noise)
        return ravel_pytree(state)[0], jnp.clip(action, -self._limit, self._limit)

    def _act_impl(self, flat, obs):
        mean = srv.act_deterministic(self.config, self._unravel(flat), obs)
        return jnp.clip(mean, -self._limit, self._limit)

    def warmup(self) -> None:
        """Compile both calls now, outside the control loop (the state is left unchanged)."""
        obs = np.zeros(self.config.n_inputs, np.float32)
        jax.block_until_ready(self._act(self._state, obs))
        saved = (self._state.copy(), self._n, self.failed, self._has_previous)
        self.step(obs, 0.0, learn=False)
        self._state, self._n, self.failed, self._has_previous = saved

    def step(self, observation: np.ndarray, reward: float, learn: bool = True) -> np.ndarray:
        """Learn from ``reward`` (the r that followed the previous action), return the next
        torque [N·m]. The first call of a trial should pass ``learn=False``."""
        if self.failed:
            return np.zeros(len(self.config.action_scale), np.float32)
        if reward >= 1.0:
            self.failed = True
            return np.zeros(len(self.config.action_scale), np.float32)
        learn = learn and self._has_previous
        self._state, action = self._step(
            self._state, observation, np.float32(reward), np.bool_(learn), self._key, self._n
        )
        self._has_previous = True
        self._n = np.uint32(self._n + 1)
        return np.asarray(action)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic policy mu(x) [N·m], saturated; no exploration, no learning."""
        return np.asarray(self._act(self._state, observation))

    def reset(self) -> None:
        """After the plant has been reset: accept rewards again (the weights are kept); the next
        call does not learn, as there is no previous action of this trial."""
        self.failed = False
        self._has_previous = False

    @property
    def state(self) -> srv.SRVState:
        return self._unravel(self._state)
