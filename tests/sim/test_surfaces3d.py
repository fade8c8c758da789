"""armrl.sim.surfaces3d: the paper's planar surfaces are the special case (a vertical plane is
``Line``, a z-axis cylinder is ``Bore``/``Disc``: d, n, t field by field against
``armrl.sim.surfaces``), the frames' closed forms, the force law against ``armrl.sim.contact``'s
planar law, and the placement helpers."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.sim import surfaces as planar
from armrl.sim import surfaces3d as s3
from armrl.sim.contact import V_SMOOTH, ContactModel


def _points(seed: int, n: int = 64, z: float | None = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.5, 0.5, (n, 3))
    if z is not None:
        p[:, 2] = z
    return p


PLANAR = [
    planar.Line(jnp.array([0.3, -0.1]), jnp.array([0.6, 0.8]), 250.0, 1.0),
    planar.Line(jnp.array([0.5, 0.2]), jnp.array([1.0, 0.0]), 100.0, -1.0),
    planar.Bore(jnp.array([0.2, 0.1]), 0.08, 300.0, 1.0),
    planar.Bore(jnp.array([-0.1, 0.3]), 0.12, 300.0, -1.0),
    planar.Disc(jnp.array([0.2, -0.2]), 0.1, 80.0, 1.0),
    planar.Disc(jnp.array([0.0, 0.0]), 0.05, 80.0, -1.0),
]


@pytest.mark.precision
@pytest.mark.parametrize("surface", PLANAR, ids=lambda s: type(s).__name__)
@pytest.mark.parametrize("z", [0.0, 0.37])
def test_planar_surfaces_are_the_special_case(surface, z):
    """d, n, t of the 3D surface at (x, y, z) equal the planar surface's at (x, y), and n, t have
    no z component (the plane's and the cylinder's frames do not depend on z)."""
    p = _points(1, z=z)
    d2, n2, t2 = planar.contact_frame(surface, p[:, :2])
    surf = s3.from_planar(surface)
    d3, n3, t3 = s3.contact_frame(surf, p)
    tol = 1e-6 if d3.dtype == jnp.float32 else 1e-12
    np.testing.assert_allclose(d3, d2, atol=tol)
    np.testing.assert_allclose(n3[:, :2], n2, atol=tol)
    np.testing.assert_allclose(t3[:, :2], t2, atol=tol)
    np.testing.assert_allclose(n3[:, 2], 0.0, atol=tol)
    np.testing.assert_allclose(t3[:, 2], 0.0, atol=tol)
    assert float(surf.stiffness) == float(surface.stiffness)
    # the force: the planar spring F = k max(d, 0) on -n
    c = s3.contact_force(surf, p, jnp.zeros_like(p))
    np.testing.assert_allclose(c.force, planar.normal_force(surface, p[:, :2]), atol=1e3 * tol)


def _assert_frame(surface, p):
    _, n, t = s3.contact_frame(surface, p)
    _, b = s3.path_frame(surface, p)
    for v in (n, t, b):
        np.testing.assert_allclose(jnp.linalg.norm(v, axis=-1), 1.0, atol=1e-5)
    np.testing.assert_allclose(jnp.sum(n * t, -1), 0.0, atol=1e-5)
    np.testing.assert_allclose(jnp.sum(n * b, -1), 0.0, atol=1e-5)


def test_plane_line_path_closed_form():
    """A tilted table: d = (p - point) . n, t = tangent, and e = the offset across the path."""
    n = jnp.array([0.0, 0.6, -0.8])
    plane = s3.Plane(jnp.array([0.4, 0.0, 0.2]), n, jnp.array([1.0, 0.0, 0.0]), 5000.0)
    b = jnp.cross(n, plane.tangent)
    p = plane.point + 0.1 * plane.tangent + 0.003 * n + 0.02 * b
    d, n_out, t = s3.contact_frame(plane, p)
    e, b_out = s3.path_frame(plane, p)
    np.testing.assert_allclose(d, 0.003, atol=1e-6)
    np.testing.assert_allclose(n_out, n, atol=1e-6)
    np.testing.assert_allclose(t, plane.tangent, atol=1e-6)
    np.testing.assert_allclose(b_out, b, atol=1e-6)
    np.testing.assert_allclose(e, -0.02, atol=1e-6)
    _assert_frame(plane, _points(2, z=None))


def test_plane_circle_path_closed_form():
    """A table (push -z) with a circle path of radius 5 cm: t counter-clockwise seen from
    above, e the radial distance to the circle (positive inside)."""
    plane = s3.Plane(
        jnp.array([0.5, 0.0, 0.1]),
        jnp.array([0.0, 0.0, -1.0]),
        jnp.array([1.0, 0, 0]),
        path_radius=0.05,
    )
    angle = 0.7
    u = jnp.array([np.cos(angle), np.sin(angle), 0.0])
    p = plane.point + 0.04 * u + jnp.array([0.0, 0.0, -0.002])
    d, _, t = s3.contact_frame(plane, p)
    e, b = s3.path_frame(plane, p)
    np.testing.assert_allclose(d, 0.002, atol=1e-6)
    np.testing.assert_allclose(t, [-np.sin(angle), np.cos(angle), 0.0], atol=1e-6)
    np.testing.assert_allclose(
        p + e * b, plane.point + 0.05 * u + jnp.array([0, 0, -0.002]), atol=1e-6
    )
    _assert_frame(plane, _points(3, z=None))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_cylinder_about_a_tilted_axis(side):
    """The frame is the z-axis cylinder's, rotated: a rotation R maps d, n, t, e, b of R p on the
    rotated cylinder to those of p on the z-axis one (t, b, n rotated)."""
    angle = 0.6
    rot = jnp.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(angle), -np.sin(angle)], [0.0, np.sin(angle), np.cos(angle)]]
    )
    c0 = jnp.array([0.1, 0.2, 0.3])
    z_axis = s3.Cylinder(c0, jnp.array([0.0, 0.0, 1.0]), 0.1, 4000.0, side, -1.0)
    tilted = s3.Cylinder(rot @ c0, rot @ z_axis.axis, 0.1, 4000.0, side, -1.0)
    p = _points(4, z=None)
    d0, n0, t0 = s3.contact_frame(z_axis, p)
    d1, n1, t1 = s3.contact_frame(tilted, p @ rot.T)
    e0, b0 = s3.path_frame(z_axis, p)
    e1, b1 = s3.path_frame(tilted, p @ rot.T)
    np.testing.assert_allclose(d1, d0, atol=1e-6)
    for v0, v1 in ((n0, n1), (t0, t1), (b0, b1)):
        np.testing.assert_allclose(v1, v0 @ rot.T, atol=1e-5)
    np.testing.assert_allclose(e1, e0, atol=1e-5)
    # on the z-axis cylinder b = +-z and e moves the tip to the path's plane z = c0_z
    np.testing.assert_allclose(p[:, 2] + e0 * b0[:, 2], c0[2], atol=1e-5)
    _assert_frame(tilted, p)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_sphere_closed_form(side):
    """d = side (|p - c| - R), n = side (p - c)/|p - c|, t horizontal about the z axis, and
    e b reaches the circle of latitude at the given height (to first order)."""
    sphere = s3.Sphere(jnp.array([0.3, 0.0, 0.2]), jnp.array([0.0, 0.0, 1.0]), 0.1, 0.03, side=side)
    p = _points(5, z=None)
    d, n, t = s3.contact_frame(sphere, p)
    off = p - np.asarray(sphere.center)
    dist = np.linalg.norm(off, axis=-1)
    np.testing.assert_allclose(d, side * (dist - 0.1), atol=1e-6)
    np.testing.assert_allclose(n, side * off / dist[:, None], atol=1e-6)
    np.testing.assert_allclose(t[:, 2], 0.0, atol=1e-6)
    _assert_frame(sphere, p)
    # a tip on the sphere just below the path: e b points to the path's plane
    q = np.array([0.3 + 0.1 * np.cos(0.2), 0.0, 0.2 + 0.1 * np.sin(0.2)])
    e, b = s3.path_frame(sphere, q)
    np.testing.assert_allclose(q[2] + e * b[2], 0.23, atol=1e-6)


@pytest.mark.parametrize("mu, bv", [(0.0, 0.0), (0.3, 0.0), (0.2, 5.0)])
def test_force_law_on_a_path_is_the_planar_law(mu, bv):
    """Moving along t on a vertical plane: F = max(k d + c dd/dt, 0) and the friction along t is
    armrl.sim.contact's -(mu F tanh(v_t / V_SMOOTH) + b_v v_t), written out here."""
    line = planar.Line(jnp.array([0.3, 0.0]), jnp.array([1.0, 0.0]), 2000.0, 1.0)
    plane = s3.from_planar(line)
    model = ContactModel(damping=3.0, friction=mu, viscous_friction=bv)
    p = jnp.array([[0.302, 0.1, 0.2], [0.305, 0.0, 0.0], [0.299, 0.0, 0.0]])
    v = jnp.array([[0.01, 0.04, 0.0], [-0.5, -0.02, 0.0], [0.0, 0.04, 0.0]])
    c = s3.contact_force(plane, p, v, model)
    d = p[:, 0] - 0.3
    force = np.where(d > 0, np.maximum(2000.0 * d + 3.0 * v[:, 0], 0.0), 0.0)
    np.testing.assert_allclose(c.force, force, rtol=1e-5, atol=1e-6)
    _, _, t = s3.contact_frame(plane, p)
    v_t = np.sum(v * t, -1)
    f_t = np.where(force > 0, -(mu * force * np.tanh(v_t / V_SMOOTH) + bv * v_t), 0.0)
    np.testing.assert_allclose(np.sum(c.tip_force * t, -1), f_t, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(c.tip_force[:, 0], -force, rtol=1e-5, atol=1e-6)


def test_placement_starts_at_the_desired_force():
    tip = jnp.array([0.5, 0.1, 0.3])
    for surface in (
        s3.place_plane(tip, stiffness=4000.0, desired_force=8.0),
        s3.place_plane(
            tip, normal=(0.0, 1.0, -1.0), path_radius=0.05, desired_force=8.0, stiffness=4000.0
        ),
        s3.place_cylinder(tip, push=(1.0, 0.0, 0.0), stiffness=4000.0, desired_force=8.0),
        s3.place_cylinder(
            tip, push=(-1.0, 0.0, 0.0), side=-1.0, stiffness=4000.0, desired_force=8.0
        ),
    ):
        c = s3.contact_force(surface, tip, jnp.zeros(3))
        np.testing.assert_allclose(c.force, 8.0, rtol=1e-4)
        e, _ = s3.path_frame(surface, tip)
        np.testing.assert_allclose(e, 0.0, atol=1e-6)


def test_jit_and_vmap_over_surfaces():
    planes = jax.vmap(
        lambda k: s3.Plane(jnp.zeros(3), jnp.array([0, 0, -1.0]), jnp.array([1.0, 0, 0]), k)
    )(jnp.array([1e3, 2e3]))
    f = jax.jit(
        jax.vmap(lambda s: s3.contact_force(s, jnp.array([0.0, 0, -0.001]), jnp.zeros(3)).force)
    )
    np.testing.assert_allclose(f(planes), [1.0, 2.0], rtol=1e-5)
