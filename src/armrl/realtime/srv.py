"""A per-step learner for a real control loop (e.g. 1 kHz), loaded from a training checkpoint.

``step(observation, reward)`` learns from the reward that followed the previous action
(eqs. 2-8), then returns the next action (eqs. 1, 12), saturated at the torque limits. ``act``
alone is the deterministic policy (no exploration, no learning).

Two implementations of the same interface:

* ``RealtimeSRV`` (the default) runs the step as one compiled numba loop over a packed float64
  state (`armrl.realtime.srv_kernel`): about a microsecond of work and no allocation per call.
* ``JaxRealtimeSRV`` runs it as one jitted JAX call with a donated state: the training code
  itself, but a JAX call from Python costs 11-23 us before any work (docs/realtime.md).

Both draw the exploration noise of call n from ``srv.counter_draw(key, n)``, the stream of
training, so a loop can be replayed exactly and equals the training step for the same inputs
(``tests/realtime/test_realtime_srv.py``). ``RealtimeSRV`` draws it ``noise_block`` calls at a
time, in one JAX call: one call in ``noise_block`` pays that draw (``refill``; measured in
benchmarks/bench_realtime.py).

Failure: a reward of 1 or more is eq. 17's failure signal. The call that receives it returns
zero torque, sets ``failed`` and stops learning until ``reset()``, which the loop calls once
the plant is back at its start (the paper's reset, weights kept). A non-finite reward,
observation or action is a failure too (``failure_reason`` says which); the torque is then 0.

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

from armrl.learn import srv


def _load_seed(run: str | Path, seed: int):
    from armrl.errors import ConfigError
    from armrl.experiments.paper_force import load_run

    conf, learner_cfg, carry = load_run(Path(run))
    if not 0 <= seed < conf.seeds:
        raise ConfigError("seed", seed, f"the run has seeds 0..{conf.seeds - 1}")
    pick = jax.tree.map(lambda x: x[seed], carry)
    return learner_cfg, pick.learner, pick.key, int(pick.step)


class _FailSafe:
    """What both controllers share: the failure latch, ``reset`` and loading from a run."""

    failed: bool = False
    failure_reason: str | None = None
    _has_previous: bool = False  # no action yet to learn from

    @classmethod
    def from_checkpoint(
        cls, run: str | Path, seed: int = 0, torque_limit: np.ndarray | None = None, **kwargs
    ):
        """The learner of seed index ``seed`` at the end of an `armrl force-tracking` run."""
        config, learner, key, step = _load_seed(run, seed)
        return cls(config, learner, key, torque_limit, step, **kwargs)

    def _refuses(self, reward: float) -> bool:
        """True if this call must return zero torque: already failed, or ``reward`` is eq.
        17's failure (r >= 1) or not finite, which latches the failure."""
        if self.failed:
            return True
        if reward < 1.0:
            return False
        self.failed = True
        self.failure_reason = "reinforcement" if reward >= 1.0 else "non_finite"
        return True

    def reset(self) -> None:
        """After the plant has been reset: accept rewards again (the weights are kept); the next
        call does not learn, as there is no previous action of this trial."""
        self.failed = False
        self.failure_reason = None
        self._has_previous = False


class RealtimeSRV(_FailSafe):
    """The SRV learner for a real-time loop: one numba call per period (see the module doc)."""

    def __init__(
        self,
        config: srv.SRVConfig,
        state: srv.SRVState,
        key: jax.Array,
        torque_limit: np.ndarray | None = None,
        start_step: int = 0,
        noise_block: int = 4096,
    ):
        from armrl.realtime import srv_kernel as kernel
        from armrl.train.srv_force import draws

        if noise_block < 1:
            raise ValueError(f"noise_block: {noise_block}; must be >= 1")
        self.config = config
        self._kernel = kernel
        flat, self._unravel = ravel_pytree(state)
        self._dtype = flat.dtype
        self._s = np.asarray(flat, np.float64).copy()
        n_out = len(config.action_scale)
        sizes = (config.n_inputs, *config.hidden, n_out)
        self._layout = kernel.make_layout(sizes)
        if kernel.state_size(self._layout) != self._s.size:
            raise ValueError(
                f"state: {self._s.size} numbers; the config needs {kernel.state_size(self._layout)}"
            )
        self._hyper = np.array([float(getattr(config, f)) for f in kernel.HYPER_FIELDS], np.float64)
        self._scale = np.asarray(config.action_scale, np.float64)
        limit = config.action_scale if torque_limit is None else torque_limit
        self._limit = np.broadcast_to(np.asarray(limit, np.float64), (n_out,)).copy()
        self._scratch = kernel.scratch(self._layout)
        self._obs = np.zeros(config.n_inputs)
        self._out = np.zeros(n_out)
        self._act_out = np.zeros(n_out)
        self._zeros = np.zeros(n_out)
        self._key = key
        self._n = start_step  # the stream position of the next call
        self._block = noise_block
        self._draw = jax.jit(
            lambda k, first: draws(config, k, first + jnp.arange(noise_block, dtype=jnp.uint32))
        )
        self._block_start = None  # no block drawn yet
        self._prev_sign = 1.0

    def refill(self) -> None:
        """Draw the exploration noise of the next ``noise_block`` calls (one JAX call). ``step``
        does this when a block runs out; a loop may call it at a moment that suits it."""
        noise, sign = self._draw(self._key, np.uint32(self._n))
        self._noise = np.asarray(noise, np.float64)
        self._sign = np.asarray(sign, np.float64)
        self._block_start = self._n

    def warmup(self) -> None:
        """Compile the kernels and the noise draw before the loop; the state is left as it was."""
        saved = self._s.copy(), self._prev_sign
        self.act(self._obs)
        self._kernel_step(0.0, False, self._zeros, 1.0)
        self._s[:], self._prev_sign = saved
        self.refill()

    def _kernel_step(self, reward: float, learn: bool, noise: np.ndarray, sign: float) -> int:
        """``srv_kernel.step`` on this controller's buffers (observation in ``_obs``)."""
        return self._kernel.step(
            self._s,
            self._layout,
            self._hyper,
            self._scale,
            self._limit,
            self._obs,
            reward,
            learn,
            noise,
            sign,
            self._out,
            *self._scratch,
        )

    def step(self, observation: np.ndarray, reward: float, learn: bool = True) -> np.ndarray:
        """Learn from ``reward`` (the r that followed the previous action), return the next
        torque [N·m]. The first call after construction or ``reset`` does not learn."""
        if self._refuses(reward):
            return self._zeros.copy()
        i = -1 if self._block_start is None else self._n - self._block_start
        if not 0 <= i < self._block:
            self.refill()
            i = 0
        self._obs[:] = observation
        status = self._kernel_step(
            float(reward), learn and self._has_previous, self._noise[i], self._prev_sign
        )
        self._prev_sign = self._sign[i]
        self._n += 1
        self._has_previous = True
        if status != self._kernel.OK:
            self.failed, self.failure_reason = True, "non_finite"
        return self._out.copy()

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic policy mu(x) [N·m], saturated; no exploration, no learning. Zero
        torque if it is not finite."""
        self._obs[:] = observation
        self._kernel.act_mean(
            self._s,
            self._layout,
            self._scale,
            self._limit,
            self._obs,
            self._act_out,
            self._scratch[0],
        )
        return self._act_out.copy()

    @property
    def state(self) -> srv.SRVState:
        return self._unravel(jnp.asarray(self._s.astype(self._dtype)))


class JaxRealtimeSRV(_FailSafe):
    """The same learner as one jitted JAX call per period (the training code itself)."""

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
        self._device = (flat, jnp.uint32(start_step))
        self._inputs = np.zeros(config.n_inputs + 2, np.float32)  # observation, reward, learn
        self._zeros = np.zeros(n_out, np.float32)
        # jit's C++ fast path dispatches faster than a pre-compiled executable (measured: 7 vs
        # 12 us for a trivial call); ``warmup`` compiles both before the loop.
        self._step = jax.jit(self._step_impl, donate_argnums=0)
        self._act = jax.jit(self._act_impl)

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
        if self._refuses(reward):
            return self._zeros.copy()
        inputs = self._inputs
        inputs[:-2] = observation
        inputs[-2] = reward
        inputs[-1] = 1.0 if (learn and self._has_previous) else 0.0
        self._device, action = self._step(self._device, inputs)
        self._has_previous = True
        action = np.asarray(action)
        if not np.all(np.isfinite(action)):
            self.failed, self.failure_reason = True, "non_finite"
            return self._zeros.copy()
        return action

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic policy mu(x) [N·m], saturated; no exploration, no learning."""
        return np.asarray(self._act(self._device[0], np.asarray(observation, np.float32)))

    @property
    def state(self) -> srv.SRVState:
        return self._unravel(self._device[0])
