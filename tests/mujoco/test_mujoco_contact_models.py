"""``[task.contact]`` drives MuJoCo's surface, and the two simulators agree on it: the
conventional controller alone at 100 N/m on a 0.2 kg surface damped by 5 N·s/m."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import config as cfg
from armrl.tasks import force_blocks as fb

pytest.importorskip("mujoco")

from armrl.mujoco.model import SurfaceModel, from_task
from armrl.mujoco.plant import MujocoArm

BLOCKS, STEPS = 500, 20  #: a 10 s trial in 20 ms blocks


def test_the_task_s_surface_mass_and_damping_replace_mujoco_s_where_set():
    """> 0 in the task: the task's; 0: MuJoCo's stand-ins for armrl's massless surface."""

    def model(**contact):
        return from_task(cfg.load_dict(cfg.ForceTask, {"contact": contact}).params().plant.contact)

    assert model() == SurfaceModel()  # today's presets: 0.02 kg, 0.1 N·s/m
    assert (model(surface_mass=0.2, surface_damping=5.0).mass, model(surface_mass=0.2).damping) == (
        0.2,
        SurfaceModel().damping,
    )
    assert (model(surface_damping=5.0).mass, model(surface_damping=5.0).damping) == (
        SurfaceModel().mass,
        5.0,
    )
    task = cfg.load_dict(cfg.ForceTask, {"contact": {"surface_mass": 0.2}}).params()
    assert 'mass="0.20000000000000001"' in MujocoArm(task.plant).xml


def _controller_alone(task_fields: dict, blocks: int = BLOCKS) -> tuple[float, float]:
    """Mean |F - Fd| [N] of the conventional controller alone over ``blocks`` 20 ms blocks
    (default a 10 s trial) in armrl's simulator and in MuJoCo, both stepped by the block
    task's rules."""
    params = cfg.load_dict(cfg.ForceTask, task_fields).params()
    bt = fb.BlockTask(params, fb.base_controller("pid", params))

    def armrl_run():
        state, _ = fb.reset(bt)

        def body(s, _):
            s, _, _, failed, info = fb.step(bt, s, jnp.zeros(2), STEPS)
            return s, (info.abs_force_error * info.live_steps, info.live_steps, failed)

        return jax.lax.scan(body, state, None, length=blocks)[1]

    error, live, failed = jax.jit(armrl_run)()
    assert not bool(failed.any())
    plant = MujocoArm(params.plant).interface()
    state, _ = fb.reset(bt, plant)
    total = steps = 0.0
    for _ in range(blocks):
        state, _, _, failed_mj, info = fb.step(bt, state, np.zeros(2), STEPS, plant)
        assert not failed_mj
        total += float(info.abs_force_error) * float(info.live_steps)
        steps += float(info.live_steps)
    return float(error.sum() / live.sum()), total / steps


def test_armrl_and_mujoco_agree_on_a_surface_with_mass_and_damping():
    """Bore at 100 N/m, surface 0.2 kg and 5 N·s/m: the conventional controller's mean
    |F - Fd| within 5% in both (measured: 0.0394 and 0.0393 N)."""
    ours, theirs = _controller_alone(
        {"surface": "circle", "contact": {"surface_mass": 0.2, "surface_damping": 5.0}}
    )
    assert ours == pytest.approx(theirs, rel=0.05)
    assert ours > 0.0


SENSED = {
    "surface": "circle",
    "contact": {"surface_mass": 0.2, "surface_damping": 5.0},
    "sensor": {"noise": 0.02, "bias": 0.01, "lowpass_hz": 100.0, "delay": 0.002},
    "actuator": {"delay": 0.001, "torque_noise": 0.002},
}


def test_mujoco_s_force_sensor_reads_through_the_sensor_model():
    """With a sensor model, MuJoCo's observation carries the model's reading (the same
    functions and noise stream as armrl's simulator: at rest, the first reading is the true
    force plus the bias) and the true force beside it."""
    params = cfg.load_dict(cfg.ForceTask, SENSED).params()
    plant = MujocoArm(params.plant).interface()
    state = plant.initial_state(params.plant, params.q0)
    obs = plant.observe(params.plant, state)
    assert float(obs.contact.force) == pytest.approx(float(obs.true_force) + 0.01, abs=1e-6)
    for _ in range(5):
        state = plant.step(params.plant, state, np.zeros(2))
    obs = plant.observe(params.plant, state)
    assert obs.true_force is not None and float(obs.contact.force) != float(obs.true_force)
    assert state.actuator.line.shape == (1, 2) and state.sensor.line.shape == (2,)


def test_they_agree_with_the_sensor_and_actuator_models():
    """The same surface read by a noisy (0.02 N), biased (0.01 N), low-passed (100 Hz) and
    delayed (2 ms) force sensor through motors delayed by 1 ms with 0.002 N·m of noise, over
    3 s: the same models and noise stream in both (``armrl.sim.sensing``), so the
    controller's mean |F - Fd| (of the true force) within 5% (measured over 10 s: 0.04114
    and 0.04110 N)."""
    ours, theirs = _controller_alone(SENSED, blocks=150)
    assert ours == pytest.approx(theirs, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("surface", ["line", "disc"])
def test_they_agree_with_friction_on_the_other_surfaces(surface):
    """The line and the disc, with Coulomb (0.3) and viscous (2 N·s/m) friction too."""
    contact = {"surface_mass": 0.2, "surface_damping": 5.0, "friction": 0.3}
    ours, theirs = _controller_alone(
        {"surface": surface, "contact": {**contact, "viscous_friction": 2.0}}
    )
    assert ours == pytest.approx(theirs, rel=0.05)
