"""A table with mass under an arm from a file in MuJoCo (``armrl.mujoco.arm``): a body on a slide
joint along n, its spring and damper the joint's, touched through a MuJoCo contact; and armrl's
arm plant with the same surface mass (``armrl.sim.arm_plant``) agrees with it: the task-space
controller alone at 5 kN/m on a 0.2 kg surface damped by 5 N·s/m (as the paper's arm's check in
tests/mujoco/test_mujoco_contact_models.py)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.control import task_space as ts
from armrl.control import task_space_loop as loop
from armrl.errors import ConfigError
from armrl.sim import arm_plant as ap
from armrl.sim import arms
from armrl.sim import surfaces3d as s3
from armrl.sim.contact import ContactModel

pytest.importorskip("mujoco")

from armrl.mujoco.arm import MujocoArmPlant

ARMS = Path(__file__).resolve().parents[2] / "configs" / "arms"
PARAMS = ts.TaskSpaceParams()  # Fd 10 N, Vd 5 cm/s
MASSIVE = ContactModel(mass=0.2, damping=5.0, massive=True)
Q0 = [0.3, 0.6, 0.6]  #: [rad] planar3's start (tests/controllers/test_task_space.py)
STEPS = 1000  #: 1 s at 1 ms


def planar3_table(contact=MASSIVE, surface=None):
    arm = arms.load(ARMS / "planar3.xml", tip="tip")
    q0 = jnp.asarray(Q0, jnp.result_type(float))
    p = arms.tip_position(arm, q0)
    if surface is None:
        surface = s3.place_plane(p, stiffness=5000.0, desired_force=10.0)
    return ap.ArmPlant(arm, surface, contact), q0


def test_the_table_is_a_sprung_body_along_n_and_the_arm_is_the_file_s():
    import mujoco

    plant, q0 = planar3_table()
    mj = MujocoArmPlant(ARMS / "planar3.xml", "tip", plant)
    model, file = mj.model, arms.compile_file(ARMS / "planar3.xml")
    joint = model.joint("armrl_surface")
    assert (float(joint.stiffness[0]), float(joint.damping[0])) == (5000.0, 5.0)
    assert float(model.body("armrl_surface").mass[0]) == pytest.approx(0.2)
    # the slide axis is n in the world
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xaxis[joint.id], plant.surface.normal, atol=1e-12)
    # the file's bodies keep their masses and inertias (the tip's sphere has none)
    np.testing.assert_array_equal(model.body_mass[: file.nbody], file.body_mass)
    np.testing.assert_array_equal(model.body_inertia[: file.nbody], file.body_inertia)
    # at the start the surface rests where the tip presses it, in contact
    mj.reset(np.asarray(q0))
    depth = float(s3.contact_frame(plant.surface, arms.tip_position(plant.arm, q0))[0])
    assert mj.data.qpos[model.jnt_qposadr[joint.id]] == pytest.approx(depth, abs=1e-7)
    assert mj.force > 0.0


def test_a_cylinder_with_mass_is_refused_naming_the_field():
    arm = arms.load(ARMS / "planar3.xml", tip="tip")
    tip = arms.tip_position(arm, jnp.asarray(Q0))
    bore = s3.place_cylinder(tip, push=jnp.array([1.0, 0.0, 0.0]), axis=(0.0, 1.0, 0.0))
    plant, _ = planar3_table(surface=bore)
    with pytest.raises(ConfigError, match=r"task\.contact\.surface_mass"):
        MujocoArmPlant(ARMS / "planar3.xml", "tip", plant)


def _errors(trace) -> loop.TrackingErrors:
    return loop.tracking_errors(PARAMS, trace.force, trace.tangential_velocity, trace.path_error)


def _rms(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2)))


@pytest.mark.slow
def test_armrl_and_mujoco_agree_on_a_table_with_mass_and_damping():
    """planar3, 1 s: the controller's mean |F - Fd| within 5% in both (measured: 0.16981 and
    0.16988 N), and their F traces within a tenth of what the mass changes (measured: RMS
    0.0013 N apart, MuJoCo's massless table 0.047 N from its massive one)."""
    plant, q0 = planar3_table()
    ours = jax.jit(loop.trial, static_argnums=3)(PARAMS, plant, q0, STEPS)
    theirs = MujocoArmPlant(ARMS / "planar3.xml", "tip", plant).trial(PARAMS, np.asarray(q0), STEPS)
    e_ours, e_theirs = _errors(ours), _errors(theirs)
    assert not (e_ours.contact_lost or e_theirs.contact_lost)
    assert e_ours.force == pytest.approx(e_theirs.force, rel=0.05)
    assert e_ours.speed == pytest.approx(e_theirs.speed, rel=0.05)
    light, _ = planar3_table(ContactModel(damping=5.0))
    massless = MujocoArmPlant(ARMS / "planar3.xml", "tip", light).trial(PARAMS, q0, STEPS)
    assert _rms(ours.force, theirs.force) < 0.1 * _rms(massless.force, theirs.force)
