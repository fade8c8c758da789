"""Window disturbances act exactly inside their window (paper Sec. 5.2)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.sim.disturbances import (
    WindowDisturbance,
    disturbance_torque,
    paper_noise_torque,
    sample_window_disturbance,
)

DEG = math.pi / 180.0


def test_paper_noise_torque_acts_only_inside_window():
    dist = paper_noise_torque()
    angles = jnp.radians(jnp.linspace(-30.0, 45.0, 751))
    for joint, torque in ((0, 20.0), (1, 5.0)):
        q = jnp.zeros((angles.size, 2)).at[:, joint].set(angles)
        got = np.asarray(disturbance_torque(dist, q))[:, joint]
        inside = (np.asarray(angles) > 0) & (np.asarray(angles) < 15 * DEG)
        assert np.all(got[inside] == torque)
        assert np.all(got[~inside] == 0.0)


def test_window_edges_are_open():
    dist = paper_noise_torque()
    edges = jnp.array([[0.0, 15 * DEG], [15 * DEG, 0.0]])
    assert np.all(np.asarray(disturbance_torque(dist, edges)) == 0.0)


def test_no_disturbance_is_zero():
    np.testing.assert_array_equal(disturbance_torque(None, jnp.ones((3, 2))), 0.0)


def test_random_variant_adds_scaled_noise_inside_only():
    dist = paper_noise_torque()._replace(std=jnp.array([2.0, 1.0]))
    q = jnp.array([5 * DEG, 30 * DEG])
    noise = jnp.array([1.5, -0.7])
    np.testing.assert_allclose(disturbance_torque(dist, q, noise), [20.0 + 3.0, 0.0])


def test_sampled_variant_is_deterministic_and_bounded():
    base = paper_noise_torque()
    a = sample_window_disturbance(jax.random.key(3), base, torque_spread=0.5)
    b = sample_window_disturbance(jax.random.key(3), base, torque_spread=0.5)
    c = sample_window_disturbance(jax.random.key(4), base, torque_spread=0.5)
    jax.tree.map(np.testing.assert_array_equal, a, b)
    assert not np.allclose(a.torque, c.torque)
    assert np.all(np.asarray(a.torque) >= 0.5 * np.asarray(base.torque))
    assert np.all(np.asarray(a.torque) <= 1.5 * np.asarray(base.torque))
    np.testing.assert_allclose(a.upper - a.lower, base.upper - base.lower, rtol=1e-5)


@pytest.mark.parametrize("n_joints", [1, 2])
def test_any_joint_count(n_joints):
    dist = WindowDisturbance(
        jnp.zeros(n_joints), jnp.ones(n_joints), jnp.full(n_joints, 3.0), jnp.zeros(n_joints)
    )
    np.testing.assert_allclose(disturbance_torque(dist, jnp.full(n_joints, 0.5)), 3.0)
