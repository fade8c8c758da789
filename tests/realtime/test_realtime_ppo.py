"""The numba fast path of a ``ppo-force`` policy: the actor's inputs clipped to ±OBS_BOUND as
the policy's JAX step (and the Gymnasium env) clips them, so a run whose inputs leave ±10 gets
the same torques from both."""

from __future__ import annotations

import jax
import numpy as np
from conftest import X64, perturbed_actor

from armrl import config as cfg
from armrl import policy
from armrl.envs.base import OBS_BOUND
from armrl.experiments import ppo_force as ep
from armrl.learn import ppo
from armrl.realtime import policy as rp
from armrl.tasks import force_tracking as ft
from armrl.train import evaluate as ev


def _ppo_policy(tmp_path) -> policy.Policy:
    config = cfg.load(cfg.PPOForceConfig, "force-ppo", ["learner.hidden=[16]"])
    stiffness = config.task.stiffness[0]
    setup = ep.ppo_setup(config, stiffness)
    params = ppo.init(setup.learner, jax.random.key(0)).params
    params = params._replace(actor=perturbed_actor(params.actor, 1))
    header = ep.policy_header(config, setup, stiffness, 0)
    path = policy.save(tmp_path / "ppo.policy", header, ep.policy_arrays(params))
    return policy.load(path)


def test_the_kernel_clips_the_inputs_as_the_jax_step(tmp_path):
    loaded = _ppo_policy(tmp_path)
    assert loaded.kind == "ppo-force"
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    state, _ = ft.reset(task)
    at_rest = policy.ForceObservation.of_task(task, state)
    fast = rp.RealtimePolicy(loaded)
    unclipped = rp.RealtimePolicy(loaded)
    unclipped._params[rp.P_INPUT_BOUND] = 0.0  # the kernel without the clip: a control
    assert fast._params[rp.P_INPUT_BOUND] == OBS_BOUND
    pure = loaded.init_state()
    step = jax.jit(loaded.step)
    period = loaded.spec.period_steps
    differs = 0
    for k in range(6 * period):
        # every other block a force spike and a fast slide: eF = 1 - 25 N = -24, eV = -39
        spike = (k // period) % 2 == 1
        obs = at_rest._replace(
            force=np.float32(25.0 if spike else 1.0 + 0.01 * k),
            tangential_velocity=np.float32(2.0 if spike else 0.05),
            dq=at_rest.dq + np.float32(0.01 * k),
        )
        expected, pure = step(pure, obs)
        packed = rp.pack_observation(obs)
        torque = fast.act(packed).copy()
        np.testing.assert_allclose(
            torque, np.asarray(expected), rtol=1e-9 if X64 else 2e-5, atol=1e-6
        )
        differs += not np.allclose(unclipped.act(packed), torque, rtol=1e-3, atol=1e-4)
    assert np.abs(np.asarray(expected)).max() > 1e-3  # the policy does something
    assert differs >= 2 * period  # without the clip the spiked blocks act otherwise
