"""The force task over the plant interface: its block step on a host plant (a Python loop in
NumPy, as on MuJoCo) is the compiled one (a ``lax.scan`` in JAX) on the same physics."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.envs.force_tracking import base_controller
from armrl.sim import plants
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft


def _host(interface: plants.PlantInterface) -> plants.PlantInterface:
    """armrl's plant behind the interface as a host plant: each call jitted, NumPy out."""

    def host(fn):
        jitted = jax.jit(fn)
        return lambda *args: jax.tree.map(np.asarray, jitted(*args))

    return plants.PlantInterface(
        host(interface.initial_state),
        host(interface.step),
        host(interface.observe),
        host(interface.jacobian),
        np,
    )


@pytest.mark.parametrize(
    ("base", "tip_force", "torque"),
    [("none", False, (0.05, -0.02)), ("pid", True, (0.1, 0.2)), ("none", False, (3.0, -3.0))],
)
def test_the_host_block_step_is_the_compiled_one(base, tip_force, torque):
    task = ft.make_params(contact_loss_grace=0.1)
    bt = fb.BlockTask(task, base_controller(base, task), tip_force_action=tip_force)
    host = _host(plants.SIMULATED)
    s_jax, x_jax = fb.reset(bt)
    s_np, x_np = fb.reset(bt, host)
    np.testing.assert_allclose(x_np, np.asarray(x_jax), rtol=1e-6, atol=1e-7)
    step = jax.jit(lambda s, a: fb.step(bt, s, a, 20))
    failed_jax = False
    for _ in range(3):
        s_jax, x_jax, c_jax, failed_jax, i_jax = step(s_jax, jnp.asarray(torque))
        s_np, x_np, c_np, failed_np, i_np = fb.step(bt, s_np, np.asarray(torque), 20, host)
        np.testing.assert_allclose(x_np, np.asarray(x_jax), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(c_np, float(c_jax), rtol=1e-5, atol=1e-7)
        assert bool(failed_np) == bool(failed_jax)
        assert int(i_np.reason) == int(i_jax.reason)
        assert float(i_np.live_steps) == float(i_jax.live_steps)
        if failed_jax:
            break
    assert failed_jax == (torque[0] == 3.0)  # the large torque ends the trial (r = 1)
