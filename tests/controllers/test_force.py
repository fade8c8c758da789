"""The damped PID force controller's gain schedule (``armrl.control.force.scheduled``), the
learner's gain action that drives it, and the speed set point's soft start
(``armrl.control.force.ramped``): closed forms, the design at a = 0, refused combinations."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import config as cfg
from armrl.control import force as force_control
from armrl.errors import ConfigError
from armrl.experiments import force as ef
from armrl.learn import td
from armrl.sim.surfaces import ContactReading
from armrl.tasks import force_blocks as fb
from armrl.train import blocks as bf


def test_the_schedule_is_the_design_at_zero_and_exp_of_the_action_elsewhere():
    params = force_control.ForceControlParams()
    same = force_control.scheduled(params, jnp.zeros(2))
    assert float(same.kp_force) == params.kp_force and float(same.kd_normal) == params.kd_normal
    moved = force_control.scheduled(params, jnp.asarray([math.log(2.0), math.log(8.0)]))
    np.testing.assert_allclose(float(moved.kp_force), 2.0 * params.kp_force, rtol=1e-6)
    np.testing.assert_allclose(float(moved.kd_normal), 8.0 * params.kd_normal, rtol=1e-6)
    # the integral gain and the speed loop are not the schedule's
    assert moved.ki_force == params.ki_force and moved.kp_speed == params.kp_speed


def test_the_soft_start_is_vd_min_1_t_over_t_ramp_and_a_step_at_zero():
    params = force_control.ForceControlParams(desired_speed=0.06, speed_ramp=0.3)
    for t, expected in [(0.0, 0.0), (0.075, 0.015), (0.15, 0.03), (0.3, 0.06), (2.0, 0.06)]:
        got = force_control.ramped(params, jnp.asarray(t))
        np.testing.assert_allclose(float(got.desired_speed), expected, rtol=1e-6, atol=1e-9)
        assert got.kp_speed == params.kp_speed and got.desired_force == params.desired_force
    step = params._replace(speed_ramp=0.0)
    for t in (0.0, 0.1):
        assert float(force_control.ramped(step, jnp.asarray(t), np).desired_speed) == 0.06


def test_a_soft_start_reaches_the_engine_and_the_policy_file(tmp_path):
    """``base_gains.speed_ramp``: the engine's first step drives along t with kp_v Vd'(0) = 0
    (the design: kp_v Vd), and the policy header carries the soft start."""
    from armrl import policy

    ramp = cfg.load(cfg.ForceConfig, "force-hybrid-pid", ["base_gains.speed_ramp=0.2"])
    design = cfg.load(cfg.ForceConfig, "force-hybrid-pid")
    firsts = []
    for config in (ramp, design):
        setup = ef.force_setup(config, 100.0)
        assert setup.task.base.speed_ramp == config.base_gains.values().get("speed_ramp", 0.0)
        state, _ = fb.reset(setup.task)
        state = fb._physics_step(
            setup.task, state, jnp.zeros(2), fb.plant_interface(setup.task.task)
        )[0]
        firsts.append(float(state.base.speed_error_integral))
    # the speed error integral after one period: dt (Vd'(0) - 0) = 0 with the ramp, dt Vd without
    assert firsts[0] == 0.0 and firsts[1] == pytest.approx(1e-3 * 0.05)
    setup = ef.force_setup(ramp, 100.0)
    actor = td.init(setup.learner, jax.random.key(0)).actor
    path = policy.save(tmp_path / "p.policy", ef.policy_header(ramp, setup, 100.0, 0), actor)
    assert policy.load(path).spec.base.speed_ramp == 0.2
    path = policy.save(
        tmp_path / "d.policy",
        ef.policy_header(design, ef.force_setup(design, 100.0), 100.0, 0),
        actor,
    )
    assert "speed_ramp" not in policy.load(path).header["base"]


def test_scheduled_torque_is_the_closed_form_with_the_scaled_gains():
    """tau = J^T (fn n + ft t), fn = Fd + kp e^a_p eF + ki ∫eF dt - kd e^a_d v_n (module
    docstring), written out by hand for one reading."""
    params = force_control.ForceControlParams()
    a = jnp.asarray([0.3, -1.1])
    n, t = np.asarray([0.6, 0.8]), np.asarray([-0.8, 0.6])
    reading = ContactReading(
        jnp.asarray(0.7), jnp.asarray(0.0), jnp.asarray(0.04), jnp.asarray(-0.01),
        jnp.asarray(n), jnp.asarray(t),
    )  # fmt: skip
    jac = jnp.asarray([[-0.5, -0.2], [0.3, 0.25]])
    state = force_control.ForceControlState(jnp.asarray(0.02), jnp.asarray(0.001))
    tau, new = force_control.update(force_control.scheduled(params, a), state, reading, jac)
    e_f, e_v = params.desired_force - 0.7, params.desired_speed - 0.04
    i_f, i_v = 0.02 + params.dt * e_f, 0.001 + params.dt * e_v
    fn = (
        params.desired_force
        + params.kp_force * math.exp(0.3) * e_f
        + params.ki_force * i_f
        - params.kd_normal * math.exp(-1.1) * (-0.01)
    )
    ft = params.kp_speed * e_v + params.ki_speed * i_v
    expected = np.asarray(jac).T @ (fn * n + ft * t)
    np.testing.assert_allclose(np.asarray(tau), expected, rtol=1e-5)
    np.testing.assert_allclose(float(new.force_error_integral), i_f, rtol=1e-5)


def test_a_zero_gain_action_runs_the_controller_alones_trial():
    """The actor starts with zero outputs (``td.init``): a = 0, exp(0) = 1, so the scheduled
    hybrid's trial is the PID alone's, step for step."""
    config = cfg.load(cfg.ForceConfig, "force-hybrid-pid", ["gain_action=true"])
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = td.init(setup.learner, jax.random.key(0)).actor
    scheduled = np.asarray(jax.jit(lambda a: bf.deterministic_trial(setup, a))(actor))
    alone_task = setup.task._replace(gain_action=False)
    zero = jax.tree.map(jnp.zeros_like, actor)
    alone = np.asarray(jax.jit(lambda a: bf.deterministic_trial(setup, a, alone_task))(zero))
    assert scheduled[0] > 5.0, "a trial this short tests little"
    np.testing.assert_array_equal(scheduled, alone)


def test_a_held_gain_action_is_the_pid_with_those_gains():
    """An actor whose output is the constant a (last layer: no weights, bias b; a = a_max
    tanh(b)) runs the trial of the PID alone with kp_force e^a_p and kd_normal e^a_d."""
    scale = [0.7, 2.8]
    config = cfg.load(
        cfg.ForceConfig, "force-hybrid-pid", ["gain_action=true", f"learner.torque_scale={scale}"]
    )
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = td.init(setup.learner, jax.random.key(0)).actor
    b = jnp.asarray([0.4, 0.9])
    actor = (actor[0], (jnp.zeros_like(actor[1][0]), b))
    a = np.asarray(scale) * np.tanh(np.asarray(b))
    scheduled = np.asarray(jax.jit(lambda w: bf.deterministic_trial(setup, w))(actor))
    base = setup.task.base._replace(
        kp_force=setup.task.base.kp_force * math.exp(a[0]),
        kd_normal=setup.task.base.kd_normal * math.exp(a[1]),
    )
    alone_task = setup.task._replace(gain_action=False, base=base)
    zero = jax.tree.map(jnp.zeros_like, actor)
    alone = np.asarray(jax.jit(lambda w: bf.deterministic_trial(setup, w, alone_task))(zero))
    designed = np.asarray(
        jax.jit(lambda w: bf.deterministic_trial(setup, w, setup.task._replace(gain_action=False)))(
            zero
        )
    )
    assert scheduled[0] > 5.0, "a trial this short tests little"
    np.testing.assert_allclose(scheduled[:4], alone[:4], rtol=1e-4)
    # and the schedule matters: the design's error is another number
    assert abs(designed[1] - scheduled[1]) > 1e-3 * designed[1]


@pytest.mark.parametrize(
    ("base", "tip_force"), [("none", False), ("pid", True)], ids=["no-base", "tip-force"]
)
def test_a_gain_action_needs_a_pid_base_and_joint_torques(base, tip_force):
    config = cfg.load(cfg.ForceConfig, "force-td")
    task = config.task.params(config.task.stiffness[0])
    with pytest.raises(ConfigError) as info:
        fb.block_task(base, task, tip_force_action=tip_force, gain_action=True)
    assert str(info.value).startswith("gain_action:")


def test_base_gains_reach_the_engine_and_the_policy_file(tmp_path):
    """``base_gains`` replaces the design's gains: the engine's trial with a zero learner is
    the PID alone's with those gains set by hand, and the policy file's base carries them."""
    from armrl import policy

    config = cfg.load(
        cfg.ForceConfig, "force-hybrid-pid", ["base_gains.kd_normal=640", "base_gains.ki_force=30"]
    )
    setup = ef.force_setup(config, config.task.stiffness[0])
    assert setup.task.base.kd_normal == 640.0 and setup.task.base.ki_force == 30.0
    assert setup.task.base.kp_force == force_control.ForceControlParams().kp_force
    zero = jax.tree.map(jnp.zeros_like, td.init(setup.learner, jax.random.key(0)).actor)
    design = cfg.load(cfg.ForceConfig, "force-hybrid-pid")
    by_hand = ef.force_setup(design, design.task.stiffness[0]).task
    by_hand = by_hand._replace(base=by_hand.base._replace(kd_normal=640.0, ki_force=30.0))
    tuned = np.asarray(jax.jit(lambda w: bf.deterministic_trial(setup, w))(zero))
    expected = np.asarray(jax.jit(lambda w: bf.deterministic_trial(setup, w, by_hand))(zero))
    np.testing.assert_array_equal(tuned, expected)
    path = policy.save(
        tmp_path / "p.policy", ef.policy_header(config, setup, config.task.stiffness[0], 0), zero
    )
    assert policy.load(path).spec.base == setup.task.base


def test_base_gains_need_a_pid_base():
    config = cfg.load(cfg.ForceConfig, "force-td", ["base_gains.kd_normal=640"])
    with pytest.raises(ConfigError) as info:
        ef.force_setup(config, config.task.stiffness[0])
    assert str(info.value).startswith("base_gains:")
