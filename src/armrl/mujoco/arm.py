"""An arm read from a file, pressing on a 3D surface, stepped by MuJoCo (``mj_step``), under the
task-space controller (``armrl.control.task_space``): the check of ``armrl.sim.arm_plant``.

The file is compiled exactly as ``armrl.sim.arms.load`` compiles it (``arms.compile_file``),
with the plant's period and integrator, MuJoCo's constraints off (joint limits, contacts: the
arm's dynamics only, as in ``armrl.sim.arms``) and the motors idle: the controller's torque,
clipped to the arm's torque limits, is a joint force (``qfrc_applied``). The surface is armrl's
law (``armrl.sim.surfaces3d.contact_force``, the same function) evaluated by MuJoCo at every
stage of its integrator from MuJoCo's tip position ``site_xpos`` and velocity ``J qvel``
(``mj_jacSite``), and added to the joint forces as J^T f in MuJoCo's passive-force callback
(``mujoco.set_mjcb_passive``, set only while a trial runs). What differs from armrl's
simulator is then MuJoCo's own dynamics and integrator.

A table with mass (``[task.contact] surface_mass > 0`` on a ``Plane``) is built as the paper's
arm's surface in MuJoCo (``armrl.mujoco.model``): a body of the surface's mass on a slide joint
along the push direction n, its spring k and damper c the joint's stiffness and damping
(springref 0, gravity compensated), whose box face a sphere of ``TIP_RADIUS`` at the tip touches
through a frictionless MuJoCo contact (condim 1, ``SurfaceModel``'s solref and solimp). The
constraint solver is on for that contact alone: the file's geoms collide with nothing, its
joint limits, equalities and friction loss stay off. The force sensor reads the contact's normal
force (``mj_contactForce``); the surface's friction along the face is armrl's law at the force
read at the start of the step, added in the passive-force callback. The surface rests where the
tip presses it (s = d less ``ENGAGE``, as the planar arm's), and parts from the tip and rings on
its spring as armrl's (``armrl.sim.arm_plant``). A cylinder or sphere with mass is refused:
armrl moves its face along n at the tip, which no rigid body in MuJoCo does.

``MujocoArmPlant.interface()`` puts the arm behind ``armrl.sim.plants.PlantInterface``, so the
force task's own block reset and step (``armrl.tasks.force_blocks``) run on it, as
``armrl/MujocoForceTracking-v0`` does on an arm from a file. A state MuJoCo finds unstable (its
bad qpos, qvel or qacc warnings, after which it resets the data to qpos0 and goes on) reads NaN
from then on.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from armrl.control import task_space as ts
from armrl.control.task_space_loop import ArmTrace
from armrl.errors import ConfigError
from armrl.mujoco.model import POINT_INERTIA, TIP_RADIUS, SurfaceModel
from armrl.mujoco.plant import ENGAGE
from armrl.sim import arm_plant, arms, plants
from armrl.sim import surfaces3d as s3
from armrl.sim.arm_plant import ArmPlant
from armrl.sim.surfaces import ContactReading

#: the controller, compiled once per arm and surface type (its numbers are arguments)
_act = jax.jit(ts.act)

INTEGRATORS = {"rk4": "mjINT_RK4", "semi_implicit_euler": "mjINT_EULER"}


class MujocoArmPlant:
    """The file's arm in MuJoCo with ``plant``'s surface, contact model, period and
    integrator (``plant.arm`` must be ``arms.load(path, tip)``)."""

    def __init__(
        self,
        path: str | Path,
        tip: str,
        plant: ArmPlant,
        surface_model: SurfaceModel = SurfaceModel(),  # noqa: B008
    ) -> None:
        import mujoco

        if plant.substeps != 1:
            raise ValueError("plant.substeps: MuJoCo runs one step per period")
        #: a surface with mass: a body on a slide joint (module docstring), else armrl's law
        self.massive = plant.contact is not None and plant.contact.massive
        if self.massive and not isinstance(plant.surface, s3.Plane):
            raise ConfigError(
                "task.contact.surface_mass",
                float(plant.contact.mass),
                "MuJoCo's arm from a file builds a surface with mass for a plane (surface = "
                "line) only; a cylinder or sphere presses without mass (0) here",
            )
        self._mujoco = mujoco
        self.plant = plant
        edit = None
        if self.massive:
            edit = _table_with_mass(arms.compile_file(path), tip, plant, surface_model)
        self.model = arms.compile_file(path, edit)
        self.model.opt.timestep = float(plant.dt)
        self.model.opt.integrator = getattr(mujoco.mjtIntegrator, INTEGRATORS[plant.integrator])
        flags = mujoco.mjtDisableBit
        if self.massive:  # the tip-table contact alone
            off = (flags.mjDSBL_LIMIT, flags.mjDSBL_EQUALITY, flags.mjDSBL_FRICTIONLOSS)
            self.model.opt.disableflags |= sum(int(f) for f in off)
            ours = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in _GEOMS]
            keep = {g: (self.model.geom_contype[g], self.model.geom_conaffinity[g]) for g in ours}
            self.model.geom_contype[:] = 0
            self.model.geom_conaffinity[:] = 0
            for g, (contype, conaffinity) in keep.items():
                self.model.geom_contype[g], self.model.geom_conaffinity[g] = contype, conaffinity
            self._geoms = set(ours)
        else:
            self.model.opt.disableflags |= int(flags.mjDSBL_CONSTRAINT)
        self.data = mujoco.MjData(self.model)
        site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, tip)
        self._site = site
        self._body = (
            -1 if site >= 0 else mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, tip)
        )
        self._jac = np.zeros((3, self.model.nv))
        joints = [j for j in range(self.model.njnt) if self.model.joint(j).name != _JOINT]
        self._dofs = np.array([self.model.jnt_dofadr[j] for j in joints])
        self._qpos = np.array([self.model.jnt_qposadr[j] for j in joints])
        if self.massive:
            surface_joint = self.model.joint(_JOINT).id
            self._surface_qpos = int(self.model.jnt_qposadr[surface_joint])
            self._law = jax.jit(
                lambda p, v, f: s3.contact_force(plant.surface, p, v, plant.contact, f)
            )
            self._friction = bool(plant.contact.friction > 0 or plant.contact.viscous_friction > 0)
        else:
            law = jax.jit(lambda p, v: s3.contact_force(plant.surface, p, v, plant.contact))
            self._law = lambda p, v, f=None: law(p, v)
        self._path = jax.jit(lambda p: s3.path_frame(plant.surface, p)[0])
        limits = np.asarray(plant.arm.torque_range, float)
        self._low, self._high = limits[:, 0], limits[:, 1]
        self._failure = jax.jit(lambda q, dq: arm_plant.failure(plant, plants.PlantState(q, dq, 0)))
        # A view of mjData's warning counters and the ones of a diverged state: MuJoCo then
        # resets the data to qpos0 and goes on, which no real arm does.
        self._warnings = self.data.warning.number
        self._unstable = tuple(
            int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                             mujoco.mjtWarning.mjWARN_BADQACC)
        )  # fmt: skip
        self.diverged = False  #: MuJoCo met a non-finite or unbounded state: NaN from then on
        self.force = 0.0  #: [N] the normal force at the last evaluation

    def _tip(self) -> tuple[np.ndarray, np.ndarray]:
        m, d = self.model, self.data
        if self._site >= 0:
            self._mujoco.mj_jacSite(m, d, self._jac, None, self._site)
            return d.site_xpos[self._site].copy(), self._jac[:, self._dofs]
        self._mujoco.mj_jacBody(m, d, self._jac, None, self._body)
        return d.xpos[self._body].copy(), self._jac[:, self._dofs]

    def _passive(self, _model, d) -> None:  # MuJoCo calls it with (model, data)
        p, jac = self._tip()
        if self.massive:  # friction along the face at the force read before the step
            c = self._law(p, jac @ d.qvel[self._dofs], self.force)
            f_s = np.asarray(c.tip_force, float) + self.force * np.asarray(c.normal, float)
            d.qfrc_passive[self._dofs] += jac.T @ f_s
            return
        c = self._law(p, jac @ d.qvel[self._dofs])
        self.force = float(c.force)
        d.qfrc_passive[self._dofs] += jac.T @ np.asarray(c.tip_force, float)

    def _contact_force(self) -> float:
        """The normal force [N] of the tip-table contacts (``mj_contactForce``)."""
        m, d, total, f = self.model, self.data, 0.0, np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            if {int(con.geom1), int(con.geom2)} == self._geoms:
                self._mujoco.mj_contactForce(m, d, i, f)
                total += float(f[0])
        return total

    def _run(self, function) -> None:
        """``function(model, data)`` with the passive-force callback where it adds a force."""
        if self.massive and not self._friction:
            function(self.model, self.data)
            return
        self._mujoco.set_mjcb_passive(self._passive)
        try:
            function(self.model, self.data)
        finally:
            self._mujoco.set_mjcb_passive(None)

    def _forward(self) -> None:
        """``mj_forward`` with the surface's callback; a table with mass: F read after it."""
        self._run(self._mujoco.mj_forward)
        if self.massive:
            self.force = self._contact_force()

    def reset(self, q0: np.ndarray, dq0: np.ndarray | None = None) -> None:
        """At joint angles ``q0`` [rad] and rates ``dq0`` (default 0), the sensors read."""
        self._mujoco.mj_resetData(self.model, self.data)
        self.diverged = False
        self.data.qpos[self._qpos] = np.asarray(q0, float)
        if dq0 is not None:
            self.data.qvel[self._dofs] = np.asarray(dq0, float)
        if self.massive:  # pressed by the penetration less ENGAGE: in contact from the start
            self._mujoco.mj_kinematics(self.model, self.data)
            depth = float(s3.contact_frame(self.plant.surface, self._tip()[0])[0])
            self.data.qpos[self._surface_qpos] = max(depth - ENGAGE, 0.0)
            self.force = 0.0
        self._forward()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles [rad] and rates [rad/s] (NaN once diverged)."""
        q, dq = self.data.qpos[self._qpos].copy(), self.data.qvel[self._dofs].copy()
        if self.diverged:
            q[:], dq[:] = np.nan, np.nan
        return q, dq

    def step(self, tau: np.ndarray) -> np.ndarray:
        """One ``mj_step`` with the motor torque ``tau`` [N·m] clipped (returned) and held; the
        sensors (``force``, ``reading``) then read the new state."""
        tau = np.clip(np.asarray(tau, float), self._low, self._high)
        if self.diverged:
            return tau
        self.data.qfrc_applied[self._dofs] = tau
        self._run(self._mujoco.mj_step)
        if any(self._warnings[w] for w in self._unstable):
            self.diverged = True
            return tau
        self._forward()  # the sensors at the new state
        return tau

    def contact(self) -> tuple[s3.Contact3D, np.ndarray, np.ndarray]:
        """The contact (NumPy), the tip [m] and its velocity [m/s] at the current state (NaN
        throughout once diverged, as armrl's plant reads a non-finite state)."""
        p, jac = self._tip()
        v = jac @ self.data.qvel[self._dofs]
        c = s3.Contact3D(*(np.asarray(x) for x in self._law(p, v, self.force)))
        if self.diverged:
            c = jax.tree.map(lambda x: np.full(np.shape(x), np.nan), c)
            p, v = np.full(3, np.nan), np.full(3, np.nan)
        return c, p, v

    def reading(self) -> tuple[s3.Contact3D, float, np.ndarray]:
        """The contact, the distance from the path [m] and the tip [m] at the current state."""
        c, p, _ = self.contact()
        return c, float(self._path(p)), p

    def interface(self) -> plants.PlantInterface:
        """This arm behind armrl's plant interface (``armrl.sim.plants.PlantInterface``, as
        ``arm_plant.INTERFACE`` puts armrl's simulator), so that a force task's own reset and
        step (``armrl.tasks.force_blocks``: the task-space controller, the tip-force action,
        eq. 17, the end rules) run on MuJoCo: states are ``PlantState`` views (NumPy) of
        MuJoCo's data, each stepped once and in order; the plant argument is ``self.plant``.
        A state's observation is read once (the task reads it for the cost and again for the
        features): its contact ``contact()``'s as a ``ContactReading`` with 3D n and t, its
        failure code armrl's rule (``arm_plant.failure``: a non-finite state, else a joint
        past its range); the Jacobian is MuJoCo's (``mj_jacSite``), 3 x n."""
        read: dict[int, plants.Observation] = {}

        def current(k: int) -> plants.PlantState:
            return plants.PlantState(*self.state(), np.int32(k))

        def initial_state(plant, q0, key=None) -> plants.PlantState:
            del plant, key  # an arm from a file has no sensor or actuator noise model
            self.reset(np.asarray(q0, float))
            read.clear()
            return current(0)

        def step(plant, state: plants.PlantState, tau) -> plants.PlantState:
            self.step(tau)
            read.clear()
            return current(int(state.k) + 1)

        def observe(plant, state: plants.PlantState) -> plants.Observation:
            k = int(state.k)
            if k not in read:
                c, p, v = self.contact()
                reading = ContactReading(
                    c.force, c.penetration, c.tangential_velocity, c.normal_velocity, c.normal,
                    c.tangent,
                )  # fmt: skip
                failure = np.asarray(self._failure(state.q, state.dq))
                read[k] = plants.Observation(state.q, state.dq, p, v, reading, failure)
            return read[k]

        def jacobian(plant, state: plants.PlantState) -> np.ndarray:
            return self._tip()[1]

        return plants.PlantInterface(initial_state, step, observe, jacobian, np)

    def trial(
        self, params: ts.TaskSpaceParams, q0: np.ndarray, steps: int, posture=None
    ) -> ArmTrace:
        """``control.task_space_loop.trial`` in MuJoCo: the same controller (jitted ``act``) from
        the state read before each step, its torque held over one ``mj_step``."""
        arm, surface = self.plant.arm, self.plant.surface
        posture = np.asarray(q0 if posture is None else posture, float)
        ctrl = ts.init(params)
        rows = {name: [] for name in ArmTrace._fields}
        self.reset(q0)
        for _ in range(steps):
            q, dq = self.state()
            tau, ctrl = _act(params, ctrl, arm, surface, q, dq, self.force, posture)
            rows["torque"].append(self.step(tau))
            c, e_path, p = self.reading()
            rows["q"].append(self.state()[0])
            rows["tip"].append(p)
            rows["force"].append(float(c.force))
            rows["tangential_velocity"].append(float(c.tangential_velocity))
            rows["path_error"].append(e_path)
        return ArmTrace(**{k: np.asarray(v) for k, v in rows.items()})


_JOINT = "armrl_surface"  #: the table's slide joint (a table with mass)
_GEOMS = ("armrl_surface", "armrl_tip")  #: the table's box and the tip's sphere
TABLE_HALF = (0.5, 2.0, 2.0)  #: [m] half sizes of the table's box: along n, t and n x t


def _table_with_mass(compiled, tip: str, plant: ArmPlant, model: SurfaceModel):
    """The ``arms.compile_file`` edit that adds the table with mass of the module docstring
    (``compiled``: the file as compiled, for the tip's place on its body)."""
    import mujoco

    surface, contact = plant.surface, plant.contact
    site = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_SITE, tip)
    at = compiled.site_pos[site].copy() if site >= 0 else np.zeros(3)
    n = np.asarray(surface.normal, float)
    t = np.asarray(surface.tangent, float)
    axes = np.stack([n, t, np.cross(n, t)], axis=1)  # the box's axes in the world: columns
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    # The face toward the tip lies TIP_RADIUS past the plane: the sphere touches it when the
    # tip reaches the undeformed face.
    centre = np.asarray(surface.point, float) + (TABLE_HALF[0] + TIP_RADIUS) * n
    solref = [model.timeconst, 1.0]
    solimp = [model.impedance, model.impedance, 0.001, 0.5, 2.0]

    def edit(spec) -> None:
        parent = spec.site(tip).parent if site >= 0 else spec.body(tip)
        parent.add_geom(
            name=_GEOMS[1], type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TIP_RADIUS, 0, 0], pos=at,
            mass=0.0, contype=1, conaffinity=0, condim=1, solref=solref, solimp=solimp,
        )  # fmt: skip
        body = spec.worldbody.add_body(
            name=_JOINT, pos=centre, quat=quat, mass=float(contact.mass),
            inertia=[POINT_INERTIA] * 3, explicitinertial=True, gravcomp=1.0,
        )  # fmt: skip
        body.add_joint(
            name=_JOINT, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0],
            stiffness=float(surface.stiffness), damping=float(contact.damping), springref=0.0,
        )  # fmt: skip
        body.add_geom(
            name=_GEOMS[0], type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF), mass=0.0,
            contype=0, conaffinity=1, condim=1, solref=solref, solimp=solimp,
        )  # fmt: skip

    return edit


def policy_trial(mj: MujocoArmPlant, setup, actor) -> np.ndarray:
    """``armrl.train.blocks.deterministic_trial`` in MuJoCo: one 10 s trial of a TD
    compensator trained on this arm (``setup``: its ``armrl.train.blocks.ForceSetup``, the
    task-space controller its base) with the mean action, from rest at the task's q0.

    Each control block the actor reads the inputs (``armrl.tasks.force_features``, in the
    contact frame) and returns a tip force a (along n, t) held over the block; each 1 ms step
    the torque ``ts.act(...) + J^T (a_n n + a_t t)`` from the state and force read before it
    is held over one ``mj_step``. The task's rules are armrl's (eq. 17's r, contact loss,
    non-finite state, the joint ranges); the row is ``blocks.trial_row``'s: survival [s],
    mean |F - Fd| [N], mean |V - Vd| [cm/s], contact fraction, end code."""
    from armrl.learn import td
    from armrl.sim.plants import Failure
    from armrl.tasks import force_features as ff
    from armrl.tasks import force_tracking as ft

    bt = setup.task
    task, params = bt.task, bt.base
    options = ff.options_of(bt)
    mean = jax.jit(lambda x: td.policy_mean(setup.learner, actor, x))
    dt = float(task.plant.dt)
    fd, vd = float(task.desired_force), float(task.desired_speed)
    arm, surface = mj.plant.arm, mj.plant.surface
    ranges = np.asarray(arm.joint_range, float)
    q0 = np.asarray(task.q0, float)
    mj.reset(q0)
    ctrl = ts.init(params)
    c = mj.reading()[0]
    integral, out, block_start, k = 0.0, 0.0, float(c.force), 0
    sums, reason = np.zeros(4), int(ft.TrialEnd.NONE)
    for _ in range(setup.trial_blocks):
        q, dq = mj.state()
        seconds = 1.0 if k == 0 else setup.period_steps * dt  # as ``fb.reset`` and ``fb.step``
        m = ff.Measurements(
            desired_force=fd,
            desired_speed=vd,
            force=float(c.force),
            tangential_velocity=float(c.tangential_velocity),
            q=q,
            q0=q0,
            dq=dq,
            force_error_integral=integral,
            force_rate=(float(c.force) - block_start) / seconds,
            time=k * dt,
            normal_velocity=float(c.normal_velocity),
        )
        a = np.asarray(mean(ff.features(np, m, options)), float)
        block_start = float(c.force)
        for _ in range(setup.period_steps):
            q, dq = mj.state()
            _, jac = mj._tip()
            tip = a[0] * np.asarray(c.normal, float) + a[1] * np.asarray(c.tangent, float)
            tau, ctrl = _act(params, ctrl, arm, surface, q, dq, c.force, q0)
            mj.step(np.asarray(tau, float) + jac.T @ tip)
            k += 1
            c = mj.reading()[0]
            force, speed = float(c.force), 100.0 * float(c.tangential_velocity)
            cost = float(ft.reinforcement(task, force, speed, np))
            out = float(ft.out_of_contact(task, force, out, np))
            q, dq = mj.state()
            failure = Failure.NONE
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
                failure = Failure.NON_FINITE
            elif np.any((q < ranges[:, 0]) | (q > ranges[:, 1])):
                failure = Failure.JOINT_LIMIT
            reason = int(ft.end_reason(task, cost, out, int(failure), np))
            integral += dt * (fd - force)
            in_contact = float(force >= task.contact_loss_threshold)
            sums += [abs(fd - force), abs(vd - speed), in_contact, 1.0]
            if reason:
                break
        if reason:
            break
    n = max(sums[3], 1.0)
    return np.array([sums[3] * dt, sums[0] / n, sums[1] / n, sums[2] / n, float(reason)])
