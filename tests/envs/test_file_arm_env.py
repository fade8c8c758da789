"""``armrl/ForceTracking-v0`` on an arm from a file: Gymnasium's checker, the training engine's
block task (``armrl.train.blocks.make_setup``), the tip-force action's scale, the vector form,
and its 3D drawing (the same env in MuJoCo: tests/mujoco/test_mujoco_file_arm_env.py)."""

from __future__ import annotations

import gymnasium
import jax
import numpy as np
import pytest
from conftest import assert_the_frames_follow_the_arm
from gymnasium.utils.env_checker import check_env

import armrl.envs
from armrl import config
from armrl.sim import arm_plant
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_features as ff
from armrl.tasks import force_tracking as ft
from armrl.train import blocks as bf

pytest.importorskip("mujoco")  # MuJoCo's compiler reads the arm files

ENV_ID = "armrl/ForceTracking-v0"
#: tests/controllers/test_task_space.py's postures [deg]: planar3 bent (its q = 0 is
#: outstretched, a singular posture), the UR5e at home with the tool pointing down
ARMS = {
    "planar3.xml": ("tip", list(np.degrees([0.3, 0.6, 0.6]))),
    "ur5e.xml": ("flange", [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]),
}


def table_task(model: str, **changes) -> dict:
    """A table under the tip at the UR5e preset's contact (5 kN/m, Fd = 10 N, Vd = 5 cm/s)."""
    tip, q0 = ARMS[model]
    return {
        "surface": "line",
        "stiffness": 5000.0,
        "desired_force": 10.0,
        "desired_speed": 5.0,
        "arm": {"model": model, "tip": tip, "q0_deg": q0},
    } | changes


@pytest.fixture(scope="module")
def planar3():
    return gymnasium.make(ENV_ID, task=table_task("planar3.xml"), base="pid")


def test_check_env_on_planar3(planar3):
    check_env(planar3.unwrapped)


def test_spaces_are_the_contact_frames_and_the_tip_force(planar3):
    env = planar3.unwrapped
    n = ff.n_features(ff.FeatureOptions(contact_frame=True))
    assert env.observation_space.shape == (n,) == (5,)
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    # (2 Fd, Fd) [N] along n and t at Fd = 10 N (``default_torque_scale``)
    np.testing.assert_array_equal(np.asarray(env.func_env.torque_scale), [20.0, 10.0])
    assert env.success == ft.success_for(10.0, 5.0)
    assert env.metadata["render_modes"] == ["rgb_array"]


@pytest.mark.parametrize("base", ["pid", "pi", "none"])
def test_the_block_task_is_the_training_engines(base):
    """The env runs the ``BlockTask`` and plant that ``make_setup`` trains on (the same leaves:
    arm, surface, controller gains; the same tip-force action and contact-frame inputs)."""
    cfg = config.load_dict(config.ForceTask, table_task("planar3.xml"))
    func = armrl.envs.ForceTrackingFuncEnv(task=cfg, base=base)
    setup = bf.make_setup(base, cfg.file_arm_params())
    ours, theirs = func.default_params, setup.task
    assert jax.tree.structure(ours) == jax.tree.structure(theirs)
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(theirs), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert ours.tip_force_action and ours.contact_frame
    assert fb.plant_interface(ours.task) is setup.plant is arm_plant.INTERFACE
    assert func.success == setup.success


def test_a_file_arm_renders_in_3d():
    """``rgb_array`` frames of a file arm: the 3D drawing of ``armrl animate``, its pixels
    changing as the arm moves."""
    task = table_task("planar3.xml")
    env = gymnasium.make(ENV_ID, task=task, base="pid", render_mode="rgb_array")
    assert_the_frames_follow_the_arm(env)


def test_a_paper_arm_keeps_its_joint_torques():
    func = armrl.envs.ForceTrackingFuncEnv()
    np.testing.assert_array_equal(np.asarray(func.torque_scale), [1.0, 0.5])
    assert func.observation_space.shape == (fb.N_FEATURES,) and func.success == ft.SUCCESS


@pytest.mark.slow
def test_check_env_on_the_ur5e():
    check_env(gymnasium.make(ENV_ID, task=table_task("ur5e.xml"), base="pid").unwrapped)


@pytest.mark.slow
def test_vector_env_steps_as_the_stateful_env():
    """``make_vec`` on the UR5e under the PI base: each copy steps as the stateful env, and a
    copy whose episode ended resets on the next step (reward 0)."""
    task = table_task("ur5e.xml", duration=0.06)  # 3 blocks of 20 ms
    kwargs = {"task": task, "base": "pi"}
    vec = gymnasium.make_vec(ENV_ID, 2, **kwargs)
    env = gymnasium.make(ENV_ID, **kwargs)
    # within ±0.4 N and ±0.2 N of the controller's push: no |eF| near eq. 17's 2 N failure
    actions = np.random.default_rng(0).uniform(-0.02, 0.02, (4, 2, 2)).astype(np.float32)
    vec.reset(seed=0)
    single = [env.reset(seed=0)[0]]
    for k in range(3):
        single.append(env.step(actions[k, 0])[0])
    for k in range(3):
        obs_k, reward, terminated, truncated, _ = vec.step(actions[k])
        np.testing.assert_allclose(obs_k[0], single[k + 1], rtol=1e-5, atol=1e-6)
    assert truncated.all() and not terminated.any()
    obs_k, reward, *_ = vec.step(actions[3])
    np.testing.assert_array_equal(reward, [0.0, 0.0])
    np.testing.assert_allclose(obs_k[0], single[0], rtol=1e-6, atol=1e-7)
