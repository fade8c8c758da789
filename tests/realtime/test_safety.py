"""The safety layer (``armrl.control.safety``): its rule against hand-computed values, the numba
binding equal to the JAX one, and closed loops in armrl's simulator with a saved policy: a
stiff wall met at 5 cm/s and a surface that goes away."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64, perturbed_actor

from armrl import config as cfg
from armrl import policy
from armrl.control import safety
from armrl.control.safety import SafetyLimits
from armrl.errors import ConfigError
from armrl.experiments import force as ef
from armrl.learn import td
from armrl.realtime.policy import RealtimePolicy, pack_observation
from armrl.realtime.safety import apply_safety
from armrl.sim import dynamics as dyn
from armrl.sim import surfaces
from armrl.tasks import force_tracking as ft
from armrl.train import evaluate as ev

L1, L2, DT = 0.4, 0.3, 1e-3


def _jacobian(q):
    """Eq. 16's J(theta) in float64 NumPy (an independent copy of the formula)."""
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def _kernel(limits, obs, torque, state=None):
    """The numba binding on one step: (torque, state) after it."""
    state = np.zeros(len(safety.STATE_FIELDS)) if state is None else np.array(state, float)
    out = np.array(torque, np.float64)
    apply_safety(safety.pack(limits), state, np.asarray(obs, np.float64), out, DT, L1, L2)
    return out, state


def _obs(q=(0.8, -0.7), dq=(0.3, -0.2), force=1.0, vn=0.01, n=(0.9, 0.436)):
    n = np.asarray(n) / np.linalg.norm(n)
    return np.array([*q, *dq, force, 0.05, vn, *n, n[1], -n[0]])


_JAX_STEP = jax.jit(safety.step, static_argnums=(0, 8, 9, 10))


def _jax(limits, obs, torque, state=None):
    s = safety.init() if state is None else safety.SafetyState(
        jnp.asarray(state[:2]), *(jnp.asarray(v) for v in state[2:])
    )  # fmt: skip
    out, new = _JAX_STEP(
        limits, s, jnp.asarray(torque), jnp.asarray(obs[:2]), jnp.asarray(obs[2:4]),
        jnp.asarray(obs[4]), jnp.asarray(obs[6]), jnp.asarray(obs[7:9]), L1, L2, DT,
    )  # fmt: skip
    packed = [*np.asarray(new.torque), new.out_of_contact, new.touched, new.retreating]
    return np.asarray(out), np.asarray(packed, float)


def test_default_limits_leave_the_torques_as_commanded():
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = _obs(q=rng.uniform(-2, 2, 2), dq=rng.normal(size=2), force=rng.uniform(0, 5))
        torque = rng.normal(scale=5.0, size=2)
        out, _ = _kernel(SafetyLimits(), obs, torque)
        assert np.array_equal(out, torque)  # bit for bit


def test_torque_and_rate_clamps_are_exact():
    limits = SafetyLimits(torque_limit=(1.0, 2.0))
    out, _ = _kernel(limits, _obs(), [5.0, -7.0])
    assert out.tolist() == [1.0, -2.0]
    # rate: from the last output (0.5, -0.5), at most r dt = (0.1, 0.2) N·m this step
    limits = SafetyLimits(torque_rate_limit=(100.0, 200.0))
    out, state = _kernel(limits, _obs(), [5.0, -5.0], state=[0.5, -0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(out, [0.5 + 100.0 * DT, -0.5 - 200.0 * DT], rtol=1e-15)
    np.testing.assert_array_equal(state[:2], out)
    # both: the rate window reaches past the clamp; the clamp wins and the output is in both
    limits = SafetyLimits(torque_limit=(0.55, 2.0), torque_rate_limit=(100.0, 200.0))
    out, _ = _kernel(limits, _obs(), [5.0, 0.0], state=[0.5, -0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(out, [0.55, -0.5 + 200.0 * DT], rtol=1e-15)


def test_the_force_limit_cuts_the_push_to_its_cap_along_the_normal():
    obs = _obs(force=2.5, vn=0.004)
    q, n = obs[:2], obs[7:9]
    t = np.array([n[1], -n[0]])
    jac = _jacobian(q)
    # the commanded tip force: 6 N along n, 3 N along t
    torque = jac.T @ (6.0 * n + 3.0 * t)
    limits = SafetyLimits(force_limit=2.0, force_gain=0.5, force_damping=100.0)
    out, _ = _kernel(limits, obs, torque)
    tip = np.linalg.solve(jac.T, out)
    cap = (1 + 0.5) * 2.0 - 0.5 * 2.5 - 100.0 * 0.004  # p_max = F_max + k_f (F_max - F) - c_n v_n
    np.testing.assert_allclose(tip @ n, cap, rtol=1e-12)
    np.testing.assert_allclose(tip @ t, 3.0, rtol=1e-12)  # the drive along t untouched
    # far below the cap: the torques as commanded
    far, _ = _kernel(SafetyLimits(force_limit=20.0), obs, torque)
    assert np.array_equal(far, torque)
    # pulling away (a negative push) is never cut
    away = jac.T @ (-6.0 * n)
    assert np.array_equal(_kernel(limits, obs, away)[0], away)


def test_retreat_after_contact_lost_for_longer_than_the_grace():
    limits = SafetyLimits(contact_grace=0.0025, retreat_damping=80.0)
    torque = np.array([1.0, -1.0])
    state = None
    # never touched: no retreat however long out of contact (the approach)
    for _ in range(10):
        out, state = _kernel(limits, _obs(force=0.0), torque, state)
        np.testing.assert_array_equal(out, torque)
    out, state = _kernel(limits, _obs(force=1.0), torque, state)  # touches
    assert state[3] == 1.0 and state[2] == 0.0
    lost = _obs(force=0.01)
    for _ in range(2):  # 1 and 2 ms out of contact: within the grace
        out, state = _kernel(limits, lost, torque, state)
        np.testing.assert_array_equal(out, torque)
    out, state = _kernel(limits, lost, torque, state)  # 3 ms > 2.5 ms: retreat
    jac = _jacobian(lost[:2])
    np.testing.assert_allclose(out, -jac.T @ (80.0 * jac @ lost[2:4]), rtol=1e-12)
    out, state = _kernel(limits, _obs(force=1.0), torque, state)  # latched until a new run
    assert state[4] == 1.0 and not np.allclose(out, torque)


@pytest.mark.precision
def test_the_numba_and_jax_bindings_agree_field_by_field():
    rng = np.random.default_rng(1)
    limits = SafetyLimits(
        force_limit=2.0,
        torque_limit=(3.0, 2.5),
        torque_rate_limit=(800.0, 600.0),
        force_gain=0.7,
        force_damping=300.0,
        contact_grace=0.002,
        retreat_damping=60.0,
    )
    tol = {"rtol": 1e-9, "atol": 1e-12} if X64 else {"rtol": 2e-5, "atol": 1e-5}
    fast = slow = None
    for k in range(60):
        obs = _obs(
            q=rng.uniform(-1.5, 1.5, 2) + np.array([0.0, 0.3]),
            dq=rng.normal(size=2),
            force=0.0 if 20 <= k < 30 else rng.uniform(0, 4),
            vn=rng.normal(scale=0.05),
            n=rng.normal(size=2),
        )
        torque = rng.normal(scale=3.0, size=2)
        out_fast, fast = _kernel(limits, obs, torque, fast)
        out_slow, slow = _jax(limits, obs, torque, slow)
        np.testing.assert_allclose(out_fast, out_slow, **tol)
        for i, name in enumerate(safety.STATE_FIELDS):
            assert fast[i] == pytest.approx(slow[i], rel=tol["rtol"], abs=tol["atol"]), name
        slow = fast.copy()  # the next step from the same state
    assert fast[4] == 1.0  # the run reached the retreat


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"force_limit": -1.0}, "safety.force_limit"),
        ({"torque_limit": [1.0, math.nan]}, "safety.torque_limit[1]"),
        ({"torque_rate_limit": -5.0}, "safety.torque_rate_limit[0]"),
        ({"retreat_damping": math.inf}, "safety.retreat_damping"),
        ({"force_limt": 1.0}, "safety.force_limt"),
    ],
)
def test_bad_limits_name_the_field(table, field):
    with pytest.raises(ConfigError) as err:
        safety.limits_of(table)
    assert err.value.field == field and "\n" not in str(err.value)
    assert safety.limits_of({"torque_limit": 4.0}).torque_limit == (4.0, 4.0)


# -- closed loops with a saved policy ----------------------------------------------------------


@pytest.fixture(scope="module")
def hybrid(tmp_path_factory):
    """force-hybrid-pid's policy file (made-up learned weights), its task and the jitted plant."""
    config = cfg.load(cfg.ForceConfig, "force-hybrid-pid")
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(0)).actor, 0)
    header = ef.policy_header(config, setup, config.task.stiffness[0], 0)
    path = policy.save(tmp_path_factory.mktemp("safety") / "p.policy", header, actor)
    task = ev.force_task(header, ev.task_config(header))
    step = jax.jit(ft.step)  # the task is an argument: one program for every surface
    read = jax.jit(policy.ForceObservation.of_task)
    return path, task, step, read


def test_jax_act_with_the_layer_equals_the_numba_act(hybrid):
    path, task, step, read = hybrid
    limits = {"force_limit": 1.05, "torque_limit": 0.3, "torque_rate_limit": 200.0}
    loaded = policy.load(path, safety=limits)
    fast = RealtimePolicy(loaded)  # the loaded policy's limits
    assert fast.safety == loaded.safety == safety.limits_of(limits)
    state, _ = ft.reset(task)
    pure = loaded.init_state()
    jitted = jax.jit(loaded.step)
    clipped = 0
    for _ in range(40):
        obs = read(task, state)
        expected, pure = jitted(pure, obs)
        torque = fast.act(pack_observation(obs))
        np.testing.assert_allclose(torque, np.asarray(expected), rtol=1e-9 if X64 else 2e-5,
                                   atol=1e-6)  # fmt: skip
        clipped += int(np.isclose(np.abs(torque).max(), 0.3))
        state, *_ = step(task, state, jnp.asarray(expected))
    assert clipped > 0  # the limits did something


def _stiff_wall_trial(hybrid, limits, steps=300):
    """The hybrid asked for 200 N against a 1e5 N/m wall tangent to its bore at the start tip,
    the tip meeting it at 5 cm/s along the normal: the true normal force [N] at every step."""
    path, task, step, read = hybrid
    arm = task.plant.arm
    tip = dyn.tip_position(arm, task.q0)
    _, n, _ = surfaces.contact_frame(task.plant.surface, tip)
    wall = task._replace(plant=task.plant.replace(surface=surfaces.Line(tip, n, 1e5, 1.0)))
    state, _ = ft.reset(wall)
    dq = jnp.linalg.solve(dyn.jacobian(arm, task.q0), 0.05 * n)
    state = state._replace(plant=state.plant._replace(dq=dq))
    fast = RealtimePolicy(policy.load(path).for_task(desired_force=200.0), limits)
    forces = []
    for _ in range(steps):
        torque = fast.act(pack_observation(read(wall, state)))
        state, _, _, _, info = step(wall, state, jnp.asarray(torque))
        forces.append(float(info.force))
    jac, mass = dyn.jacobian(arm, task.q0), dyn.mass_matrix(arm, task.q0)
    effective_mass = 1.0 / float(n @ jac @ jnp.linalg.solve(mass, jac.T @ n))
    return np.asarray(forces), 0.05 * math.sqrt(1e5 * effective_mass)


def test_a_stiff_wall_met_at_5_cm_s_stays_within_10_percent_of_the_force_limit(hybrid):
    limit = 80.0
    forces, impact = _stiff_wall_trial(hybrid, SafetyLimits(force_limit=limit))
    # the impact v sqrt(k Lambda_n) is beyond a torque filter; the limit lies above it
    assert 40.0 < impact < 0.75 * limit
    assert forces.max() <= 1.1 * limit
    assert forces[-50:].min() > 0.95 * limit  # pressed at the limit, not bounced off
    unlimited, _ = _stiff_wall_trial(hybrid, None, steps=60)
    assert unlimited.max() > 2.0 * limit  # without the layer the policy presses far harder


def test_the_tip_stops_within_2_cm_when_the_surface_goes_away(hybrid):
    """In contact on the trained bore for 0.3 s, then the bore's wall moves 1 m away."""
    path, task, step, read = hybrid
    limits = SafetyLimits(
        force_limit=5.0,
        torque_limit=(5.0, 5.0),
        torque_rate_limit=(500.0, 500.0),
        contact_grace=0.05,
    )
    gone = task._replace(
        plant=task.plant.replace(surface=task.plant.surface._replace(radius=0.08 + 1.0))
    )

    def trial(layer, seconds):
        fast = RealtimePolicy(policy.load(path), layer)
        state, _ = ft.reset(task)
        torques, tips = [], []
        for k in range(round(seconds / DT)):
            here = task if k < 300 else gone
            torque = fast.act(pack_observation(read(here, state))).copy()
            state, *_ = step(here, state, jnp.asarray(torque))
            torques.append(torque)
            q1, q2 = np.asarray(state.plant.q, np.float64)
            tips.append([L1 * math.cos(q1) + L2 * math.cos(q1 + q2),
                         L1 * math.sin(q1) + L2 * math.sin(q1 + q2)])  # fmt: skip
        tips = np.asarray(tips)
        return np.asarray(torques), np.linalg.norm(tips[300:] - tips[299], axis=1), tips

    torques, moved, tips = trial(limits, 1.2)
    assert moved.max() <= 0.02
    assert np.linalg.norm(tips[-1] - tips[-11]) / (10 * DT) < 1e-3  # [m/s]: at rest
    assert np.abs(torques).max(axis=0).tolist() <= [5.0, 5.0]
    rates = np.abs(np.diff(np.vstack([np.zeros(2), torques]), axis=0)) / DT
    assert (rates <= 500.0 * (1 + 1e-9)).all()
    _, unlimited, _ = trial(None, 0.6)
    assert unlimited.max() > 0.02  # without the layer the arm runs on


def test_the_learner_on_line_sends_the_clamped_torque_and_learns_as_without(hybrid):
    """``RealtimeTDForce`` with a torque limit: every torque sent is the unlimited learner's,
    clipped (the same observations, the same seed), and the learner's weights stay the same."""
    from armrl.realtime.td_force import RealtimeTDForce

    loaded = policy.load(hybrid[0])
    rng = np.random.default_rng(4)
    (w1, _), _ = loaded.weights
    n_in, n_h = w1.shape
    critic = [(rng.normal(size=(n_in, n_h)), np.zeros(n_h)), (rng.normal(size=(n_h, 1)), [0.0])]
    free = RealtimeTDForce(loaded, critic, 0.0, seed=3)
    limited = RealtimeTDForce(loaded, critic, 0.0, seed=3, safety={"torque_limit": 0.05})
    clipped = 0
    for _ in range(60):
        obs = _obs(q=rng.uniform(0.3, 1.0, 2) * [1, -1], force=rng.uniform(0.5, 1.5))
        want = free.step(obs).copy()
        got = limited.step(obs)
        np.testing.assert_array_equal(got, np.clip(want, -0.05, 0.05))
        clipped += int(np.abs(want).max() > 0.05)
    assert clipped > 0
    for name, value in free.weights().items():
        np.testing.assert_array_equal(limited.weights()[name], value, err_msg=name)
