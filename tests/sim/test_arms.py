"""armrl.sim.arms (CRBA/RNEA in JAX on arms read from MJCF/URDF) against independent references,
in float64 (``jax.enable_x64``) at 128 random states per arm:

    * MuJoCo on the same file: ``mj_fullM``, ``qfrc_bias``, ``qacc`` of ``mj_forward`` (torques
      in ``qfrc_applied``, constraints and actuators off), ``site_xpos``/``mj_jacSite`` (a tip
      body: ``xpos``/``mj_jacBody``), for every shipped arm and a random chain;
    * Pinocchio (``pin``) on the URDF arm: ``crba``, ``nonLinearEffects``, ``aba``, the tip
      frame's placement and translational Jacobian;
    * the published DH tables of the UR5e and the Panda for the tip's position;
    * armrl's analytic two-link model (``armrl.sim.dynamics``, eqs. 13-15) for the paper's arm;
    * energy conservation without damping along RK4 trajectories.

Relative errors are norm-wise per state: max |ours - reference| / max |reference|.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl.errors import ConfigError
from armrl.sim import arms
from armrl.sim import dynamics as two_link
from armrl.sim.arms import lanes

mujoco = pytest.importorskip("mujoco")

ARMS = Path(__file__).resolve().parents[2] / "configs" / "arms"
SHIPPED = {
    "paper-two-link.xml": "tip",
    "planar3.xml": "tip",
    "planar3.urdf": "tip",
    "ur5e.xml": "flange",
    "panda.xml": "flange",
}
STATES = 128  #: random states per arm
RTOL = 1e-9  #: the required relative error in float64


@pytest.fixture(autouse=True)
def x64():
    with jax.enable_x64(True):
        yield


def rel_error(ours, reference) -> float:
    """The largest norm-wise relative error over the states (leading axis)."""
    ours, reference = np.asarray(ours), np.asarray(reference)
    axes = tuple(range(1, reference.ndim))
    scale = np.maximum(np.abs(reference).max(axis=axes), 1e-300)
    return float((np.abs(ours - reference).max(axis=axes) / scale).max())


def random_states(arm: arms.Arm, rng: np.random.Generator, n: int = STATES):
    """q inside the joint ranges (within +-pi where unlimited), dq in +-3, tau in the torque
    limits (+-10 where unlimited)."""
    low, high = (
        np.clip(arm.joint_range[:, 0], -np.pi, None),
        np.clip(arm.joint_range[:, 1], None, np.pi),
    )
    q = rng.uniform(low, high, (n, arm.dof))
    dq = rng.uniform(-3.0, 3.0, (n, arm.dof))
    t_low, t_high = (
        np.clip(arm.torque_range[:, 0], -10, None),
        np.clip(arm.torque_range[:, 1], None, 10),
    )
    tau = rng.uniform(t_low, t_high, (n, arm.dof))
    return q, dq, tau


@jax.jit
def _compute(arm, q, dq, tau):
    return {
        "M": arms.mass_matrix(arm, q),
        "bias": arms.bias_torques(arm, q, dq),
        "qacc": arms.forward_dynamics(arm, q, dq, tau),
        "tip": arms.tip_position(arm, q),
        "jac": arms.tip_jacobian(arm, q),
    }


def ours(arm: arms.Arm, q, dq, tau) -> dict[str, np.ndarray]:
    """Every quantity, vmapped over the states, in one program (the arm is an argument: arms
    with as many joints share it)."""
    return {k: np.asarray(v) for k, v in _compute(arm, q, dq, tau).items()}


def mujoco_reference(path: Path, tip: str, q, dq, tau) -> dict[str, np.ndarray]:
    model = arms.compile_file(path)
    model.opt.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_ACTUATION
    )
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tip)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tip)
    n = model.nv
    out = {k: [] for k in ("M", "bias", "qacc", "tip", "jac")}
    for qi, dqi, ti in zip(q, dq, tau, strict=True):
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = qi, dqi, ti
        mujoco.mj_forward(model, data)
        full, jac = np.zeros((n, n)), np.zeros((3, n))
        mujoco.mj_fullM(model, data, full)
        if site >= 0:
            mujoco.mj_jacSite(model, data, jac, None, site)
            point = data.site_xpos[site]
        else:
            mujoco.mj_jacBody(model, data, jac, None, body)
            point = data.xpos[body]
        for key, value in zip(out, (full, data.qfrc_bias, data.qacc, point, jac), strict=True):
            out[key].append(np.array(value))
    return {k: np.array(v) for k, v in out.items()}


def assert_matches(mine: dict, reference: dict, rtol: float = RTOL) -> None:
    errors = {k: rel_error(mine[k], reference[k]) for k in reference}
    assert max(errors.values()) <= rtol, errors


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_arm_matches_mujoco(name, rng):
    path, tip = ARMS / name, SHIPPED[name]
    arm = arms.load(path, tip=tip)
    q, dq, tau = random_states(arm, rng)
    reference = mujoco_reference(path, tip, q, dq, tau)
    assert np.abs(reference["bias"]).max() > 0.1  # the states exercise the bias terms
    assert_matches(ours(arm, q, dq, tau), reference)


def _point_cloud_inertia(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """A physically valid (mass, centre, inertia about it) from four random point masses."""
    masses = rng.uniform(0.2, 2.0, 4)
    points = rng.normal(0.0, 0.1, (4, 3))
    com = masses @ points / masses.sum()
    d = points - com
    inertia = sum(m * (r @ r * np.eye(3) - np.outer(r, r)) for m, r in zip(masses, d, strict=True))
    return com, inertia, float(masses.sum())


def random_chain_mjcf(rng: np.random.Generator, joints: int = 6) -> str:
    """A serial chain with mixed hinge/slide joints, random axes, anchors, body poses,
    reference positions, inertias, damping, armature, springs, a massive welded body on each
    link, a random gravity and a tip site off the last body's origin."""

    def vec(scale: float) -> str:
        return " ".join(f"{x:.17g}" for x in rng.normal(0.0, scale, 3))

    def quat() -> str:
        return " ".join(f"{x:.17g}" for x in rng.normal(0.0, 1.0, 4))

    def inertial() -> str:
        com, inertia, mass = _point_cloud_inertia(rng)
        full = [
            inertia[0, 0],
            inertia[1, 1],
            inertia[2, 2],
            inertia[0, 1],
            inertia[0, 2],
            inertia[1, 2],
        ]
        full_text = " ".join(f"{x:.17g}" for x in full)
        pos = " ".join(f"{x:.17g}" for x in com)
        return f'<inertial pos="{pos}" mass="{mass:.17g}" fullinertia="{full_text}"/>'

    body = ""
    for i in reversed(range(joints)):
        kind = "hinge" if i % 3 != 1 else "slide"
        joint = (
            f'<joint name="j{i}" type="{kind}" axis="{vec(1.0)}" pos="{vec(0.1)}" '
            f'ref="{rng.uniform(-0.5, 0.5):.17g}" damping="{rng.uniform(0, 2):.17g}" '
            f'armature="{rng.uniform(0, 0.1):.17g}" stiffness="{rng.uniform(0, 5):.17g}" '
            f'springref="{rng.uniform(-0.5, 0.5):.17g}"/>'
        )
        tip = f'<site name="tip" pos="{vec(0.2)}"/>' if i == joints - 1 else ""
        welded = f'<body name="w{i}" pos="{vec(0.1)}" quat="{quat()}">{inertial()}{tip}</body>'
        body = (
            f'<body name="b{i}" pos="{vec(0.3)}" quat="{quat()}">{joint}{inertial()}'
            f"{welded}{body}</body>"
        )
    gravity = vec(5.0)
    return (
        f'<mujoco model="random-chain"><option gravity="{gravity}"/>'
        f"<worldbody>{body}</worldbody></mujoco>"
    )


def test_random_chain_matches_mujoco(rng, tmp_path):
    path = tmp_path / "random-chain.xml"
    path.write_text(random_chain_mjcf(rng), encoding="utf-8")
    arm = arms.load(path, tip="tip")
    assert set(np.asarray(arm.hinge)) == {0.0, 1.0}
    assert np.all(arm.stiffness > 0) and np.all(arm.armature > 0)
    q, dq, tau = random_states(arm, rng)
    assert_matches(ours(arm, q, dq, tau), mujoco_reference(path, "tip", q, dq, tau))


@jax.jit
def _batch_last(arm, q, dq, tau):
    """Every function of ``armrl.sim.arms.lanes`` on states (n, B), moved back to (B, ...)."""
    front = functools.partial(jnp.moveaxis, source=-1, destination=0)
    return {
        "M": front(lanes.mass_matrix(arm, q)),
        "bias": front(lanes.bias_torques(arm, q, dq)),
        "qacc": front(lanes.forward_dynamics(arm, q, dq, tau)),
        "tau": front(lanes.inverse_dynamics(arm, q, dq, tau)),
        "passive": front(lanes.passive_torques(arm, q, dq)),
        "tip": front(lanes.tip_position(arm, q)),
        "jac": front(lanes.tip_jacobian(arm, q)),
        "kinetic": lanes.kinetic_energy(arm, q, dq),
        "potential": lanes.potential_energy(arm, q),
    }


@jax.jit
def _batch_first(arm, q, dq, tau):
    return {
        "M": arms.mass_matrix(arm, q),
        "bias": arms.bias_torques(arm, q, dq),
        "qacc": arms.forward_dynamics(arm, q, dq, tau),
        "tau": arms.inverse_dynamics(arm, q, dq, tau),
        "passive": arms.passive_torques(arm, q, dq),
        "tip": arms.tip_position(arm, q),
        "jac": arms.tip_jacobian(arm, q),
        "kinetic": arms.kinetic_energy(arm, q, dq),
        "potential": arms.potential_energy(arm, q),
    }


def test_batch_last_functions_equal_the_public_ones(rng, tmp_path):
    """``armrl.sim.arms.lanes`` (states (n, B), the batch axis last) equals the public functions
    (states (B, n)) field by field, on a random three-joint chain (springs, armature, damping)."""
    path = tmp_path / "random-chain.xml"
    path.write_text(random_chain_mjcf(rng, joints=3), encoding="utf-8")
    arm = arms.load(path, tip="tip")
    q, dq, tau = random_states(arm, rng, 8)
    last = _batch_last(arm, q.T, dq.T, tau.T)
    first = _batch_first(arm, q, dq, tau)
    assert set(last) == set(first)
    for key in first:
        assert last[key].shape == first[key].shape, key
        assert rel_error(last[key], first[key]) <= 1e-14, key


def test_urdf_arm_matches_pinocchio(rng):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) not installed")
    path = ARMS / "planar3.urdf"
    arm = arms.load(path, tip="tip")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    frame = model.getFrameId("tip")
    q, dq, tau = random_states(arm, rng)
    reference = {k: [] for k in ("M", "bias", "qacc", "tip", "jac")}
    for qi, dqi, ti in zip(q, dq, tau, strict=True):
        full = pin.crba(model, data, qi)
        reference["M"].append(np.triu(full) + np.triu(full, 1).T)
        reference["bias"].append(pin.nonLinearEffects(model, data, qi, dqi).copy())
        reference["qacc"].append(pin.aba(model, data, qi, dqi, ti - arm.damping * dqi).copy())
        pin.computeJointJacobians(model, data, qi)
        pin.updateFramePlacements(model, data)
        reference["tip"].append(data.oMf[frame].translation.copy())
        jac = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        reference["jac"].append(jac[:3].copy())
    reference = {k: np.array(v) for k, v in reference.items()}
    assert_matches(ours(arm, q, dq, tau), reference)


def _dh(a, d, alpha, theta, modified: bool) -> np.ndarray:
    """A homogeneous DH transform: standard Rz(θ) Tz(d) Tx(a) Rx(α), modified (Craig)
    Rx(α) Tx(a) Rz(θ) Tz(d)."""

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def tr(x, z):
        out = np.eye(4)
        out[0, 3], out[2, 3] = x, z
        return out

    if modified:
        return rx(alpha) @ tr(a, 0) @ rz(theta) @ tr(0, d)
    return rz(theta) @ tr(0, d) @ tr(a, 0) @ rx(alpha)


PI = np.pi
#: Universal Robots' published UR5e DH table (standard): a, d, alpha.
UR5E_DH = ([0, -0.425, -0.3922, 0, 0, 0], [0.1625, 0, 0, 0.1333, 0.0997, 0.0996],
           [PI / 2, 0, 0, PI / 2, -PI / 2, 0])  # fmt: skip
#: Franka's published Panda DH table (modified), the flange last (theta = 0).
PANDA_DH = ([0, 0, 0, 0.0825, -0.0825, 0, 0.088, 0], [0.333, 0, 0.316, 0, 0.384, 0, 0, 0.107],
            [0, -PI / 2, PI / 2, PI / 2, -PI / 2, PI / 2, PI / 2, 0])  # fmt: skip


@pytest.mark.parametrize(
    ("name", "table", "modified"), [("ur5e.xml", UR5E_DH, False), ("panda.xml", PANDA_DH, True)]
)
def test_tip_follows_the_published_dh_table(name, table, modified, rng):
    arm = arms.load(ARMS / name, tip="flange")
    q, _, _ = random_states(arm, rng)
    reference = []
    for qi in q:
        pose = np.eye(4)
        thetas = np.concatenate([qi, np.zeros(len(table[0]) - arm.dof)])
        for a, d, alpha, theta in zip(*table, thetas, strict=True):
            pose = pose @ _dh(a, d, alpha, theta, modified)
        reference.append(pose[:3, 3])
    assert (
        rel_error(jax.jit(arms.tip_position, static_argnums=())(arm, q), np.array(reference))
        <= RTOL
    )


def test_paper_arm_file_is_the_analytic_model(rng):
    """configs/arms/paper-two-link.xml against eqs. (13)-(15) with ArmParams' defaults (and with
    joint damping set on both), to 1e-12."""
    arm = arms.load(ARMS / "paper-two-link.xml", tip="tip")
    for b1, b2 in ((0.0, 0.0), (2.0, 1.0)):
        params = two_link.ArmParams(b1=b1, b2=b2)
        damped = arm._replace(damping=np.array([b1, b2]))
        q, dq, tau = random_states(damped, rng)
        mine = ours(damped, q, dq, tau)
        q, dq, tau = jnp.asarray(q), jnp.asarray(dq), jnp.asarray(tau)
        reference = {
            "M": two_link.mass_matrix(params, q),
            "bias": two_link.bias_torques(params, q, dq),
            "qacc": two_link.forward_dynamics(params, q, dq, tau),
            "tip": two_link.tip_position(params, q),
            "jac": two_link.jacobian(params, q),
        }
        mine["tip"], mine["jac"] = mine["tip"][:, :2], mine["jac"][:, :2, :]
        assert_matches(mine, reference, rtol=1e-12)


#: RK4's stages: (the fraction of dt at which the stage is evaluated, its weight)
RK4 = np.array([[0.0, 1 / 6], [0.5, 1 / 3], [0.5, 1 / 3], [1.0, 1 / 6]])


@functools.partial(jax.jit, static_argnames="steps")
def _rk4_trajectory(arm: arms.Arm, q0, dq0, dt, steps: int):
    """Zero-torque RK4 from (q0, dq0) (batched): the states after each step, (steps, ...)."""

    def derivative(y):
        q, dq = y
        return dq, arms.forward_dynamics(arm, q, dq, jnp.zeros_like(q))

    def step(y, _):
        def stage(carry, coefficients):  # one RK4 stage: k = f(y + c dt k_prev)
            total, k_prev = carry
            at, weight = coefficients[0], coefficients[1]
            k = derivative(jax.tree.map(lambda x, dx: x + at * dt * dx, y, k_prev))
            return (jax.tree.map(lambda t, dk: t + weight * dk, total, k), k), None

        zeros = jax.tree.map(jnp.zeros_like, y)
        (total, _), _ = jax.lax.scan(stage, (zeros, zeros), jnp.asarray(RK4))
        y = jax.tree.map(lambda x, dx: x + dt * dx, y, total)
        return y, y

    _, trajectory = jax.lax.scan(step, (q0, dq0), None, length=steps)
    return trajectory


@jax.jit
def _energies(arm: arms.Arm, q, dq):
    kinetic = arms.kinetic_energy(arm, q, dq)
    return kinetic + arms.potential_energy(arm, q), kinetic


def _rk4_energy_drift(arm: arms.Arm, q0, dq0, dt: float, steps: int) -> tuple[float, float]:
    """The largest |E(t) - E(0)| along the zero-torque RK4 run and the energy scale (the
    largest kinetic energy seen). E = ½ dqᵀ M dq + gravity's and the springs' potential."""
    q, dq = _rk4_trajectory(arm, jnp.asarray(q0), jnp.asarray(dq0), dt, steps)
    energy, kinetic = _energies(arm, q, dq)
    energy0, _ = _energies(arm, jnp.asarray(q0), jnp.asarray(dq0))
    return float(jnp.abs(energy - energy0).max()), float(kinetic.max())


#: The chains with the most joints, an MJCF and a URDF, in ``make test``; the other three behind
#: ``slow`` (each arm compiles its own 500-step RK4 program, 8-12 s of CPU; the dynamics of
#: every shipped arm are checked against MuJoCo in test_shipped_arm_matches_mujoco).
ENERGY_ARMS = [
    pytest.param(name, marks=())
    if name in ("panda.xml", "planar3.urdf")
    else pytest.param(name, marks=pytest.mark.slow)
    for name in sorted(SHIPPED)
]


@pytest.mark.parametrize("name", ENERGY_ARMS)
def test_energy_is_conserved_without_damping(name, rng):
    """0.5 s at 1 ms, 8 states per arm: the drift is below 1e-7 of the kinetic energy; with the
    file's damping (where it has some) the energy falls by far more."""
    arm = arms.load(ARMS / name, tip=SHIPPED[name])
    free = arm._replace(damping=np.zeros(arm.dof))
    q, dq, _ = random_states(arm, rng, 8)
    drift, scale = _rk4_energy_drift(free, q, dq, 1e-3, 500)
    assert scale > 0.1 and drift <= 1e-7 * scale, (drift, scale)
    if np.any(arm.damping > 0):
        lost, _ = _rk4_energy_drift(arm, q, dq, 1e-3, 500)
        assert lost > 1e3 * max(drift, 1e-12 * scale)


def test_batches_jit_vmap_and_grad():
    arm = arms.load(ARMS / "planar3.xml", tip="tip")
    q = jnp.linspace(-1.0, 1.0, 4 * 5 * 3).reshape(4, 5, 3)
    shapes = jax.eval_shape(
        lambda q: (
            arms.mass_matrix(arm, q),
            arms.forward_dynamics(arm, q, q, q),
            arms.tip_jacobian(arm, q),
            arms.kinetic_energy(arm, q, q),
        ),
        q,
    )
    assert [s.shape for s in shapes] == [(4, 5, 3, 3), (4, 5, 3), (4, 5, 3, 3), (4, 5)]
    # the Jacobian is the derivative of the tip position
    x = q[0, 0]
    jac = jax.jit(jax.jacfwd(arms.tip_position, argnums=1))(arm, x)
    np.testing.assert_allclose(jac, _compute(arm, x, x, x)["jac"], rtol=1e-12, atol=1e-14)
    # a batch of arms: vmap over the Arm
    heavy = arm._replace(mass=arm.mass * 2.0)
    both = jax.tree.map(lambda a, b: np.stack([a, b]), arm, heavy)
    batched = jax.jit(jax.vmap(arms.mass_matrix))(both, jnp.stack([x, x]))
    np.testing.assert_allclose(batched[1], _compute(heavy, x, x, x)["M"], rtol=1e-14)
    assert not np.allclose(batched[0], batched[1])


# ---- bad files: ConfigError, one line naming the file, the field and the value ----

LINK = '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


def _bad(tmp_path: Path, name: str, text: str, tip: str = "tip") -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        arms.load(path, tip=tip)
    message = str(caught.value)
    assert "\n" not in message and name in message, message
    return message


def _mjcf(bodies: str) -> str:
    return f"<mujoco><worldbody>{bodies}</worldbody></mujoco>"


@pytest.mark.parametrize("kind", ["ball", "free"])
def test_bad_joint_type(tmp_path, kind):
    joint = '<freejoint name="j1"/>' if kind == "free" else '<joint name="j1" type="ball"/>'
    message = _bad(
        tmp_path, f"{kind}.xml", _mjcf(f'<body name="b">{joint}{LINK}<site name="tip"/></body>')
    )
    assert "'j1' type" in message and repr(kind) in message


def test_missing_tip(tmp_path):
    text = _mjcf(f'<body name="b"><joint name="j1"/>{LINK}<site name="tip"/></body>')
    message = _bad(tmp_path, "arm.xml", text, tip="tool0")
    assert "tip" in message and "'tool0'" in message


def test_zero_mass_link(tmp_path):
    text = _mjcf(
        '<body name="empty"><joint name="j1"/>'
        f'<body name="b2" pos="0.3 0 0"><joint name="j2"/>{LINK}<site name="tip"/></body></body>'
    )
    message = _bad(tmp_path, "massless.xml", text)
    assert "mass" in message and "'empty'" in message


def test_zero_mass_urdf_link(tmp_path):
    text = (
        '<robot name="r"><link name="base"/><link name="l1"><inertial><mass value="0"/>'
        '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    message = _bad(tmp_path, "massless.urdf", text, tip="l1")
    assert "mass" in message


def test_branch_off_the_tip(tmp_path):
    text = _mjcf(
        f'<body name="b1"><joint name="j1"/>{LINK}'
        f'<body name="arm"><joint name="j2"/>{LINK}<site name="tip"/></body>'
        f'<body name="finger"><joint name="j3"/>{LINK}</body></body>'
    )
    message = _bad(tmp_path, "branch.xml", text)
    assert "'j3'" in message and "'finger'" in message


@pytest.mark.parametrize("tip", ["link1", "link2", "side"])
def test_a_tip_the_serial_chain_does_not_end_at_is_the_tips_fault(tmp_path, tip):
    """A body in the middle of the chain, or off it, as the tip of a serial arm: the tip is
    named (the file is fine: its last link's tip loads)."""
    text = _mjcf(
        f'<body name="link1"><joint name="q1"/>{LINK}<body name="side" pos="0 0.1 0">{LINK}</body>'
        f'<body name="link2" pos="0.3 0 0"><joint name="q2"/>{LINK}'
        f'<body name="link3" pos="0.3 0 0"><joint name="q3"/>{LINK}<site name="tip"/>'
        "</body></body></body>"
    )
    (tmp_path / "serial.xml").write_text(text, encoding="utf-8")
    assert arms.load(tmp_path / "serial.xml", tip="tip").dof == 3
    with pytest.raises(ConfigError) as caught:
        arms.load(tmp_path / "serial.xml", tip=tip)
    assert str(caught.value.field).endswith(": tip") and caught.value.value == tip
    assert "'link3'" in caught.value.allowed and "\n" not in str(caught.value)


def test_two_joints_on_a_body(tmp_path):
    text = _mjcf(
        f'<body name="b"><joint name="j1"/><joint name="j2" axis="1 0 0"/>{LINK}'
        '<site name="tip"/></body>'
    )
    message = _bad(tmp_path, "two.xml", text)
    assert "joints" in message and "2" in message


@pytest.mark.parametrize(
    ("name", "text"),
    [("truncated.xml", "<mujoco><worldbody><body name="), ("empty.urdf", ""),
     ("nonsense.xml", "<robot><nope/></robot>")],
)  # fmt: skip
def test_unreadable_file(tmp_path, name, text):
    _bad(tmp_path, name, text)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        arms.load(tmp_path / "nowhere.xml", tip="tip")


def test_a_folder_is_named_a_folder(tmp_path):
    (tmp_path / "arm.xml").mkdir()
    with pytest.raises(ConfigError, match="is a folder"):
        arms.load(tmp_path / "arm.xml", tip="tip")


def test_mass_solve_is_the_inverse_of_the_mass_matrix(rng):
    """``arms.mass_solve``'s columns against NumPy's solve with ``mass_matrix`` (float64)."""
    arm = arms.load(ARMS / "panda.xml", tip="flange")
    q, _, _ = random_states(arm, rng, 4)
    b = rng.normal(size=(4, arm.dof, 3))
    x = np.asarray(arms.mass_solve(arm, jnp.asarray(q), jnp.asarray(b)))
    expected = np.linalg.solve(np.asarray(arms.mass_matrix(arm, jnp.asarray(q))), b)
    assert rel_error(x, expected) <= RTOL
