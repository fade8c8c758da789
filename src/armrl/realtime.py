"""A per-step learner for a real control loop (e.g. 1 kHz), loaded from a training checkpoint.

``RealtimeSRV.step(observation, reward)`` is one compiled call: it learns from the reward that
followed the previous action (eqs. 2-8), then returns the next action (eqs. 1, 12), saturated
at the torque limits. ``act`` alone is the deterministic policy (no exploration, no learning).
The learner state and the stream position live on the device in one packed array and a
counter that each call replaces in place (their buffers are donated); the inputs go in one
preallocated vector. A call therefore allocates nothing that grows. The exploration noise of
call n is ``srv.counter_draw(key, n)``: the same stream as training, so a loop can be replayed
exactly.

Failure: a reward of 1 or more is eq. 17's failure signal. The call that receives it returns
zero torque, sets ``failed`` and stops learning until ``reset()``, which the loop calls once
the plant is back at its start (the paper's reset, weights kept).

Latency settings that matter on a CPU (docs/realtime.md): pin the process to one core
(``taskset -c 1``), set ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false``, and call ``warmup()``
before the loop.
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
        n_out = len(config.action_scale)
        limit = config.action_scale if torque_limit is None else torque_limit
        self._limit = jnp.asarray(np.asarray(limit, np.float32))
        self._key = key
        self.failed = False
        self._has_previous = False  # no action yet to learn from
        self._device = (flat, jnp.uint32(start_step))
        self._inputs = np.zeros(config.n_inputs + 2, np.float32)  # observation, reward, learn
        self._zeros = np.zeros(n_out, np.float32)
        # jit's C++ fast path dispatches faster than a pre-compiled executable (measured: 7 vs
        # 12 us for a trivial call); ``warmup`` compiles both before the loop.
        self._step = jax.jit(self._step_impl, donate_argnums=0)
        self._act = jax.jit(self._act_impl)

    @classmethod
    def from_checkpoint(
        cls, run: str | Path, seed: int = 0, torque_limit: np.ndarray | None = None
    ) -> RealtimeSRV:
        """The learner of seed index ``seed`` at the end of an `armrl force-tracking` run."""
        from armrl.errors import ConfigError
        from armrl.experiments_force import load_run

        conf, learner_cfg, carry = load_run(Path(run))
        if not 0 <= seed < conf.seeds:
            raise ConfigError("seed", seed, f"the run has seeds 0..{conf.seeds - 1}")
        pick = jax.tree.map(lambda x: x[seed], carry)
        return cls(learner_cfg, pick.learner, pick.key, torque_limit, int(pick.step))

    def _step_impl(self, device, inputs):
        flat, n = device
        state = self._unravel(flat)
        obs, reward, learn = inputs[:-2], inputs[-2], inputs[-1] > 0.5
        noise, _ = srv.counter_draw(self.config, self._key, n)
        _, sign = srv.counter_draw(self.config, self._key, n - 1)  # the update is period n-1's
        learned = srv.update_with_sign(self.config, state, reward, sign)
        state = jax.tree.map(lambda a, b: jnp.where(learn, a, b), learned, state)
        action, state = srv.act_with_noise(self.config, state, obs, noise)
        clipped = jnp.clip(action, -self._limit, self._limit)
        return (ravel_pytree(state)[0], n + jnp.uint32(1)), clipped

    def _act_impl(self, flat, obs):
        mean = srv.act_deterministic(self.config, self._unravel(flat), obs)
        return jnp.clip(mean, -self._limit, self._limit)

    def warmup(self) -> None:
        """Compile and run both calls once, so that compilation never happens inside the loop;
        the learner state is left as it was."""
        self.act(np.zeros(self.config.n_inputs, np.float32))
        flat, n = self._device
        saved = (flat.copy(), n.copy()), self.failed, self._has_previous
        self.step(np.zeros(self.config.n_inputs, np.float32), 0.0, learn=False)
        self._device, self.failed, self._has_previous = saved

    def step(self, observation: np.ndarray, reward: float, learn: bool = True) -> np.ndarray:
        """Learn from ``reward`` (the r that followed the previous action), return the next
        torque [N·m]. The first call after construction or ``reset`` does not learn."""
        if self.failed or reward >= 1.0:
            self.failed = True
            return self._zeros.copy()
        inputs = self._inputs
        inputs[:-2] = observation
        inputs[-2] = reward
        inputs[-1] = 1.0 if (learn and self._has_previous) else 0.0
        self._device, action = self._step(self._device, inputs)
        self._has_previous = True
        return np.asarray(action)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic policy mu(x) [N·m], saturated; no exploration, no learning."""
        return np.asarray(self._act(self._device[0], np.asarray(observation, np.float32)))

    def reset(self) -> None:
        """After the plant has been reset: accept rewards again (the weights are kept); the next
        call does not learn, as there is no previous action of this trial."""
        self.failed = False
        self._has_previous = False

    @property
    def state(self) -> srv.SRVState:
        return self._unravel(self._device[0])
