"""armrl.control.task_space on the shipped arms pressing a table (armrl.sim.arm_plant), and the
same controller in MuJoCo on the same file (armrl.mujoco.arm).

The task: a table (push direction -z) under the tip, stiffness k = 5 kN/m (a stiff pad: the
contact's frequency sqrt(k / m_tip) is 50-100 rad/s for 0.5-2 kg at the tip, well inside
what RK4 at 1 ms resolves), Fd = 10 N (a light polishing or probing force; 2 mm of
penetration) and Vd = 5 cm/s (the paper's speed) along a 5 cm line. The goal for a trial:
mean |F - Fd| <= 10% of Fd and mean |V - Vd| <= 10% of Vd, contact never lost.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.control import task_space as ts
from armrl.control import task_space_loop as loop
from armrl.sim import arm_plant as ap
from armrl.sim import arms
from armrl.sim import surfaces3d as s3

ARMS = Path(__file__).resolve().parents[2] / "configs" / "arms"
PARAMS = ts.TaskSpaceParams()  # Fd 10 N, Vd 5 cm/s
STIFFNESS = 5000.0  #: [N/m]
STEPS = 1000  #: 1 s at 1 ms: 5 cm of path
#: arm file -> (tip, start posture): the UR5e's and the Panda's usual home postures (tool
#: pointing down), the planar arm's elbow up in its xz-plane
SETUPS = {
    "planar3.xml": ("tip", [0.3, 0.6, 0.6]),
    "ur5e.xml": ("flange", [0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]),
    "panda.xml": ("flange", [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]),
}


def table(name: str, normal=(0.0, 0.0, -1.0)):
    tip, q0 = SETUPS[name]
    arm = arms.load(ARMS / name, tip=tip)
    q0 = jnp.asarray(q0, jnp.result_type(float))
    p = arms.tip_position(arm, q0)
    surface = s3.place_plane(p, normal=normal, stiffness=STIFFNESS, desired_force=10.0)
    return ap.ArmPlant(arm, surface), q0


_TRIALS: dict = {}


def armrl_trial(name: str):
    """The trial on armrl's simulator, run once per arm in a session."""
    if name not in _TRIALS:
        plant, q0 = table(name)
        trace = jax.jit(loop.trial, static_argnums=3)(PARAMS, plant, q0, STEPS)
        _TRIALS[name] = (plant, q0, trace)
    return _TRIALS[name]


def assert_tracks(errors: loop.TrackingErrors) -> None:
    assert not errors.contact_lost
    assert errors.force <= 0.1 * PARAMS.desired_force, errors
    assert errors.speed <= 0.1 * PARAMS.desired_speed, errors


def _errors(trace) -> loop.TrackingErrors:
    return loop.tracking_errors(PARAMS, trace.force, trace.tangential_velocity, trace.path_error)


def test_planar3_presses_the_table_and_tracks():
    plant, q0, trace = armrl_trial("planar3.xml")
    assert_tracks(_errors(trace))
    # the tip went 5 cm along the path (+x) and stayed on the table
    moved = np.asarray(trace.tip[-1] - arms.tip_position(plant.arm, q0))
    np.testing.assert_allclose(moved[0], 0.05, atol=0.005)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5e.xml", "panda.xml"])
def test_six_and_seven_joints_press_the_table_and_track(name):
    _, _, trace = armrl_trial(name)
    errors = _errors(trace)
    assert_tracks(errors)
    assert errors.path <= 1e-3  # on the line to a millimetre


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SETUPS))
def test_mujoco_on_the_same_file_agrees(name):
    """The same controller on MuJoCo's mj_step: mean |F - Fd| and |V - Vd| within 3% of armrl's
    (measured: within 0.3%)."""
    from armrl.mujoco.arm import MujocoArmPlant

    plant, q0, trace = armrl_trial(name)
    mj = MujocoArmPlant(ARMS / name, SETUPS[name][0], plant).trial(PARAMS, np.asarray(q0), STEPS)
    ours, theirs = _errors(trace), _errors(mj)
    assert_tracks(theirs)
    np.testing.assert_allclose(theirs.force, ours.force, rtol=0.03)
    np.testing.assert_allclose(theirs.speed, ours.speed, rtol=0.03)


@pytest.mark.precision
def test_rotational_jacobian_is_the_tool_frames_rate():
    """J_w dq equals the angular velocity of the tool frame R(q): R(q + h dq) R(q)^T = I + h [w]x
    to first order (central differences, float64 where enabled)."""
    arm = arms.load(ARMS / "ur5e.xml", tip="flange")
    rng = np.random.default_rng(0)
    q = jnp.asarray(rng.uniform(-2, 2, 6), jnp.result_type(float))
    dq = jnp.asarray(rng.uniform(-1, 1, 6), q.dtype)
    frame = jax.jit(
        lambda q: ts.tool_frame(arm, q, arms.tip_jacobian(arm, q), arms.tip_position(arm, q))
    )
    rot, jac_w = frame(q)
    h = 1e-5 if q.dtype == jnp.float64 else 1e-2
    rate = (frame(q + h * dq)[0] - frame(q - h * dq)[0]) / (2 * h)
    w_skew = rate @ rot.T
    w = jnp.array([w_skew[2, 1], w_skew[0, 2], w_skew[1, 0]])
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(jac_w @ dq, w, atol=1e-8 if q.dtype == jnp.float64 else 2e-3)


@pytest.mark.precision
def test_posture_acts_in_the_null_space_only():
    """The posture's torque moves no task coordinate: J_a (tau(q_p) - tau(q)) is at most
    lambda² / sigma_min² of it (damped least squares), here on the UR5e (6 joints: 3 positions
    and 2 tool-axis rotations in the task, one joint free)."""
    plant, q0 = table("ur5e.xml")
    params = PARAMS._replace(kp_posture=50.0, damping_ls=1e-4)
    rng = np.random.default_rng(1)
    q = q0 + jnp.asarray(rng.uniform(-0.2, 0.2, 6), q0.dtype)
    dq = jnp.asarray(rng.uniform(-0.5, 0.5, 6), q0.dtype)

    @jax.jit
    def torque(posture):
        return ts.act(params, ts.init(params), plant.arm, plant.surface, q, dq, 10.0, posture)[0]

    delta = torque(q0 + 0.3) - torque(q)  # posture torque: kp (q_p - q) minus its task part
    jac = arms.tip_jacobian(plant.arm, q)
    rot, jac_w = ts.tool_frame(plant.arm, q, jac, arms.tip_position(plant.arm, q))
    a = rot[:, 2]
    task = jnp.concatenate([jac, (jnp.eye(3) - jnp.outer(a, a)) @ jac_w])
    assert float(jnp.linalg.norm(delta)) > 1.0  # the posture does act
    tol = 1e-6 if q.dtype == jnp.float64 else 1e-3
    assert float(jnp.linalg.norm(task @ delta)) <= tol * float(jnp.linalg.norm(delta))


def test_servo_layer_is_the_controller_without_its_force_and_speed_loops():
    """``ServoParams`` (``base = "none"`` on a file arm) gives the torque of the full law with
    Fd, Vd and the force and speed gains set to zero (the same equations through
    ``push_and_drive``), whatever its set points and gains say, and leaves the integrals."""
    plant, q0 = table("planar3.xml")
    rng = np.random.default_rng(2)
    q = q0 + jnp.asarray(rng.uniform(-0.2, 0.2, 3), q0.dtype)
    dq = jnp.asarray(rng.uniform(-0.5, 0.5, 3), q0.dtype)
    loops_off = PARAMS._replace(
        desired_force=0.0, desired_speed=0.0, kp_force=0.0, ki_force=0.0, kd_normal=0.0,
        kp_speed=0.0, ki_speed=0.0,
    )  # fmt: skip
    servo = ts.ServoParams(*PARAMS)

    @jax.jit
    def torque(params):
        state = ts.TaskSpaceState(jnp.asarray(0.3, q.dtype), jnp.asarray(-0.2, q.dtype))
        return ts.act(params, state, plant.arm, plant.surface, q, dq, 7.0, q0)

    (ours, state), (expected, _) = torque(servo), torque(loops_off)
    np.testing.assert_allclose(ours, expected, rtol=1e-6, atol=1e-6)
    assert float(state.force_error_integral) == pytest.approx(0.3)
    assert float(jnp.linalg.norm(ours - torque(PARAMS)[0])) > 1.0  # the loops do act in PARAMS
