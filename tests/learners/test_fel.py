"""Feedback-error learning drives the feedback's output to zero on a plant with a known inverse."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.learn import fel


@pytest.mark.precision
def test_fel_learns_the_inverse_of_a_static_plant():
    """y = g u with u = u_fb + N(r), u_fb = K (r - y): the fixed point is N(r) = r / g."""
    g, gain = 2.0, 0.5
    cfg = fel.FELConfig(n_inputs=1, n_outputs=1, hidden=4, lr=0.05)
    params = fel.init(cfg, jax.random.key(0))
    refs = jax.random.uniform(jax.random.key(1), (3000, 1), minval=-1, maxval=1)

    def step(p, r):
        ff = fel.output(p, r)
        # closed loop: y = g (ff + K (r - y))  =>  y = g (ff + K r) / (1 + g K)
        y = g * (ff + gain * r) / (1 + g * gain)
        u_fb = gain * (r - y)
        return fel.update(cfg, p, r, u_fb), jnp.abs(u_fb[0])

    params, fb = jax.lax.scan(step, params, refs)
    assert float(fb[-200:].mean()) < 0.02 * float(fb[:200].mean())
    test = jnp.array([[0.5], [-0.8]])
    np.testing.assert_allclose(fel.output(params, test), test / g, atol=0.01)


def test_fel_starts_with_no_feed_forward_and_drops_non_finite_steps():
    cfg = fel.FELConfig(n_inputs=3, n_outputs=2)
    params = fel.init(cfg, jax.random.key(0))
    z = jnp.ones(3)
    np.testing.assert_array_equal(fel.output(params, z), 0.0)
    same = fel.update(cfg, params, z, jnp.array([jnp.nan, 1.0]))
    for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(params), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.precision
def test_regressor_fel_identifies_the_one_link_arm_and_silences_the_pid():
    """On Sec. 5.1's link with the 3 kg load, FEL on the regressor converges to the true tip
    mass (3 + 3 kg) and friction (2 N·m·s/rad), and the PID's share of the torque vanishes."""
    from armrl.control.computed_torque import regressor_parameters
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train import iterations as bt
    from armrl.train.srv_tracking import run_alone

    task, ctrl = bt.experiment_task(1)
    cfg = fel.ModelFELConfig(lr=3e-3)
    w, curve = jax.jit(lambda: bt.learn_fel_model(task, ctrl, cfg, 30))()
    true = np.asarray(regressor_parameters(task.plant.arm))
    np.testing.assert_allclose(np.asarray(w)[[1, 3]], true[[1, 3]], rtol=0.02)
    assert np.all(np.asarray(w)[[0, 2]] == 0.0)  # link 1 is held: its columns stay zero
    base = float(rms(run_alone(task, ctrl).e)[0])
    frozen = float(bt.evaluate_fel_model(task, ctrl, cfg, w)[0])
    assert frozen < 0.02 * base and float(curve[-1, 0]) < float(curve[0, 0])


def test_model_update_drops_non_finite_steps():
    cfg = fel.ModelFELConfig()
    w = jnp.ones(4)
    y = jnp.ones((2, 4))
    assert np.all(np.asarray(fel.model_update(cfg, w, y, jnp.array([jnp.nan, 0.0]))) == 1.0)
    assert np.all(np.asarray(fel.model_update(cfg, w, y, jnp.array([1.0, 0.0]))) > 1.0)
