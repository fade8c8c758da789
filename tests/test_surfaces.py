"""Contact surfaces: F = k·penetration, frames, placement, and J^T F as a potential force."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.sim import surfaces as srf
from armrl.sim.dynamics import ArmParams, jacobian, tip_position

ARM = ArmParams()
Q0 = jnp.radians(jnp.array([45.0, -45.0]))
TIP0 = srf.start_tip(ARM, Q0)


def _all_kinds(stiffness=100.0, direction=1.0):
    return {
        kind: srf.place_surface(kind, TIP0, stiffness=stiffness, direction=direction)
        for kind in ("line", "circle", "disc")
    }


def test_paper_start_tip():
    """theta = (45°, -45°): elbow at 0.4(cos45, sin45), link 2 along +x."""
    r = 0.4 / math.sqrt(2.0)
    np.testing.assert_allclose(TIP0, [r + 0.3, r], rtol=1e-6)


@pytest.mark.parametrize("stiffness", [50.0, 100.0, 300.0, 1000.0])
@pytest.mark.parametrize("kind", ["line", "circle", "disc"])
def test_placement_starts_at_desired_force(kind, stiffness):
    """docs/paper-readings.md, "Surface placement": the start tip lies Fd/k inside the surface, so
    F(0) = Fd = 1 N at any k."""
    surface = srf.place_surface(kind, TIP0, stiffness=stiffness, desired_force=1.0)
    depth, _, _ = srf.contact_frame(surface, TIP0)
    assert float(depth) == pytest.approx(1.0 / stiffness, rel=1e-4)
    assert float(srf.normal_force(surface, TIP0)) == pytest.approx(1.0, rel=1e-4)


def test_paper_line_geometry():
    """docs/paper-readings.md, "Line and circle paths": the wall is pushed along +x and the
    tip travels toward -y."""
    line = _all_kinds()["line"]
    _, n, t = srf.contact_frame(line, TIP0)
    np.testing.assert_allclose(n, [1.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(t, [0.0, -1.0], atol=1e-7)


def test_circle_is_an_8cm_bore_pushed_outward():
    bore = _all_kinds()["circle"]
    assert isinstance(bore, srf.Bore) and bore.radius == pytest.approx(0.08)
    _, n, _ = srf.contact_frame(bore, TIP0)
    outward = (TIP0 - bore.center) / jnp.linalg.norm(TIP0 - bore.center)
    np.testing.assert_allclose(n, outward, atol=1e-6)


@pytest.mark.parametrize("kind", ["line", "circle", "disc"])
def test_force_is_stiffness_times_penetration_and_zero_outside(kind, rng):
    surface = _all_kinds(stiffness=300.0)[kind]
    points = TIP0 + rng.uniform(-0.05, 0.05, (500, 2))
    depth, n, t = srf.contact_frame(surface, points)
    force = srf.normal_force(surface, points)
    inside = np.asarray(depth) > 0
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(force[inside], 300.0 * np.asarray(depth)[inside], rtol=1e-5)
    assert np.all(np.asarray(force)[~inside] == 0.0)
    # The frame is orthonormal everywhere.
    np.testing.assert_allclose(jnp.sum(n * n, -1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(jnp.sum(t * t, -1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(jnp.sum(n * t, -1), 0.0, atol=1e-6)


def test_round_penetration_closed_form(rng):
    center = jnp.array([0.3, 0.2])
    bore, disc = srf.Bore(center, 0.08, 100.0), srf.Disc(center, 0.08, 100.0)
    points = center + rng.uniform(-0.2, 0.2, (100, 2))
    dist = np.linalg.norm(np.asarray(points - center), axis=1)
    np.testing.assert_allclose(srf.contact_frame(bore, points)[0], dist - 0.08, atol=1e-6)
    np.testing.assert_allclose(srf.contact_frame(disc, points)[0], 0.08 - dist, atol=1e-6)


@pytest.mark.parametrize("kind", ["line", "circle", "disc"])
def test_direction_flips_tangent(kind):
    _, _, ccw = srf.contact_frame(_all_kinds(direction=1.0)[kind], TIP0)
    _, _, cw = srf.contact_frame(_all_kinds(direction=-1.0)[kind], TIP0)
    np.testing.assert_allclose(ccw, -cw, atol=1e-7)


def test_round_positive_direction_is_counter_clockwise():
    bore = _all_kinds()["circle"]
    _, _, t = srf.contact_frame(bore, TIP0)
    radial = TIP0 - bore.center
    assert float(radial[0] * t[1] - radial[1] * t[0]) > 0  # z of r x t > 0: CCW


@pytest.mark.parametrize("kind", ["line", "circle", "disc"])
def test_contact_torque_is_minus_gradient_of_spring_energy(kind, rng):
    """J^T(-F n) is the conservative force of U = ½ k max(d, 0)² — an independent route."""
    surface = _all_kinds(stiffness=200.0)[kind]

    def energy(q):
        depth, _, _ = srf.contact_frame(surface, tip_position(ARM, q))
        return 0.5 * surface.stiffness * jnp.maximum(depth, 0.0) ** 2

    for _ in range(20):
        q = Q0 + rng.uniform(-0.05, 0.05, 2)
        np.testing.assert_allclose(
            srf.contact_torque(surface, ARM, q),
            -jax.grad(energy)(q),
            rtol=1e-9 if X64 else 1e-4,
            atol=1e-12 if X64 else 1e-6,
        )


def test_read_contact_splits_tip_velocity():
    bore = _all_kinds()["circle"]
    v = jnp.array([0.03, -0.04])
    reading = srf.read_contact(bore, TIP0, v)
    rebuilt = (
        reading.tangential_velocity * reading.tangent + reading.normal_velocity * reading.normal
    )
    np.testing.assert_allclose(rebuilt, v, atol=1e-7)


def test_contact_torque_uses_jacobian_transpose():
    line = _all_kinds(stiffness=100.0)["line"]
    q = Q0 + jnp.array([0.01, 0.0])
    reading = srf.read_contact(line, tip_position(ARM, q), jnp.zeros(2))
    expected = jacobian(ARM, q).T @ (-reading.force * reading.normal)
    np.testing.assert_allclose(srf.contact_torque(line, ARM, q), expected, rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"kind": "square"}, "path"), ({"kind": "line", "stiffness": -5.0}, "stiffness")],
)
def test_bad_surface_arguments_name_the_field(kwargs, field):
    kind = kwargs.pop("kind")
    with pytest.raises(ValueError, match=field):
        srf.place_surface(kind, TIP0, **kwargs)


@pytest.mark.parametrize("trig", ["xla", "polynomial"])
@pytest.mark.parametrize("kind", ["line", "circle", "disc"])
def test_fused_hot_path_equals_reference_dynamics(kind, trig, rng):
    """The simulator's fused path equals forward_dynamics(tau + J^T(-F n)) built from parts
    (the reference with XLA's sin/cos, the fused path with either)."""
    import functools

    from armrl.sim.dynamics import forward_dynamics, forward_dynamics_with_tip_force
    from armrl.sim.trig import SINCOS

    surface = _all_kinds(stiffness=300.0)[kind]
    q = Q0 + rng.uniform(-0.05, 0.05, (50, 2))
    dq = rng.uniform(-1.0, 1.0, (50, 2))
    tau = rng.uniform(-2.0, 2.0, (50, 2))
    arm = ARM._replace(b1=0.7, b2=0.2, m_load=1.0)
    fused = forward_dynamics_with_tip_force(
        arm, q, dq, tau, functools.partial(srf.tip_force, surface), SINCOS[trig]
    )
    reference = forward_dynamics(arm, q, dq, tau + srf.contact_torque(surface, arm, q))
    np.testing.assert_allclose(fused, reference, rtol=1e-9 if X64 else 1e-4, atol=1e-9)
