"""`armrl animate` for an arm from a file (``armrl.report.animate3d``): the drawn arm is the
arm's own kinematics (its tip ``arms.tip_position``, its joints MuJoCo's ``xanchor``), the GIF
has one frame per index on each surface, and the animated trial is the judged one."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.report import animate3d as a3
from armrl.report import scene3d
from armrl.sim import arms
from armrl.sim import surfaces3d as s3

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
ARMS = ROOT / "configs" / "arms"
PLANAR3_Q0 = [0.3, 0.6, 0.6]  #: [rad] tests/controllers/test_task_space.py's start posture


@pytest.mark.parametrize("name, tip", [("planar3.xml", "tip"), ("ur5e.xml", "flange")])
def test_drawn_arm_is_mujoco_s_joint_anchors_then_the_tip(name, tip):
    import mujoco

    arm = arms.load(ARMS / name, tip=tip)
    q = np.random.default_rng(0).uniform(-2.0, 2.0, (4, arm.dof))
    points = scene3d.arm_points(arm, jnp.asarray(q))
    assert points.shape == (4, arm.dof + 1, 3)
    np.testing.assert_allclose(points[:, -1], arms.tip_position(arm, jnp.asarray(q)), atol=1e-12)
    model = arms.compile_file(ARMS / name)
    data = mujoco.MjData(model)
    for qi, drawn in zip(q, points, strict=True):
        data.qpos[:] = qi
        mujoco.mj_kinematics(model, data)
        tol = 1e-12 if points.dtype == np.float64 else 2e-6
        np.testing.assert_allclose(drawn[:-1], data.xanchor[: arm.dof], atol=tol)


def test_gif_has_one_frame_per_index_on_each_surface(tmp_path):
    from PIL import Image

    arm = arms.load(ARMS / "planar3.xml", tip="tip")
    q0 = jnp.asarray(PLANAR3_Q0, jnp.result_type(float))
    tip = arms.tip_position(arm, q0)
    q = np.asarray(q0) + np.linspace(0.0, 0.1, 6)[:, None]
    force = np.linspace(8.0, 12.0, 6)
    surfaces = {
        "plane": s3.place_plane(tip),
        "bore": s3.place_cylinder(tip, push=jnp.array([1.0, 0.0, 0.0]), axis=(0.0, 1.0, 0.0)),
        "ball": s3.Sphere(tip + jnp.array([0.0, 0.0, -0.1]), jnp.array([0.0, 0.0, 1.0])),
    }
    for name, surface in surfaces.items():
        path = tmp_path / f"{name}.gif"
        out = a3.write_gif_3d(arm, surface, q, force, 10.0, range(0, 6, 2), 10, 0.02, path)
        assert out == path and Image.open(path).n_frames == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.gif", "bore.gif", "plane.gif"]


def _planar3_setup():
    from armrl import config
    from armrl.config import reading
    from armrl.learn import td
    from armrl.train import blocks as bf

    task = reading.load_dict(
        config.ForceTask,
        {
            "surface": "line",
            "stiffness": 5000.0,
            "desired_force": 10.0,
            "desired_speed": 5.0,
            "arm": {
                "model": str(ARMS / "planar3.xml"),
                "tip": "tip",
                "q0_deg": np.degrees(PLANAR3_Q0).tolist(),
            },
        },
    )
    return bf.make_setup("pid", task.file_arm_params(), td.TDConfig(n_inputs=5)), task


@pytest.mark.slow
def test_trace_is_the_judged_trial():
    """The whole trace's row is ``deterministic_trial``'s (what `armrl evaluate` judges), and
    block 0 is the reset: q0, and F = k d = Fd (the table placed Fd / k under the tip)."""
    from armrl.learn import td
    from armrl.train import blocks as bf

    setup, _ = _planar3_setup()
    hidden, out = td.init(setup.learner, jax.random.key(3)).actor
    actor = (hidden, (0.2 * jax.random.normal(jax.random.key(4), out[0].shape), out[1] + 0.1))
    row, q, force = jax.jit(lambda a: bf.deterministic_trace(setup, a))(actor)
    judged = jax.jit(lambda a: bf.deterministic_trial(setup, a))(actor)
    np.testing.assert_allclose(row, judged, rtol=1e-6)
    assert q.shape == (setup.trial_blocks, 3) and force.shape == (setup.trial_blocks,)
    np.testing.assert_allclose(q[0], PLANAR3_Q0, rtol=1e-6)
    assert float(force[0]) == pytest.approx(10.0, rel=1e-4)
