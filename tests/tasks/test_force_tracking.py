"""The force-tracking task: eq. 17, reset, failure rules, and the glide loophole
(docs/paper-readings.md, "The glide loophole")."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.tasks import force_tracking as ft


def _rollout(params, action, steps):
    state, _ = ft.reset(params)

    def body(s, _):
        s, _obs, cost, failed, info = ft.step(params, s, action)
        return s, (cost, failed, info)

    return jax.lax.scan(body, state, None, length=steps)


@pytest.mark.parametrize(
    "force, speed, expected",
    [
        (1.0, 5.0, 0.0),
        (0.0, 5.0, 0.5),
        (1.0, 0.0, 0.5),
        (0.0, 0.0, 1.0),
        (3.0, 5.0, 1.0),
        (1.2, 6.0, 0.2),
    ],
)
def test_eq17_min_not_max(force, speed, expected):
    """Eq. 17 read as min(1, ...) (docs/paper-readings.md, "Eq. 17's min"); printed
    max(1, ...) would be >= 1 everywhere."""
    params = ft.make_params()
    assert float(ft.reinforcement(params, force, speed)) == pytest.approx(expected, abs=1e-6)


def test_reset_starts_at_desired_force():
    params = ft.make_params()
    _, obs = ft.reset(params)
    np.testing.assert_allclose(obs[0], 0.0, atol=1e-4)  # eF = 0: F(0) = Fd
    np.testing.assert_allclose(obs[1], 1.0, atol=1e-6)  # at rest: (Vd - 0) / 5 = 1
    np.testing.assert_allclose(obs[2:4], np.radians([45.0, -45.0]), rtol=1e-6)


def test_glide_loophole_zero_torque_line_survives_10s():
    """docs/paper-readings.md, "The glide loophole": with zero torque the line survives
    10 s (r never reaches 1),
    although the tip leaves the surface (mean |F - Fd| near 1 N)."""
    params = ft.make_params("line")
    _, (cost, failed, info) = _rollout(params, jnp.zeros(2), 10_000)
    assert not bool(jnp.any(failed))
    assert float(jnp.max(cost)) < 1.0
    assert float(jnp.mean(jnp.abs(1.0 - info.force))) > 0.8


def test_contact_loss_rule_closes_the_loophole():
    params = ft.make_params("line", contact_loss_grace=0.2)
    _, (_, failed, info) = _rollout(params, jnp.zeros(2), 10_000)
    first = int(jnp.argmax(failed))
    assert bool(failed[first]) and first < 2000
    assert int(info.reason[first]) == ft.TrialEnd.CONTACT_LOSS


def test_non_finite_action_is_a_recorded_failure():
    params = ft.make_params()
    state, _ = ft.reset(params)
    _, _, cost, failed, info = jax.jit(ft.step)(params, state, jnp.array([jnp.nan, 0.0]))
    assert bool(failed) and int(info.reason) == ft.TrialEnd.NON_FINITE
    assert float(cost) == 1.0


def test_large_torque_fails_by_reinforcement():
    params = ft.make_params()
    _, (_, failed, info) = _rollout(params, jnp.array([5.0, 3.0]), 3000)
    first = int(jnp.argmax(failed))
    assert bool(failed[first])
    assert int(info.reason[first]) in (ft.TrialEnd.REINFORCEMENT, ft.TrialEnd.WORKSPACE)


def test_vmap_over_stiffness_equals_single():
    stiffness = [50.0, 300.0, 1000.0]
    batched = jax.vmap(lambda p: _rollout(p, jnp.array([0.1, 0.05]), 200)[1][0])(
        jax.tree.map(lambda *xs: jnp.stack(xs), *[ft.make_params(stiffness=k) for k in stiffness])
    )
    for i, k in enumerate(stiffness):
        single = _rollout(ft.make_params(stiffness=k), jnp.array([0.1, 0.05]), 200)[1][0]
        np.testing.assert_allclose(batched[i], single, rtol=1e-5, atol=1e-6)


def test_the_failure_cost_is_a_field():
    # eq. 17 fails a trial at r = 1 (the paper); a stricter task fails earlier
    params = ft.make_params("circle", 100.0)
    zero, none = jnp.zeros(()), jnp.zeros((), jnp.int32)
    assert int(ft.end_reason(params, jnp.asarray(0.6), zero, none)) == ft.TrialEnd.NONE
    strict = ft.make_params("circle", 100.0, failure_cost=0.5)
    assert int(ft.end_reason(strict, jnp.asarray(0.6), zero, none)) == ft.TrialEnd.REINFORCEMENT
    assert int(ft.end_reason(strict, jnp.asarray(0.4), zero, none)) == ft.TrialEnd.NONE
