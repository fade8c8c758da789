"""The real-time path of a force policy on an arm from a file (``armrl.realtime.arm``): the
numba kernel against the policy's JAX step (``armrl.policy.file_arm.step``) along a trial, the
JAX step against the training engine's blocks, the surface frames against
``armrl.sim.surfaces3d``, the safety layer against its rule written out here, and the errors."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64, perturbed_actor

from armrl import config as cfg
from armrl import policy
from armrl.errors import ConfigError
from armrl.experiments import force as ef
from armrl.learn import td
from armrl.policy import file_arm
from armrl.realtime import arm as rt_arm
from armrl.realtime import arm_kernel as kernel
from armrl.sim import surfaces3d as s3
from armrl.tasks import force_features as ff

STEPS = 60  #: twelve control blocks of the UR5e preset (5 ms at 1 ms)
CHECKED = (0, 1, 7, 19, 20, 21, 33, 40, 59)  #: decisions, their next steps and mid-block steps


@pytest.fixture(scope="module")
def ur5e(tmp_path_factory):
    """A force-hybrid-ur5e policy (fresh weights, moved so that it outputs something), its
    setup and its real-time controller."""
    config = cfg.load(cfg.ForceConfig, "force-hybrid-ur5e")
    k = config.task.stiffness[0]
    setup = ef.force_setup(config, k)
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(0)).actor, 0)
    path = policy.save(
        tmp_path_factory.mktemp("arm") / "ur5e.policy", ef.policy_header(config, setup, k, 0), actor
    )
    loaded = policy.load(path)
    return setup, loaded, rt_arm.load(loaded)


def _trial(setup, controller, steps: int = STEPS):
    """The controller on the arm in MuJoCo (the plant; its sensors read F): per step the
    measurements, the loop state before the step, the torque and the state after."""
    from armrl.mujoco.arm import MujocoArmPlant

    task = setup.task.task
    arm_cfg = cfg.load(cfg.ForceConfig, "force-hybrid-ur5e").task.arm
    mj = MujocoArmPlant(arm_cfg.model, arm_cfg.tip, task.plant)
    mj.reset(np.asarray(task.q0, float))
    controller.reset()
    rows = []
    for _ in range(steps):
        q, dq = mj.state()
        force = float(mj.reading()[0].force)
        before = controller.state
        tau = controller.act(controller.observe(q, dq, force)).copy()
        rows.append((q, dq, force, before, tau, controller.state, controller.features))
        mj.step(tau)
    return rows


def _as_state(row: np.ndarray) -> file_arm.ArmPolicyState:
    from armrl.control import task_space as ts

    return file_arm.ArmPolicyState(
        jnp.asarray(int(row[0]), jnp.int32),
        jnp.asarray(row[1:3]),
        jnp.asarray(row[3]),
        jnp.asarray(row[4]),
        ts.TaskSpaceState(jnp.asarray(row[5]), jnp.asarray(row[6])),
    )


def _flat(state: file_arm.ArmPolicyState) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(x, np.float64)) for x in jax.tree.leaves(state)])


@pytest.mark.precision
@pytest.mark.skipif(not X64, reason="float64 comparison (the x64 pass of make test)")
def test_kernel_equals_the_jax_step_along_a_trial(ur5e):
    """At decisions, the steps after them and mid-block: the same torques, loop state and
    learner inputs as the JAX step from the kernel's state before the step (float64)."""
    setup, loaded, controller = ur5e
    rows = _trial(setup, controller)
    forces = [r[2] for r in rows]
    assert max(forces) > 1.0  # in contact: the force law's terms all act
    spec, model = controller.spec, controller.model
    picked = [rows[i] for i in CHECKED]
    states = jax.tree.map(lambda *xs: jnp.stack(xs), *[_as_state(r[3]) for r in picked])
    q = jnp.asarray(np.stack([r[0] for r in picked]))
    dq = jnp.asarray(np.stack([r[1] for r in picked]))
    force = jnp.asarray([r[2] for r in picked])

    def one(s, q, dq, f):
        tau, new = file_arm.step(spec, model, loaded.weights, s, q, dq, f)
        return tau, new, file_arm.features(spec, model, s, q, dq, f)

    tau, new, feats = jax.jit(jax.vmap(one))(states, q, dq, force)
    for i, (k, row) in enumerate(zip(CHECKED, picked, strict=True)):
        np.testing.assert_allclose(row[4], tau[i], rtol=1e-10, atol=1e-10, err_msg=f"k={k}")
        expected = _flat(jax.tree.map(lambda a, i=i: a[i], new))
        np.testing.assert_allclose(row[5], expected, rtol=1e-12, atol=1e-14, err_msg=f"k={k}")
        if k % spec.period_steps == 0:
            np.testing.assert_allclose(row[6], feats[i], rtol=1e-12, atol=1e-14)
    names = ff.names(spec.options)
    assert names[:5] == ("force_error", "speed_error", "normal_velocity",
                         "force_error_integral", "force_rate")  # fmt: skip


@pytest.mark.slow
def test_jax_step_equals_the_engine_blocks(ur5e):
    """Per step ``file_arm.step`` on armrl's arm plant gives the training engine's blocks
    (``force_blocks.step`` with the actor's mean) over three blocks."""
    from armrl.sim import arm_plant
    from armrl.tasks import force_blocks as fb

    setup, loaded, controller = ur5e
    bt, plant = setup.task, setup.plant
    start, x = fb.reset(bt, plant)
    block = jax.jit(lambda s, a: fb.step(bt, s, a, setup.period_steps, plant)[:2])
    engine = start
    ends = []
    for _ in range(3):
        engine, x = block(engine, td.policy_mean(setup.learner, loaded.weights, x))
        ends.append(engine.task.plant)
    spec, model = controller.spec, controller.model
    run = jax.jit(lambda s, q, dq, f: file_arm.step(spec, model, loaded.weights, s, q, dq, f))
    plant_step = jax.jit(lambda s, tau: arm_plant.step(bt.task.plant, s, tau))
    sensed = jax.jit(lambda s: arm_plant.observe(bt.task.plant, s).contact.force)
    ps, state = start.task.plant, file_arm.init_state(spec)
    for k in range(3 * setup.period_steps):
        tau, state = run(state, ps.q, ps.dq, sensed(ps))
        ps = plant_step(ps, tau)
        if (k + 1) % setup.period_steps == 0:
            end = ends[(k + 1) // setup.period_steps - 1]
            np.testing.assert_allclose(ps.q, end.q, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(ps.dq, end.dq, rtol=1e-9, atol=1e-12)


SURFACES = [
    s3.Plane(jnp.array([0.1, -0.2, 0.3]), jnp.array([0.0, 0.0, -1.0]), jnp.array([1.0, 0, 0])),
    s3.Plane(
        jnp.array([0.1, -0.2, 0.3]),
        jnp.array([0.0, 0.6, -0.8]),
        jnp.array([1.0, 0, 0]),
        path_radius=0.05,
        direction=-1.0,
    ),
    s3.Cylinder(jnp.array([0.0, 0.1, 0.2]), jnp.array([0.0, 0.0, 1.0]), 0.08, side=1.0),
    s3.Cylinder(
        jnp.array([0.0, 0.1, 0.2]), jnp.array([0.6, 0.0, 0.8]), 0.1, side=-1.0, direction=-1.0
    ),
    s3.Sphere(jnp.array([0.2, 0.0, 0.1]), jnp.array([0.0, 0.0, 1.0]), 0.1, height=0.03),
    s3.Sphere(
        jnp.array([0.2, 0.0, 0.1]), jnp.array([0.0, 0.8, 0.6]), 0.2, side=1.0, direction=-1.0
    ),
]


@pytest.mark.precision
@pytest.mark.parametrize("surface", SURFACES, ids=lambda s: type(s).__name__)
def test_surface_frames_equal_surfaces3d(surface, rng):
    """n, t, b and the path error e at 20 random tip positions, as ``surfaces3d``."""
    packed = kernel.pack_surface(surface)
    points = rng.uniform(-0.4, 0.4, (20, 3))
    depth, n, t = s3.contact_frame(surface, jnp.asarray(points))
    e, b = s3.path_frame(surface, jnp.asarray(points))
    tol = 1e-12 if X64 else 2e-5
    for i, p in enumerate(points):
        vec = np.zeros((4, 3))
        got = kernel.frames(packed, p, vec[0], vec[1], vec[2], vec[3])
        np.testing.assert_allclose(vec[0], n[i], rtol=tol, atol=tol)
        np.testing.assert_allclose(vec[1], t[i], rtol=tol, atol=tol)
        np.testing.assert_allclose(vec[2], b[i], rtol=tol, atol=tol)
        np.testing.assert_allclose(got, e[i], rtol=tol, atol=tol)
    del depth


def _rule(limits, layer, tau_c, obs, push, n_vec, dt, n):
    """The safety layer's rule on an arm of n joints (``armrl.realtime.arm``'s docstring),
    written out in NumPy: ``(tau, layer)``."""
    fmax, kf, cn, threshold, grace, damping = limits[:6]
    tmax, rmax = limits[6 : 6 + n], limits[6 + n :]
    out, touched, back, _, prev = layer[0], layer[1], layer[2], layer[3], layer[4:]
    q, dq, force = obs[:n], obs[n : 2 * n], obs[2 * n]
    del q
    jac = obs[2 * n + 7 : 5 * n + 7].reshape(3, n)
    bias = obs[8 * n + 7 :]
    touched = 1.0 if force >= threshold else touched
    out = 0.0 if force >= threshold else out + dt
    back = 1.0 if (touched > 0.5 and out > grace) else back
    v = jac @ dq
    vn = v @ n_vec
    cut = max(push - ((1 + kf) * fmax - kf * force - cn * vn), 0.0)
    tau = tau_c - cut * (jac.T @ n_vec)
    if back > 0.5:
        tau = bias - damping * (jac.T @ v)
    tau = np.clip(np.clip(tau, prev - rmax * dt, prev + rmax * dt), -tmax, tmax)
    return tau, np.concatenate([[out, touched, back, push], tau])


def test_safety_layer_follows_its_rule(ur5e):
    """On the policy's torques (the same controller without the layer, on the same
    measurements): the limits bind and the output is the rule's, step by step, through a
    contact loss and the retreat."""
    setup, loaded, _ = ur5e
    limits = {"force_limit": 10.5, "torque_limit": [40.0, 40.0, 20.0, 5.0, 5.0, 5.0],
              "torque_rate_limit": 2000.0, "contact_grace": 0.005}  # fmt: skip
    safe = rt_arm.RealtimeArmPolicy(loaded, safety=limits)
    plain = rt_arm.RealtimeArmPolicy(loaded)
    packed, n = rt_arm.pack_limits(safe.safety), safe.joints
    task = setup.task.task
    q, dq = np.asarray(task.q0, float), np.zeros(n)
    terms = [np.asarray(x, float) for x in safe.model_terms(q, dq)]
    rng = np.random.default_rng(3)
    layer = np.zeros(4 + n)
    bound = {"rate": 0, "torque": 0, "force": 0, "retreat": 0}
    for k in range(40):
        force = 12.0 + rng.normal() if k < 25 else 0.0  # in contact, then lost
        dq_k = 0.05 * rng.normal(size=n)
        obs = safe.observation(q, dq_k, force, *terms).copy()
        tau_c = plain.act(obs).copy()
        state = plain.state
        tip, n_vec = terms[0], np.asarray(s3.contact_frame(task.plant.surface, terms[0])[1])
        del tip
        base = setup.task.base
        vn = (terms[2] @ dq_k) @ n_vec
        push = (base.desired_force + base.kp_force * (base.desired_force - force)
                + base.ki_force * state[5] - base.kd_normal * vn + state[1])  # fmt: skip
        expected, layer_next = _rule(packed, layer, tau_c, obs, push, n_vec, 1e-3, n)
        tau = safe.act(obs)
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9, err_msg=f"k={k}")
        bound["rate"] += bool(np.any(np.abs(tau - layer[4:]) >= 2.0 - 1e-9))
        bound["torque"] += bool(np.any(np.abs(tau) >= packed[6 : 6 + n] - 1e-9))
        bound["force"] += push > (1 + 1.0) * 10.5 - force - 2000.0 * vn
        bound["retreat"] += layer_next[2] > 0.5
        layer = layer_next
    assert all(count > 0 for count in bound.values()), bound


def test_errors_name_the_field(ur5e, tmp_path):
    """A wrong observation length, another arm file, a bad safety field: one-line
    ``ConfigError``; non-finite measurements give zero torque and ``failed``."""
    _, loaded, controller = ur5e
    with pytest.raises(ConfigError, match="observation") as err:
        controller.act(np.zeros(controller.observation_size - 1))
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"task\.arm\.model: got 'panda\.xml'.*sha256"):
        rt_arm.RealtimeArmPolicy(loaded, arm="panda.xml")
    with pytest.raises(ConfigError, match=r"safety\.torque_limit"):
        rt_arm.RealtimeArmPolicy(loaded, safety={"torque_limit": [1.0, 2.0]})
    with pytest.raises(ConfigError, match=r"observation\.jacobian"):
        controller.observation(np.zeros(6), np.zeros(6), 0.0, np.zeros(3), np.zeros(3),
                               np.zeros((3, 5)), np.zeros((3, 6)), np.zeros(6))  # fmt: skip
    obs = np.zeros(controller.observation_size)
    obs[3] = math.nan
    controller.reset()
    assert not np.any(controller.act(obs)) and controller.failed
    controller.reset()
    assert not controller.failed


def test_policy_load_takes_a_safety_layer_per_joint_of_its_arm(ur5e, tmp_path):
    """``armrl.policy.load(path, safety=...)`` on an arm file's policy checks a per-joint limit
    against the arm's joints (6 on the UR5e, not the two-link arm's 2) and the real-time
    controller built from it carries those limits."""
    _, loaded, _ = ur5e
    path = tmp_path / "ur5e.policy"
    path.write_bytes(policy.to_bytes(loaded.header, loaded.weights))
    limits = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    safe = policy.load(path, safety={"torque_limit": limits, "force_limit": 50.0})
    assert safe.safety.torque_limit == tuple(limits)
    assert rt_arm.load(safe).safety.torque_limit == tuple(limits)
    with pytest.raises(ConfigError, match=r"safety\.torque_limit.*one per joint \(6\)"):
        policy.load(path, safety={"torque_limit": [1.0, 2.0]})


OTHER_ARMS = {
    # 3 joints, no orientation term; the servo layer (base "none": no force or speed loop)
    "planar3": ("force-td-planar3", []),
    # the cylinder's frames and orientation target (slow)
    "ur5e-bore": ("force-hybrid-ur5e", ["task.surface=bore"]),
    # 7 joints: redundant, the null space of six task rows (slow)
    "panda": ("force-hybrid-panda", []),
}


@pytest.mark.precision
@pytest.mark.skipif(not X64, reason="float64 comparison (the x64 pass of make test)")
@pytest.mark.parametrize(
    "case", [c if c == "planar3" else pytest.param(c, marks=pytest.mark.slow) for c in OTHER_ARMS]
)
def test_kernel_equals_the_jax_step_at_random_states(case, tmp_path, rng):
    """Torques and loop state at 12 random states (joint state, force, loop state; every
    third a decision) on the other arms and surfaces."""
    preset, overrides = OTHER_ARMS[case]
    config = cfg.load(cfg.ForceConfig, preset, overrides)
    k = config.task.stiffness[0]
    setup = ef.force_setup(config, k)
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(1)).actor, 1)
    path = policy.save(tmp_path / "p.policy", ef.policy_header(config, setup, k, 0), actor)
    loaded = policy.load(path)
    controller = rt_arm.load(loaded)
    spec, model, n = controller.spec, controller.model, controller.joints
    m = 12
    q = np.asarray(model.posture) + 0.2 * rng.standard_normal((m, n))
    dq = 0.5 * rng.standard_normal((m, n))
    force = rng.uniform(0.0, 20.0, m)
    rows = rng.standard_normal((m, len(kernel.STATE_FIELDS)))
    rows[:, 0] = [spec.period_steps * i if i % 3 == 0 else 1 + 7 * i for i in range(m)]
    states = jax.tree.map(lambda *xs: jnp.stack(xs), *[_as_state(r) for r in rows])
    run = jax.jit(jax.vmap(lambda s, q, dq, f: file_arm.step(spec, model, loaded.weights, s,
                                                             q, dq, f)))  # fmt: skip
    tau, new = run(states, jnp.asarray(q), jnp.asarray(dq), jnp.asarray(force))
    for i in range(m):
        controller.reset()
        controller.state = rows[i]
        got = controller.act(controller.observe(q[i], dq[i], force[i]))
        np.testing.assert_allclose(got, tau[i], rtol=1e-10, atol=1e-10, err_msg=f"state {i}")
        expected = _flat(jax.tree.map(lambda a, i=i: a[i], new))
        np.testing.assert_allclose(controller.state, expected, rtol=1e-12, atol=1e-13)


@pytest.mark.slow
def test_closed_loop_in_mujoco_equals_policy_trial(ur5e):
    """A 10 s trial in MuJoCo with the real-time controller (its model terms from armrl's
    model) gives ``armrl.mujoco.arm.policy_trial``'s mean |F - Fd| and |V - Vd|."""
    from armrl.mujoco.arm import MujocoArmPlant, policy_trial

    setup, loaded, controller = ur5e
    task = setup.task.task
    arm_cfg = cfg.load(cfg.ForceConfig, "force-hybrid-ur5e").task.arm
    mj = MujocoArmPlant(arm_cfg.model, arm_cfg.tip, task.plant)
    row = policy_trial(mj, setup, loaded.weights)
    assert row[0] == 10.0  # the full trial, no failure
    mj.reset(np.asarray(task.q0, float))
    controller.reset()
    fd, vd, steps = float(task.desired_force), float(task.desired_speed), 10_000
    errors = np.zeros(2)
    force = float(mj.reading()[0].force)
    for _ in range(steps):
        q, dq = mj.state()
        mj.step(controller.act(controller.observe(q, dq, force)))
        c = mj.reading()[0]
        force = float(c.force)
        errors += [abs(fd - force), abs(vd - 100.0 * float(c.tangential_velocity))]
    np.testing.assert_allclose(errors / steps, row[1:3], rtol=1e-9)
