"""armrl's arm against MuJoCo, an independent simulator: the inertia matrix, the bias torques,
10 s of free motion under random torques, and the surfaces' static force law F = k d."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.sim.dynamics import ArmParams, bias_torques, mass_matrix
from armrl.sim.plants import TwoLinkPlant, initial_state, simulate

mujoco = pytest.importorskip("mujoco")


from armrl.mujoco.plant import MAX_VALUE, MujocoArm  # noqa: E402

ARM = ArmParams(m_load=3.0, b1=2.0, b2=1.0)
X64 = bool(jax.config.jax_enable_x64)


def test_inertia_and_bias_match_mujoco(rng):
    """M(q) from mj_fullM and qfrc_bias against eqs. (14)-(15), at random states."""
    arm = MujocoArm(TwoLinkPlant(arm=ARM))
    for _ in range(20):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        arm.reset(q, dq)
        full = np.zeros((2, 2))
        mujoco.mj_fullM(arm.model, arm.data, full)
        np.testing.assert_allclose(full, mass_matrix(ARM, jnp.asarray(q)), rtol=1e-6)
        np.testing.assert_allclose(
            arm.data.qfrc_bias, bias_torques(ARM, jnp.asarray(q), jnp.asarray(dq)),
            rtol=1e-6, atol=1e-9,
        )  # fmt: skip


def mujoco_angles(plant, q0, torques) -> np.ndarray:
    """MuJoCo's joint angles after each step of ``torques`` from rest at ``q0``."""
    arm = MujocoArm(plant)
    arm.reset(q0)
    angles = np.empty((len(torques), 2))
    for i, tau in enumerate(torques):
        arm.step(tau)
        angles[i] = arm.q
    return angles


def test_free_motion_under_random_torques_matches_mujoco_rk4(rng):
    """10 s (float64; 1 s in float32) at 1 ms with RK4: the joint angles agree within 1e-6 rad
    (float32: 1e-3 rad). Torques are drawn every 100 ms and held."""
    plant = TwoLinkPlant(arm=ARM, integrator="rk4")
    steps, tol = (10_000, 1e-6) if X64 else (1_000, 1e-3)
    tau = np.repeat(rng.uniform(-5.0, 5.0, (steps // 100, 2)), 100, axis=0)
    q0 = np.radians([45.0, -45.0])
    _, traj = simulate(plant, initial_state(plant, jnp.asarray(q0)), jnp.asarray(tau))
    angles = mujoco_angles(plant, q0, tau)
    assert np.ptp(angles, axis=0).min() > (0.5 if X64 else 0.05)  # the arm really moved
    np.testing.assert_allclose(angles, np.asarray(traj.q), atol=tol, rtol=0)


def test_mujoco_euler_is_semi_implicit_euler_without_damping(rng):
    """MuJoCo's Euler is semi-implicit with the joint damping implicit: equal to armrl's at
    b = 0 (float64: 1e-6 rad over 2 s)."""
    arm_params = ARM._replace(b1=0.0, b2=0.0)
    plant = TwoLinkPlant(arm=arm_params, integrator="semi_implicit_euler")
    steps = 2_000 if X64 else 500
    tau = np.repeat(rng.uniform(-5.0, 5.0, (steps // 100, 2)), 100, axis=0)
    q0 = np.radians([45.0, -45.0])
    _, traj = simulate(plant, initial_state(plant, jnp.asarray(q0)), jnp.asarray(tau))
    angles = mujoco_angles(plant, q0, tau)
    np.testing.assert_allclose(angles, np.asarray(traj.q), atol=1e-6 if X64 else 1e-3, rtol=0)


def test_torques_past_the_limits_are_the_limits():
    """armrl clips the motors at +-tau_max (``clip_torque``): a 1e9 N·m request (MuJoCo's
    clamp) and a 1e12 N·m one (past mjMAXVAL) move the arm exactly as tau_max does."""
    assert MAX_VALUE == mujoco.mjMAXVAL
    limited = ARM._replace(tau_max1=20.0, tau_max2=10.0)
    q0 = np.radians([45.0, -45.0])
    at_limit = mujoco_angles(TwoLinkPlant(arm=limited), q0, np.tile([20.0, -10.0], (50, 1)))
    for request in (1e9, 1e12):
        torques = np.tile([request, -request], (50, 1))
        np.testing.assert_array_equal(
            mujoco_angles(TwoLinkPlant(arm=limited), q0, torques), at_limit
        )


@pytest.mark.parametrize(
    "torque", [[np.nan, 0.0], [0.0, np.inf], [2e10, 0.0]], ids=["nan", "inf", "past-mjMAXVAL"]
)
def test_a_torque_mujoco_cannot_apply_is_a_divergence(tmp_path, monkeypatch, torque):
    """From the step that gets it, the state is NaN, as in armrl's simulator for a non-finite
    torque (MuJoCo alone would zero the torque and go on); MuJoCo writes no MUJOCO_LOG.TXT;
    ``reset`` starts afresh."""
    monkeypatch.chdir(tmp_path)
    plant = TwoLinkPlant(arm=ARM)
    q0 = np.radians([45.0, -45.0])
    tau = np.zeros((10, 2))
    tau[5] = torque
    _, traj = simulate(plant, initial_state(plant, jnp.asarray(q0)), jnp.asarray(tau))
    armrl_finite = np.isfinite(np.asarray(traj.q)).all(axis=1)
    angles = mujoco_angles(plant, q0, tau)
    assert np.isfinite(angles[:5]).all() and np.isnan(angles[5:]).all()
    if np.isfinite(torque).all():  # 2e10 N·m: armrl integrates it, MuJoCo cannot
        assert armrl_finite[5]
    else:
        np.testing.assert_array_equal(np.isfinite(angles).all(axis=1), armrl_finite)
    assert list(tmp_path.iterdir()) == []
    arm = MujocoArm(plant)
    arm.step(torque)
    assert arm.diverged and np.isnan(arm.tip()).all()
    arm.reset(q0)
    assert not arm.diverged and np.isfinite(arm.q).all()


def test_a_state_mujoco_finds_unstable_diverges(tmp_path, monkeypatch):
    """MuJoCo resets the arm to q = 0 on a velocity past mjMAXVAL: read as divergence."""
    monkeypatch.chdir(tmp_path)
    arm = MujocoArm(TwoLinkPlant(arm=ARM))
    arm.reset(np.radians([45.0, -45.0]), dq0=[2e10, 0.0])
    arm.step([0.0, 0.0])
    assert arm.diverged and np.isnan(arm.q).all() and np.isnan(arm.dq).all()
