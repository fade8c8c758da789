"""Plants: stepping, closed forms, failure codes, contact accuracy, determinism and batching."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64

from armrl.sim import plants
from armrl.sim.disturbances import WindowDisturbance, paper_noise_torque
from armrl.sim.dynamics import ArmParams, forward_dynamics, kinetic_energy
from armrl.sim.plants import Failure, OneLinkPlant, TwoLinkPlant, initial_state
from armrl.sim.surfaces import place_surface, start_tip

ARM = ArmParams()
Q0 = jnp.radians(jnp.array([45.0, -45.0]))


def _contact_plant(kind="circle", **changes):
    surface = place_surface(kind, start_tip(ARM, Q0))
    return TwoLinkPlant(arm=ARM, surface=surface).replace(**changes)


@pytest.mark.precision
def test_one_link_constant_torque_closed_form():
    """Link 2 alone, no friction: theta(t) = ½ (tau / I) t², I = 0.27 kg·m²
    (docs/paper-readings.md, "Experiment 1")."""
    plant = OneLinkPlant(arm=ARM, integrator="rk4")
    final, _ = plants.simulate(plant, initial_state(plant, [0.0]), jnp.full((1000, 1), 0.27))
    assert float(final.q[0]) == pytest.approx(0.5, rel=1e-6 if X64 else 1e-4)
    assert float(final.dq[0]) == pytest.approx(1.0, rel=1e-6 if X64 else 1e-4)
    assert int(final.k) == 1000
    assert float(plants.elapsed(plant, final)) == pytest.approx(1.0)


@pytest.mark.precision
def test_one_link_friction_decay_closed_form():
    """I ddθ = -b dθ: dθ(t) = dθ0 exp(-b t / I)."""
    arm = ARM._replace(b2=2.0)
    plant = OneLinkPlant(arm=arm, integrator="rk4")
    final, _ = plants.simulate(plant, initial_state(plant, [0.0], [1.0]), jnp.zeros((500, 1)))
    assert float(final.dq[0]) == pytest.approx(
        math.exp(-2.0 * 0.5 / 0.27), rel=1e-6 if X64 else 1e-4
    )


def test_one_link_torque_limit_and_load():
    plant = OneLinkPlant(arm=ARM._replace(tau_max2=15.0, m_load=3.0), integrator="rk4")
    final, _ = plants.simulate(plant, initial_state(plant, [0.0]), jnp.full((100, 1), 1e3))
    assert float(final.dq[0]) == pytest.approx(15.0 / 0.54 * 0.1, rel=1e-5)


@pytest.mark.precision
def test_two_link_step_matches_forward_dynamics():
    plant = TwoLinkPlant(arm=ARM, dt=1e-3)
    state = initial_state(plant, Q0, [0.2, -0.1])
    tau = jnp.array([1.0, -0.5])
    nxt = plants.step(plant, state, tau)
    ddq = forward_dynamics(ARM, state.q, state.dq, tau)
    np.testing.assert_allclose(nxt.dq, state.dq + 1e-3 * ddq, rtol=1e-6)
    np.testing.assert_allclose(nxt.q, state.q + 1e-3 * nxt.dq, rtol=1e-6)


@pytest.mark.precision
@pytest.mark.parametrize("trig", ["xla", "polynomial"])
def test_contact_energy_conserved_with_rk4(trig):
    """Frictionless arm bouncing on a stiffness: kinetic + spring energy is conserved."""
    plant = _contact_plant("line", integrator="rk4", substeps=2, trig=trig)
    surface = plant.surface
    state = initial_state(plant, Q0, [0.5, -0.8])

    def energy(s):
        obs = plants.observe(plant, s)
        spring = 0.5 * surface.stiffness * jnp.maximum(obs.contact.penetration, 0.0) ** 2
        return kinetic_energy(ARM, s.q, s.dq) + spring

    _, traj = plants.simulate(plant, state, jnp.zeros((3000, 2)))
    energies = jax.vmap(energy)(traj)
    drift = float(jnp.max(jnp.abs(energies - energy(state))) / energy(state))
    assert drift < (1e-4 if X64 else 1e-3)  # the kink of max(d, 0) limits RK4 to low order


@pytest.mark.precision
def test_semi_implicit_euler_at_1ms_matches_fine_reference():
    """docs/paper-readings.md, "Simulation": 1 ms semi-implicit Euler is within about 0.01 N of a
    1e-5 s reference over 2 s."""
    coarse = _contact_plant()
    fine = _contact_plant(dt=1e-5)
    torque = jnp.array([0.4, 0.2])
    state = initial_state(coarse, Q0)
    _, traj_c = plants.simulate(coarse, state, jnp.tile(torque, (2000, 1)))
    _, traj_f = plants.simulate(fine, state, jnp.tile(torque, (200_000, 1)))
    force_c = plants.observe(coarse, traj_c).contact.force
    force_f = plants.observe(fine, jax.tree.map(lambda x: x[99::100], traj_f)).contact.force
    assert float(jnp.max(jnp.abs(force_c - force_f))) < 0.02


def test_contact_pushes_back():
    plant = _contact_plant("line")
    state = initial_state(plant, Q0)
    tip_dx = plants.observe(plant, plants.step(plant, state, jnp.zeros(2))).tip_velocity[0]
    assert float(tip_dx) < 0  # the wall (pushed along +x) accelerates the tip toward -x


def test_failure_codes():
    plant = TwoLinkPlant(arm=ARM, q_lower=(-1.0, -2.0), q_upper=(1.0, 2.0), reach_max=0.69)
    ok = initial_state(plant, [0.1, 0.5])
    assert int(plants.failure(plant, ok)) == Failure.NONE
    assert int(plants.failure(plant, ok._replace(q=jnp.array([1.5, 0.5])))) == Failure.JOINT_LIMIT
    assert int(plants.failure(plant, ok._replace(q=jnp.array([0.1, 0.0])))) == Failure.WORKSPACE
    nan = ok._replace(dq=jnp.array([jnp.nan, 0.0]))
    assert int(plants.failure(plant, nan)) == Failure.NON_FINITE


def test_non_finite_torque_is_reported_not_raised_inside_jit():
    plant = _contact_plant()
    run = jax.jit(plants.simulate)
    torques = jnp.zeros((50, 2)).at[10].set(jnp.inf)
    _, traj = run(plant, initial_state(plant, Q0), torques)
    codes = np.asarray(plants.failure(plant, traj))
    assert codes[5] == Failure.NONE
    assert np.all(codes[11:] == Failure.NON_FINITE)
    assert plants.FAILURE_REASONS[codes[-1]] == "non_finite"


def test_disturbance_enters_plant():
    dist = paper_noise_torque()
    plant = TwoLinkPlant(arm=ARM, disturbance=dist)
    inside = initial_state(plant, jnp.radians(jnp.array([5.0, 60.0])))
    nxt = plants.step(plant, inside, jnp.zeros(2))
    ddq = forward_dynamics(ARM, inside.q, inside.dq, jnp.array([20.0, 0.0]))
    np.testing.assert_allclose(nxt.dq, 1e-3 * ddq, rtol=1e-5)


def test_one_link_disturbance():
    dist = WindowDisturbance(jnp.zeros(1), jnp.full(1, 0.26), jnp.full(1, 2.7), jnp.zeros(1))
    plant = OneLinkPlant(arm=ARM, disturbance=dist)
    nxt = plants.step(plant, initial_state(plant, [0.1]), jnp.zeros(1))
    assert float(nxt.dq[0]) == pytest.approx(1e-3 * 2.7 / 0.27, rel=1e-5)


def test_same_inputs_same_numbers_and_vmap_equals_loop(rng):
    plant = _contact_plant(integrator="rk4")
    torques = jnp.asarray(rng.normal(0.0, 0.5, (8, 300, 2)))
    state = initial_state(plant, Q0)
    run = jax.jit(plants.simulate)
    batched, _ = jax.vmap(lambda tau: run(plant, state, tau))(torques)
    again, _ = jax.vmap(lambda tau: run(plant, state, tau))(torques)
    jax.tree.map(np.testing.assert_array_equal, batched, again)
    for i in range(8):
        single, _ = run(plant, state, torques[i])
        np.testing.assert_allclose(batched.q[i], single.q, rtol=1e-6, atol=1e-7)


@pytest.mark.precision
@pytest.mark.parametrize("surface", [None, "circle"])
def test_polynomial_trig_follows_xlas_trajectory(rng, surface):
    """The same RK4 run with either sin/cos: the two differ by rounding only (2 s, 1 ms)."""
    torques = jnp.asarray(rng.normal(0.0, 0.5, (2000, 2)))
    finals = []
    for trig in ("xla", "polynomial"):
        plant = _contact_plant(integrator="rk4", trig=trig)
        plant = plant if surface else plant.replace(surface=None)
        finals.append(jax.jit(plants.simulate)(plant, initial_state(plant, Q0), torques)[1])
    xla, poly = finals
    assert bool(jnp.all(jnp.isfinite(poly.q)))
    tol = 1e-12 if X64 else 1e-5
    np.testing.assert_allclose(poly.q, xla.q, rtol=0, atol=tol)
    np.testing.assert_allclose(poly.dq, xla.dq, rtol=0, atol=10 * tol)


@pytest.mark.precision
def test_wide_vector_compile_option_gives_the_same_trajectory(rng):
    """``armrl.xla.wide_vectors()`` changes how XLA vectorises the batch, not the physics."""
    from armrl.xla import wide_vectors

    plant = _contact_plant(integrator="rk4", trig="polynomial")
    torques = jnp.asarray(rng.normal(0.0, 0.5, (300, 2)))
    states = jax.tree.map(lambda x: jnp.broadcast_to(x, (64, *x.shape)), initial_state(plant, Q0))
    run = jax.vmap(lambda s: plants.simulate(plant, s, torques)[0])
    plain = jax.jit(run)(states)
    wide = jax.jit(run, compiler_options=wide_vectors())(states)
    np.testing.assert_allclose(wide.q, plain.q, rtol=0, atol=1e-12 if X64 else 1e-5)


def test_unknown_trig_is_named():
    plant = _contact_plant(trig="chebyshev")
    with pytest.raises(ValueError, match="trig: unknown 'chebyshev'"):
        plants.step(plant, initial_state(plant, Q0), jnp.zeros(2))


def test_vmap_over_stiffness():
    stiffness = jnp.array([50.0, 100.0, 300.0, 1000.0])
    tip = start_tip(ARM, Q0)

    def run(k):
        plant = TwoLinkPlant(arm=ARM, surface=place_surface("circle", tip)._replace(stiffness=k))
        final, _ = plants.simulate(plant, initial_state(plant, Q0), jnp.zeros((100, 2)))
        return final.q

    batched = jax.vmap(run)(stiffness)
    for i, k in enumerate(stiffness):
        np.testing.assert_allclose(batched[i], run(float(k)), rtol=1e-6)
