"""armrl.sim.arm_plant (an arm from a file on a 3D surface, RK4 at 1 ms) against MuJoCo's
``mj_step`` on the same file with the same surface law (``armrl.mujoco.arm``): the state after a
few steps in contact, from a moving start, with the torque clipped at the arm's limits."""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.control import force
from armrl.sim import arm_plant as ap
from armrl.sim import arms, plants, surfaces
from armrl.sim import surfaces3d as s3
from armrl.sim.contact import ContactModel

pytest.importorskip("mujoco")
from armrl.mujoco.arm import MujocoArmPlant

ARMS = Path(__file__).resolve().parents[2] / "configs" / "arms"
STEPS = 20


def _setup(name: str, tip: str, q0, surface_kind: str):
    arm = arms.load(ARMS / name, tip=tip)
    q0 = np.asarray(q0, float)
    p = np.asarray(arms.tip_position(arm, jnp.asarray(q0)))
    if surface_kind == "plane":  # a tilted table under the tip, 4 mm deep at the start
        surface = s3.place_plane(p, normal=(0.3, 0.0, -1.0), stiffness=5000.0, desired_force=20.0)
    else:  # a bore about y (the planar arm's plane is xz), the tip pushing outward
        surface = s3.place_cylinder(
            p, push=(1.0, 0.0, -1.0), axis=(0.0, 1.0, 0.0), stiffness=5000.0, desired_force=20.0
        )
    model = ContactModel(damping=20.0, friction=0.2, viscous_friction=2.0)
    return ap.ArmPlant(arm, surface, model), q0


@pytest.fixture
def float64():
    """The agreement checks run once, in float64 (their subject is agreement to 1e-9; float32
    would check 1e-4 of the same computation)."""
    with jax.enable_x64(True):
        yield


@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize("surface_kind", ["plane", pytest.param("bore", marks=pytest.mark.slow)])
def test_planar3_steps_as_mujoco(surface_kind):
    """20 RK4 steps in contact (damping and friction on, a torque past the limits) from a
    moving start: q, dq equal MuJoCo's to 1e-9, relative."""
    plant, q0 = _setup("planar3.xml", "tip", [0.3, 0.6, 0.6], surface_kind)
    _compare(plant, q0, "planar3.xml", "tip")


@pytest.mark.slow
@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize(
    "name, q0",
    [
        ("ur5e.xml", [0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]),
        ("panda.xml", [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]),
    ],
)
def test_six_and_seven_joint_arms_step_as_mujoco(name, q0):
    plant, q0 = _setup(name, "flange", q0, "plane")
    _compare(plant, np.asarray(q0), name, "flange")


def _compare(plant: ap.ArmPlant, q0: np.ndarray, name: str, tip: str) -> None:
    n = q0.shape[0]
    dq0 = 0.2 * np.sin(np.arange(1, n + 1))
    # gravity held plus a push past the torque limits on the first joint
    tau = np.asarray(arms.bias_torques(plant.arm, jnp.asarray(q0), jnp.zeros(n)))
    tau = tau + np.where(np.arange(n) == 0, 1e3, 0.0)
    # the plant and the torque are arguments, not constants XLA would fold into the program
    run = jax.jit(
        lambda plant, s, tau: jax.lax.scan(
            lambda s, _: (ap.step(plant, s, tau), None), s, None, STEPS
        )[0]
    )
    state = run(plant, ap.initial_state(plant, q0, dq0), jnp.asarray(tau, jnp.result_type(float)))
    mj = MujocoArmPlant(ARMS / name, tip, plant)
    mj.reset(q0, dq0)
    for _ in range(STEPS):
        mj.step(tau)
    q_mj, dq_mj = mj.state()
    rtol = 1e-9
    assert state.q.dtype == jnp.float64
    assert mj.force > 0.0  # in contact at the end
    for ours, ref in ((state.q, q_mj), (state.dq, dq_mj)):
        err = np.max(np.abs(np.asarray(ours, float) - ref)) / np.max(np.abs(ref))
        assert err <= rtol, err
    # the clip: the first joint's torque at its limit
    assert np.asarray(ap.clip_motor(plant, jnp.asarray(tau)))[0] == plant.arm.torque_range[0, 1]


@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize(
    "kind",
    [
        "line",
        pytest.param("circle", marks=pytest.mark.slow),
        pytest.param("disc", marks=pytest.mark.slow),
    ],
)
def test_the_paper_arm_as_a_file_on_a_3d_surface_is_the_planar_plant(kind):
    """configs/arms/paper-two-link.xml in ArmPlant, on the planar surface made 3D
    (``surfaces3d.from_planar``), under the paper's force controller (``control.force``)
    through ``arm_plant.INTERFACE``: the same forces and speeds as the analytic two-link plant
    (``plants.TwoLinkPlant``, eqs. 13-15) on the planar surface, both RK4, for 300 ms, to
    1e-9 of Fd."""
    ours, ref = _against_the_planar_plant(kind, None, desired_force=1.0)
    assert float(jnp.min(ref.force)) > 0.5  # pressing all along
    _assert_same_readings(ours, ref)


#: The planar contact model's surface with mass (``armrl.sim.contact``), damping and friction
WITH_MASS = ContactModel(0.2, 5.0, 0.2, 1.0, massive=True)


@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize(
    "kind, integrator",
    [
        ("circle", "semi_implicit_euler"),
        pytest.param("line", "rk4", marks=pytest.mark.slow),
        pytest.param("disc", "rk4", marks=pytest.mark.slow),
    ],
)
def test_a_surface_with_mass_on_the_paper_arm_as_a_file_is_the_planar_plants(kind, integrator):
    """The surface with mass (0.2 kg, 5 N·s/m, friction 0.2 and 1 N·s/m): ArmPlant's 3D
    formulation (e = dqᵀ ∂²d/∂q² dq by forward-mode differentiation, Sherman-Morrison on
    M + m u gᵀ) against ``armrl.sim.contact``'s planar closed form (e = n . dJ/dt dq + kappa
    v_t², the 2 x 2 system solved directly), under the paper's force controller for 300 ms
    from 2 mm out of contact: the same forces and speeds to 1e-9 of Fd. Both plants step with
    one integrator (the formulations are its derivative function); the quick case uses
    semi-implicit Euler, whose program compiles in a third of RK4's time."""
    ours, ref = _against_the_planar_plant(kind, WITH_MASS, -0.2, integrator)  # 2 mm away
    assert float(ref.force[0]) == 0.0 and float(jnp.max(ref.force)) > 0.2  # reaches, presses
    _assert_same_readings(ours, ref)


PARAMS = force.ForceControlParams()  #: the paper's force controller at its defaults


def _against_the_planar_plant(kind: str, contact, desired_force: float, integrator="rk4"):
    """``_force_loop`` on paper-two-link.xml in ``ArmPlant`` with the planar surface ``kind``
    made 3D and on the analytic ``TwoLinkPlant`` with the planar one (both with
    ``integrator``, ``contact`` on both), the surface placed ``desired_force`` / k behind the
    start tip at 100 N/m."""
    q0 = jnp.radians(jnp.array([45.0, -45.0], jnp.float64))
    two_link = plants.TwoLinkPlant(integrator=integrator, contact=contact)
    tip = surfaces.start_tip(two_link.arm, q0)
    planar = surfaces.place_surface(kind, tip, 100.0, desired_force=desired_force)
    file_arm = arms.load(ARMS / "paper-two-link.xml", tip="tip")
    plant3d = ap.ArmPlant(file_arm, s3.from_planar(planar), contact, integrator=integrator)
    ours = _force_loop(ap.INTERFACE, plant3d, PARAMS, q0)
    ref = _force_loop(plants.SIMULATED, two_link.replace(surface=planar), PARAMS, q0)
    return ours, ref


def _assert_same_readings(ours, ref) -> None:
    """The same forces (to 1e-9 of Fd) and tangential speeds (1e-9 m/s)."""
    np.testing.assert_allclose(ours.force, ref.force, atol=1e-9 * PARAMS.desired_force)
    np.testing.assert_allclose(ours.tangential_velocity, ref.tangential_velocity, atol=1e-9)


@functools.partial(jax.jit, static_argnums=0)
def _force_loop(interface, plant, params, q0):
    """300 steps of ``control.force`` on ``plant`` through ``interface``: the contact readings."""

    def body(carry, _):
        state, ctrl = carry
        obs = interface.observe(plant, state)
        tau, ctrl = force.update(params, ctrl, obs.contact, interface.jacobian(plant, state))
        state = interface.step(plant, state, tau)
        return (state, ctrl), interface.observe(plant, state).contact

    ctrl = jax.tree.map(lambda x: x.astype(q0.dtype), force.init(params))
    start = (interface.initial_state(plant, q0), ctrl)
    return jax.lax.scan(body, start, None, 300)[1]


def test_failure_codes_from_the_files_joint_ranges():
    """planar3's joints are limited to +-2.9 rad (its file): past one, JOINT_LIMIT; NaN wins."""
    plant = ap.ArmPlant(arms.load(ARMS / "planar3.xml", tip="tip"))
    q = jnp.array([[0.3, 0.6, 0.6], [0.3, 3.0, 0.6], [jnp.nan, 3.0, 0.6]])
    codes = ap.failure(plant, ap.initial_state(plant, q))
    assert codes.tolist() == [
        plants.Failure.NONE,
        plants.Failure.JOINT_LIMIT,
        plants.Failure.NON_FINITE,
    ]
