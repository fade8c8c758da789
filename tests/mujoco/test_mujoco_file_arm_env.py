"""``armrl/MujocoForceTracking-v0`` on an arm from a file: Gymnasium's checker, the same numbers
from the same seed, the same blocks as ``armrl/ForceTracking-v0``'s file-arm mode on the same
file and actions, the same ends, and the refusal of a cylinder with mass."""

from __future__ import annotations

import functools

import gymnasium
import numpy as np
import pytest
from conftest import assert_the_frames_follow_the_arm
from gymnasium.utils.env_checker import check_env

import armrl.envs  # noqa: F401  (registers the ids)
from armrl.errors import ConfigError
from armrl.tasks import force_features as ff
from armrl.tasks.force_tracking import TrialEnd

pytest.importorskip("mujoco")

ENV_ID, REF_ID = "armrl/MujocoForceTracking-v0", "armrl/ForceTracking-v0"
#: tests/envs/test_file_arm_env.py's postures [deg]: planar3 bent, the UR5e at home
ARMS = {
    "planar3.xml": ("tip", list(np.degrees([0.3, 0.6, 0.6]))),
    "ur5e.xml": ("flange", [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]),
}
FD = 10.0  #: [N] the UR5e preset's contact: 5 kN/m, Fd = 10 N, Vd = 5 cm/s
#: docs/arms.md ("Measured", scripts/task_space_trials.py): the task-space controller alone on
#: planar3's table gives mean |F - Fd| = 0.131 N in armrl and in MuJoCo (within 1% of each
#: other; on the shipped arms within 1%, the trained compensators' errors 3-5% apart). An input
#: or a reward off by more than 5% of that error is a different simulation, not MuJoCo's
#: integrator and float64 against armrl's float32.
FORCE_TOL = 0.05 * 0.131  #: [N] on the force error eF = Fd - F (input 0)
#: [cm/s] on the speed error: 5% of the same trials' mean |V - Vd| (0.19 mm/s in both)
SPEED_TOL = 0.05 * 0.019
K, BLOCK = 5000.0, 0.02  #: [N/m] the table's stiffness, [s] the control period
#: per input (``force_features``, contact frame): eF [N]; (Vd - V) / 5; v . n [cm/s], which
#: F = k d turns into dF/dt = k v . n, so FORCE_TOL over a block is FORCE_TOL / (k BLOCK);
#: ∫eF dt / 0.5 over 1 s; dF/dt / 20 [N/s] from two forces a block apart
INPUT_TOL = np.array(
    [FORCE_TOL, SPEED_TOL / 5, 100 * FORCE_TOL / (K * BLOCK), FORCE_TOL / 0.5,
     2 * FORCE_TOL / BLOCK / 20]
)  # fmt: skip
#: r = min(1, ½(|eF| + |eV| / 5)), so a block's mean r, and the reward 1 - r, moves by at
#: most ½ (FORCE_TOL + SPEED_TOL / 5)
REWARD_TOL = 0.5 * (FORCE_TOL + SPEED_TOL / 5)


def table_task(model: str, **changes) -> dict:
    """A table under the tip at 5 kN/m, Fd = 10 N, Vd = 5 cm/s (tests/envs/test_file_arm_env.py)."""
    tip, q0 = ARMS[model]
    return {
        "surface": "line",
        "stiffness": 5000.0,
        "desired_force": FD,
        "desired_speed": 5.0,
        "arm": {"model": model, "tip": tip, "q0_deg": q0},
    } | changes


@functools.cache
def _env(env_id: str, model: str, base: str):
    """One env per id, arm and base for the module (each test resets it)."""
    return gymnasium.make(env_id, task=table_task(model), base=base).unwrapped


@pytest.fixture
def planar3():
    return _env(ENV_ID, "planar3.xml", "pid")


def test_check_env_on_planar3(planar3):
    check_env(planar3)


def test_spaces_are_armrl_s_file_arm_env_s(planar3):
    ref = _env(REF_ID, "planar3.xml", "pid")
    n_obs = ff.n_features(ff.FeatureOptions(contact_frame=True))
    assert planar3.observation_space == ref.observation_space
    assert planar3.observation_space.shape == (n_obs,) == (5,)
    assert planar3.action_space == ref.action_space
    # (2 Fd, Fd) [N] along n and t, as ``default_torque_scale``
    np.testing.assert_array_equal(planar3.torque_scale, np.asarray(ref.func_env.torque_scale))
    np.testing.assert_array_equal(planar3.torque_scale, [2 * FD, FD])


def test_same_seed_same_observations(planar3):
    actions = np.random.default_rng(1).uniform(-0.05, 0.05, (5, 2)).astype(np.float32)

    def run(seed):
        rows = [planar3.reset(seed=seed)[0]]
        for a in actions:
            obs, reward, *_ = planar3.step(a)
            rows.append(np.append(obs, reward))
        return rows[0], np.array(rows[1:])

    first, again = run(0), run(0)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])


def _blocks(model: str, base: str, actions: np.ndarray):
    """Both envs from one task and the same actions: per block (observation, reward,
    terminated, truncated, reason) until either ends."""
    out = []
    for env_id in (ENV_ID, REF_ID):
        env = _env(env_id, model, base)
        rows = [(env.reset(seed=0)[0], 0.0, False, False, 0)]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            rows.append((obs, reward, terminated, truncated, int(info["reason"])))
            if terminated or truncated:
                break
        out.append(rows)
    return out


def test_the_same_actions_give_armrl_s_blocks_on_planar3():
    """1 s (50 blocks of 20 ms) of small random tip forces (±1 N along n, ±0.5 N along t) on
    top of the task-space PID: every input within ``INPUT_TOL`` and every reward within
    ``REWARD_TOL`` of armrl's file-arm mode, neither ending."""
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (50, 2)).astype(np.float32)
    ours, theirs = _blocks("planar3.xml", "pid", actions)
    assert len(ours) == len(theirs) == 51
    for k, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        assert np.all(np.abs(a[0] - b[0]) <= INPUT_TOL), (k, a[0], b[0])
        assert abs(a[1] - b[1]) <= REWARD_TOL, (k, a[1], b[1])
        assert a[2:] == b[2:] == (False, False, 0)
    # the action matters at this tolerance: the force error moves by more than it
    eF = np.array([row[0][0] for row in ours])
    assert np.ptp(eF) > 10 * FORCE_TOL


def test_a_push_past_the_failure_ends_both_on_the_same_block():
    """A 4 N push along n on top of the PID (0.2 of 2 Fd): |Fd - F| passes eq. 17's 2 N and
    both envs end with r = 1 on the same block."""
    actions = np.tile(np.array([0.2, 0.0], np.float32), (10, 1))
    ours, theirs = _blocks("planar3.xml", "pid", actions)
    assert len(ours) == len(theirs) < 11
    assert ours[-1][2:] == theirs[-1][2:] == (True, False, int(TrialEnd.REINFORCEMENT))


def test_a_non_finite_action_ends_the_trial_as_in_armrl():
    ours, theirs = _blocks("planar3.xml", "pid", np.array([[np.nan, 0.0]], np.float32))
    assert ours[-1][2:] == theirs[-1][2:] == (True, False, int(TrialEnd.NON_FINITE))


def test_a_bore_with_mass_is_refused_naming_the_field():
    contact = {"surface_mass": 0.2}
    with pytest.raises(ConfigError, match=r"^task\.contact\.surface_mass: got 0\.2"):
        gymnasium.make(ENV_ID, task=table_task("planar3.xml", surface="bore", contact=contact))


def test_a_file_arm_renders_in_3d():
    """The frames are armrl's 3D drawing (``armrl.envs.render``), as the armrl env's."""
    env = gymnasium.make(ENV_ID, task=table_task("planar3.xml"), render_mode="rgb_array")
    assert_the_frames_follow_the_arm(env)
    assert env.unwrapped.rendered_by == "armrl"


@pytest.mark.slow
def test_check_env_and_armrl_s_blocks_on_the_ur5e():
    """The UR5e (six joints, orientation and posture terms): ``check_env``, then 0.5 s of
    random tip forces (±0.4 N along n, ±0.2 N along t, as tests/envs/test_file_arm_env.py's
    vector check) under the PID agreeing with armrl as on planar3."""
    check_env(_env(ENV_ID, "ur5e.xml", "pid"))
    actions = np.random.default_rng(0).uniform(-0.02, 0.02, (25, 2)).astype(np.float32)
    ours, theirs = _blocks("ur5e.xml", "pid", actions)
    assert len(ours) == len(theirs) == 26
    for k, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        assert np.all(np.abs(a[0] - b[0]) <= INPUT_TOL), (k, a[0], b[0])
        assert abs(a[1] - b[1]) <= REWARD_TOL, (k, a[1], b[1])
        assert a[2:] == b[2:] == (False, False, 0)


@pytest.mark.slow
def test_a_table_with_mass_gives_armrl_s_mean_force_error():
    """A 0.2 kg table damped by 5 N·s/m (MuJoCo: a sprung body touched through a soft contact;
    armrl: the surface's mass moving with the tip), 1 s under the PID with no action: the mean
    |Fd - F| at the block ends within 5% of armrl's (docs/arms.md: 0.16981 and 0.16988 N on the
    same table under the controller alone) and every reward within ``REWARD_TOL``."""
    task = table_task("planar3.xml", contact={"surface_mass": 0.2, "surface_damping": 5.0})
    runs = []
    for env_id in (ENV_ID, REF_ID):
        env = gymnasium.make(env_id, task=task, base="pid").unwrapped
        env.reset(seed=0)
        rows = []
        for _ in range(50):
            obs, reward, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
            assert not (terminated or truncated)
            rows.append((abs(obs[0]), reward))
        runs.append(np.array(rows))
    ours, theirs = runs
    assert abs(ours[:, 0].mean() - theirs[:, 0].mean()) <= 0.05 * theirs[:, 0].mean()
    np.testing.assert_allclose(ours[:, 1], theirs[:, 1], rtol=0, atol=REWARD_TOL)
