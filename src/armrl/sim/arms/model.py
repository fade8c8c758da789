"""A serial arm read from an MJCF or URDF file by MuJoCo's compiler, as a pytree of arrays.

``load(path, tip=NAME)`` compiles the file with MuJoCo (``mujoco.MjSpec.from_file``: the same
compiler as ``mujoco.MjModel.from_xml_path``, which reads MJCF and URDF; static bodies are kept,
``fusestatic="false"``, so that a URDF link or frame named as the tip survives), then reads the
chain from the compiled model at its reference pose ``qpos0``:

    * joints: the hinge and slide joints on the path from the world to the tip, one per body;
    * each joint's body pose in its parent joint's body frame (welded bodies in between folded
      in), the joint's axis and anchor in its own body frame, and its reference position;
    * each link's mass, centre of mass and inertia about the centre of mass in its body frame:
      the jointed body and every body welded to it (no joint of its own) summed;
    * joint damping, armature, stiffness and spring reference, joint ranges, and torque limits
      from the joint's ``actuatorfrcrange`` (a URDF ``effort``), the actuators' ``forcerange``
      and, for motors, ``gear * ctrlrange``: the tightest of these, infinite where none is set;
    * the tip (a site, or a body: a URDF link) as an offset in the last joint's body frame, and
      the gravity vector.

What the chain does not carry, because MuJoCo treats it as a constraint or an actuator:
joint limits as forces, friction loss, contacts, and actuator dynamics (position servos and the
like). ``Arm.joint_range`` and ``Arm.torque_range`` carry the limits for the caller to apply.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from jax import Array

from armrl.errors import ConfigError

HINGE, SLIDE = 1.0, 0.0  #: values of ``Arm.hinge``


class Arm(NamedTuple):
    """A serial chain of ``n`` hinge and slide joints and its tip. SI units; frames as in MuJoCo.

    Joint ``i`` sits on body ``i``; body ``i``'s frame at ``q_i = qpos0_i`` is ``(body_rot_i,
    body_pos_i)`` in body ``parent_i``'s frame (the world's for the first). A batch of arms is an
    ``Arm`` whose fields have a leading batch axis (use ``jax.vmap``).
    """

    parent: Array  #: [-] (n,) index of the parent joint, -1 for the world (a chain: i - 1)
    hinge: Array  #: [-] (n,) 1.0 for a hinge (rotation), 0.0 for a slide (translation)
    axis: Array  #: [-] (n, 3) unit joint axis in its body frame
    anchor: Array  #: [m] (n, 3) point on a hinge's axis, in its body frame
    body_pos: Array  #: [m] (n, 3) body origin in the parent body frame at q = qpos0
    body_rot: Array  #: [-] (n, 3, 3) body orientation in the parent body frame at q = qpos0
    qpos0: Array  #: [rad or m] (n,) reference position: the body is at body_pos/body_rot
    mass: Array  #: [kg] (n,) link mass
    com: Array  #: [m] (n, 3) link centre of mass in its body frame
    inertia: Array  #: [kg·m²] (n, 3, 3) link inertia about its centre of mass, body axes
    damping: Array  #: [N·m·s/rad or N·s/m] (n,) viscous joint damping
    armature: Array  #: [kg·m² or kg] (n,) rotor inertia added to the mass matrix diagonal
    stiffness: Array  #: [N·m/rad or N/m] (n,) joint spring stiffness
    spring_ref: Array  #: [rad or m] (n,) joint spring rest position
    joint_range: Array  #: [rad or m] (n, 2) lower, upper joint limit (+-inf: none)
    torque_range: Array  #: [N·m or N] (n, 2) lower, upper joint torque limit (+-inf: none)
    tip_offset: Array  #: [m] (3,) the tip in the last body's frame
    gravity: Array  #: [m/s²] (3,) gravitational acceleration in the world frame

    @property
    def dof(self) -> int:
        """Number of joints ``n``."""
        return int(np.shape(self.hinge)[-1])


#: The arm files shipped with armrl (``configs/arms`` in the repository): a bare file name
#: that is not a file in the working folder names one of these (``find``).
SHIPPED = Path(__file__).resolve().parents[2] / "arms"


def find(path: str | Path) -> Path:
    """``path`` as given where it is a file, else the shipped arm of that name (a bare name
    such as ``"ur5e.xml"``: ``SHIPPED``), else ``path`` as given (``load`` then says no such
    file)."""
    path = Path(path)
    if not path.is_file() and path.name == str(path) and (SHIPPED / path).is_file():
        return SHIPPED / path
    return path


def compile_file(path: str | Path, edit: Callable[[Any], None] | None = None) -> Any:
    """The ``mujoco.MjModel`` of an MJCF or URDF file (``find``), compiled as ``load`` compiles
    it; ``edit(spec)``, where given, adds to the ``mujoco.MjSpec`` before it is compiled.

    Raises ``ConfigError`` naming the file when it is missing or MuJoCo cannot compile it.
    """
    import mujoco

    path = find(path)
    if path.is_dir():
        raise ConfigError(str(path), str(path), "is a folder; name an MJCF .xml or a URDF .urdf")
    if not path.is_file():
        raise ConfigError(str(path), str(path), "no such file (an MJCF .xml or a URDF .urdf)")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        spec.compiler.fusestatic = False
        if edit is not None:
            edit(spec)
        return spec.compile()
    except ValueError as error:
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        message = lines[0].removeprefix("Error:").strip() if lines else "unreadable"
        where = f" ({'; '.join(lines[1:])})" if lines[1:] else ""
        raise ConfigError(
            str(path), str(path), f"MuJoCo cannot compile it: {message}{where}"
        ) from None


def _name(model: Any, kind: Any, index: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, kind, index) or f"#{index}"


def _torque_range(model: Any, joint: int) -> tuple[float, float]:
    """The tightest torque limits on ``joint`` (see the module docstring); +-inf without one."""
    import mujoco

    low, high = -math.inf, math.inf
    if model.jnt_actfrclimited[joint]:
        low, high = (float(v) for v in model.jnt_actfrcrange[joint])
    for a in range(model.nu):
        on_joint = model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        if not (on_joint and model.actuator_trnid[a, 0] == joint):
            continue
        gear = float(model.actuator_gear[a, 0])
        bounds = []
        if model.actuator_forcelimited[a]:
            bounds.append(model.actuator_forcerange[a])
        motor = (
            model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        )
        if motor and model.actuator_ctrllimited[a]:
            bounds.append(model.actuator_gainprm[a, 0] * model.actuator_ctrlrange[a])
        for lo, hi in bounds:
            lo, hi = sorted((gear * float(lo), gear * float(hi)))
            low, high = max(low, lo), min(high, hi)
    return low, high


def _link_inertia(
    bodies: list[int], rot: np.ndarray, pos: np.ndarray, data: Any, model: Any
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it, in the frame (rot, pos), of ``bodies``:
    m = sum m_b, c = sum m_b c_b / m, I = sum R_b diag(I_b) R_bᵀ + m_b (|d_b|² 1 - d_b d_bᵀ),
    d_b = c_b - c."""
    masses = np.array([model.body_mass[b] for b in bodies])
    coms = np.array([rot.T @ (data.xipos[b] - pos) for b in bodies])
    total = float(masses.sum())
    com = (masses[:, None] * coms).sum(0) / total if total > 0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for b, m, c in zip(bodies, masses, coms, strict=True):
        principal = rot.T @ data.ximat[b].reshape(3, 3)
        d = c - com
        inertia += principal @ np.diag(model.body_inertia[b]) @ principal.T
        inertia += m * (d @ d * np.eye(3) - np.outer(d, d))
    return total, com, inertia


def load(path: str | Path, tip: str) -> Arm:
    """The serial arm of an MJCF or URDF file whose tip is the site or body ``tip``.

    Raises ``ConfigError`` (one line naming the file, the field and the value) for a file MuJoCo
    cannot compile, a missing tip, a tip that a serial chain does not end at (named as the
    tip's), a joint that is not a hinge or slide, a body with more than one joint, a joint on a
    branch off the path from the world to the tip, or a link without mass.
    """
    import mujoco

    path = find(path)
    model = compile_file(path)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # data.qpos is qpos0
    where = str(path)

    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tip)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tip)
    if site >= 0:
        tip_body, tip_point = int(model.site_bodyid[site]), data.site_xpos[site]
    elif body > 0:
        tip_body, tip_point = body, data.xpos[body]
    else:
        raise ConfigError(f"{where}: tip", tip, "no site or body (URDF link) of that name")

    path_bodies = []  # world -> tip
    b = tip_body
    while b > 0:
        path_bodies.append(b)
        b = int(model.body_parentid[b])
    path_bodies.reverse()
    on_path = set(path_bodies)

    def up_from(b: int) -> set[int]:  # b and the bodies between it and the world
        return {b} | (up_from(int(model.body_parentid[b])) if b > 0 else set())

    jointed = {int(b) for b in model.jnt_bodyid}
    last = max(jointed, key=lambda b: len(up_from(b)), default=0)  # the deepest jointed body
    serial = jointed <= up_from(last)  # every joint between the world and one body

    for j in range(model.njnt):
        jname = _name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        kind = int(model.jnt_type[j])
        if kind not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            kinds = {mujoco.mjtJoint.mjJNT_BALL: "ball", mujoco.mjtJoint.mjJNT_FREE: "free"}
            raise ConfigError(
                f"{where}: joint {jname!r} type", kinds.get(kind, kind), "allowed: hinge, slide"
            )
        jbody = int(model.jnt_bodyid[j])
        if jbody not in on_path and serial:  # the file is a chain; the tip is not at its end
            last_name = _name(model, mujoco.mjtObj.mjOBJ_BODY, last)
            raise ConfigError(
                f"{where}: tip",
                tip,
                f"is not at the end of the chain (joint {jname!r} is not between it and the "
                f"world): name a site or body on its last link {last_name!r}",
            )
        if jbody not in on_path:
            raise ConfigError(
                f"{where}: joint {jname!r}",
                _name(model, mujoco.mjtObj.mjOBJ_BODY, jbody),
                f"its body is not on the chain from the world to the tip {tip!r} "
                "(serial chains only: remove the branch or name a tip on it)",
            )
        if model.body_jntnum[jbody] > 1:
            raise ConfigError(
                f"{where}: body {_name(model, mujoco.mjtObj.mjOBJ_BODY, jbody)!r} joints",
                int(model.body_jntnum[jbody]),
                "allowed: one joint per body",
            )
    joints = sorted(range(model.njnt), key=lambda j: path_bodies.index(int(model.jnt_bodyid[j])))
    if not joints:
        raise ConfigError(f"{where}: joints", 0, f"the chain to the tip {tip!r} has no joint")
    chain = [int(model.jnt_bodyid[j]) for j in joints]

    def link_of(b: int) -> int:  # the nearest jointed body at or above b; 0: the world
        while b > 0 and model.body_jntnum[b] == 0:
            b = int(model.body_parentid[b])
        return b

    members = {c: [b for b in range(1, model.nbody) if link_of(b) == c] for c in chain}
    if link_of(tip_body) != chain[-1]:  # not reached: a joint past the tip fails above
        raise ConfigError(f"{where}: tip", tip, "is not on the last link of the chain")

    rot = [data.xmat[c].reshape(3, 3).copy() for c in chain]
    pos = [data.xpos[c].copy() for c in chain]
    fields: dict[str, list] = {name: [] for name in Arm._fields if name not in ("tip_offset",)}
    for i, (j, c) in enumerate(zip(joints, chain, strict=True)):
        parent_rot = rot[i - 1] if i else np.eye(3)
        parent_pos = pos[i - 1] if i else np.zeros(3)
        mass, com, inertia = _link_inertia(members[c], rot[i], pos[i], data, model)
        if not mass > 0:
            raise ConfigError(
                f"{where}: body {_name(model, mujoco.mjtObj.mjOBJ_BODY, c)!r} mass",
                mass,
                "must be > 0 (a moving link of the chain)",
            )
        if any(model.body_gravcomp[b] != 0 for b in members[c]):
            raise ConfigError(
                f"{where}: body {_name(model, mujoco.mjtObj.mjOBJ_BODY, c)!r} gravcomp",
                float(max(model.body_gravcomp[b] for b in members[c])),
                "must be 0 (gravity compensation is the controller's)",
            )
        dof = int(model.jnt_dofadr[j])
        limited = bool(model.jnt_limited[j])
        fields["parent"].append(i - 1)
        fields["hinge"].append(HINGE if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE else SLIDE)
        fields["axis"].append(model.jnt_axis[j].copy())
        fields["anchor"].append(model.jnt_pos[j].copy())
        fields["body_pos"].append(parent_rot.T @ (pos[i] - parent_pos))
        fields["body_rot"].append(parent_rot.T @ rot[i])
        fields["qpos0"].append(float(model.qpos0[model.jnt_qposadr[j]]))
        fields["mass"].append(mass)
        fields["com"].append(com)
        fields["inertia"].append(inertia)
        fields["damping"].append(float(model.dof_damping[dof]))
        fields["armature"].append(float(model.dof_armature[dof]))
        fields["stiffness"].append(float(model.jnt_stiffness[j]))
        fields["spring_ref"].append(float(model.qpos_spring[model.jnt_qposadr[j]]))
        fields["joint_range"].append(model.jnt_range[j] if limited else [-math.inf, math.inf])
        fields["torque_range"].append(_torque_range(model, j))
    disabled = int(model.opt.disableflags)
    gravity = np.zeros(3) if disabled & mujoco.mjtDisableBit.mjDSBL_GRAVITY else model.opt.gravity
    arrays = {name: np.asarray(values, dtype=float) for name, values in fields.items()}
    arrays["parent"] = np.asarray(fields["parent"], dtype=np.int32)
    arrays["gravity"] = np.asarray(gravity, dtype=float).copy()
    arrays["tip_offset"] = rot[-1].T @ (np.asarray(tip_point) - pos[-1])
    return Arm(**arrays)
