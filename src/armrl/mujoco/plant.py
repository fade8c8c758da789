"""A MuJoCo plant behind armrl's sensor interface: ``MujocoArm(plant).reset(q0)``, then
``step(torque)`` every physics period and ``reading()`` for what the tip's force sensor and the
encoders say (``armrl.sim.surfaces.ContactReading``)."""

from __future__ import annotations

import numpy as np

from armrl.errors import ConfigError
from armrl.mujoco.model import SurfaceModel, from_task, mjcf
from armrl.sim import plants
from armrl.sim.contact import V_SMOOTH
from armrl.sim.plants import OneLinkPlant, TwoLinkPlant
from armrl.sim.surfaces import Bore, ContactReading, Disc, Line


def contact_frame(surface, p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``armrl.sim.surfaces.contact_frame`` in NumPy for one tip position (the loop's sensor
    model: penetration [m], push direction n, travel tangent t)."""
    if isinstance(surface, Line):
        n = np.asarray(surface.normal, float)
        depth = float((p - np.asarray(surface.point, float)) @ n)
        return depth, n, -float(surface.direction) * np.array([-n[1], n[0]])
    offset = p - np.asarray(surface.center, float)
    dist = float(np.sqrt(offset @ offset + 1e-12))
    radial = offset / dist
    ccw = float(surface.direction) * np.array([-radial[1], radial[0]])
    if isinstance(surface, Bore):
        return dist - float(surface.radius), radial, ccw
    if isinstance(surface, Disc):
        return float(surface.radius) - dist, -radial, ccw
    raise ConfigError("surface", type(surface).__name__, "allowed: Line, Bore, Disc")


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise ConfigError(
            "--plant", "mujoco", "needs MuJoCo: pip install 'armrl[mujoco]'"
        ) from None
    return mujoco


#: [SI] mujoco.mjMAXVAL: MuJoCo zeroes the controls if one (after the limits) is past it, and
#: resets a state past it
MAX_VALUE = 1e10
ENGAGE = 1e-8  #: [m] the start's overlap of tip and surface, so that their contact is on at t = 0


class MujocoArm:
    """The arm of a ``TwoLinkPlant`` (its arm, surface, disturbance, step and integrator) or of a
    ``OneLinkPlant`` (link 1 held) in MuJoCo. The disturbance torque is armrl's window law at the
    start of each step, applied as a joint force beside the (clipped) motors.

    A run that diverges reads as armrl's simulator does: from the step that gets a non-finite
    torque (or one above ``MAX_VALUE`` after the limits), or that MuJoCo finds unstable,
    ``q``, ``dq`` and ``tip()`` are NaN until ``reset``. MuJoCo itself would zero the torque, or
    reset the arm to q = 0, and go on from there, with a warning and a MUJOCO_LOG.TXT in the
    working directory."""

    def __init__(
        self,
        plant: TwoLinkPlant | OneLinkPlant,
        model: SurfaceModel = SurfaceModel(),  # noqa: B008
    ) -> None:
        if plant.substeps != 1:
            raise ConfigError("plant.substeps", plant.substeps, "MuJoCo runs one step per period")
        mujoco = _mujoco()
        contact = getattr(plant, "contact", None)
        model = from_task(contact, model)
        self.plant, self.surface_model = plant, model
        #: [-, N·s/m] armrl's friction law along the surface (``armrl.sim.contact``), or None
        self._friction = None
        if contact is not None and (
            float(contact.friction) > 0 or float(contact.viscous_friction) > 0
        ):
            self._friction = (float(contact.friction), float(contact.viscous_friction))
        self.n = 1 if isinstance(plant, OneLinkPlant) else 2
        surface = None if self.n == 1 else plant.surface
        if isinstance(surface, (Bore, Disc)) and model.friction > 0:
            raise ConfigError(
                "mujoco.friction",
                model.friction,
                "the bore and the disc are a tendon limit here, frictionless; friction needs a "
                "line (path=line)",
            )
        self.xml = mjcf(plant.arm, surface, float(plant.dt), plant.integrator, model, self.n)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._mujoco = mujoco
        self._tip = self.model.site("tip").id
        self._jac = np.zeros((3, self.model.nv))
        self.surface = surface
        dist = plant.disturbance
        self._window = (
            None
            if dist is None
            else tuple(np.asarray(a, float) for a in (dist.lower, dist.upper, dist.torque))
        )
        limited = self.model.actuator_ctrllimited.astype(bool)
        ranges = self.model.actuator_ctrlrange
        self._ctrl_low = np.where(limited, ranges[:, 0], -np.inf)
        self._ctrl_high = np.where(limited, ranges[:, 1], np.inf)
        # A view of mjData's warning counters (mj_resetData zeroes them) and the unstable ones.
        self._warnings = self.data.warning.number
        self._unstable = tuple(
            int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                             mujoco.mjtWarning.mjWARN_BADQACC)
        )  # fmt: skip
        self.reset(np.zeros(self.n))

    # -- state ---------------------------------------------------------------------------

    def reset(self, q0, dq0=None) -> None:
        """The arm at ``q0`` [rad] (moving at ``dq0`` [rad/s]), the surface at rest where the
        tip presses it: displaced by the penetration, so that the start is in equilibrium."""
        mujoco = self._mujoco
        mujoco.mj_resetData(self.model, self.data)
        self.diverged = False
        n = self.n
        self.data.qpos[:n] = np.asarray(q0, float)
        self.data.qvel[:n] = 0.0 if dq0 is None else np.asarray(dq0, float)
        if self.surface is not None:
            mujoco.mj_kinematics(self.model, self.data)
            depth, n, _ = contact_frame(self.surface, self.tip())
            # Pressed by the penetration less ENGAGE: the constraint is active from the start.
            push = max(depth - ENGAGE, 0.0)
            if isinstance(self.surface, Line):
                self.data.qpos[2] = push
            else:
                self.data.qpos[2:4] = push * n
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        return self._unless_diverged(self.data.qpos[: self.n])

    @property
    def dq(self) -> np.ndarray:
        return self._unless_diverged(self.data.qvel[: self.n])

    def _unless_diverged(self, values: np.ndarray) -> np.ndarray:
        return np.full(values.shape, np.nan) if self.diverged else values.copy()

    def step(self, torque) -> None:
        """One period with the motor torques [N·m] held, clipped at the limits."""
        if self.diverged:
            return
        torque = np.asarray(torque, float)
        if not all(-MAX_VALUE <= t <= MAX_VALUE for t in torque.ravel().tolist()):  # NaN too
            # MuJoCo clamps a limited motor; an unlimited one past MAX_VALUE zeroes them all.
            torque = np.clip(torque, self._ctrl_low, self._ctrl_high)
            if not np.all(np.abs(torque) <= MAX_VALUE):
                self.diverged = True
                return
        self.data.ctrl[:] = torque
        if self._window is not None:
            lower, upper, window_torque = self._window
            q = self.data.qpos[: self.n]
            self.data.qfrc_applied[: self.n] = np.where((q > lower) & (q < upper), window_torque, 0)
        if self._friction is not None:
            self.data.qfrc_applied[: self.n] = self._friction_torque() + (
                0.0 if self._window is None else self.data.qfrc_applied[: self.n]
            )
        self._mujoco.mj_step(self.model, self.data)
        if any(self._warnings[w] for w in self._unstable):
            self.diverged = True
            return
        # mj_step leaves the derived quantities at the start of the step: recompute them at
        # the new state, so that the readings are of the state the arm is in.
        self._mujoco.mj_forward(self.model, self.data)

    # -- sensors -------------------------------------------------------------------------

    def tip(self) -> np.ndarray:
        """Tip position [m] from MuJoCo's kinematics."""
        return self._unless_diverged(self.data.site_xpos[self._tip, :2])

    def interface(self) -> plants.PlantInterface:
        """This arm behind armrl's plant interface (``armrl.sim.plants.PlantInterface``), so
        that a task's own reset and step run on it: states are ``PlantState`` views (NumPy) of
        MuJoCo's data, each stepped once and in order; the plant argument is the armrl plant
        this arm was built from. The reading of a state is made once (the task reads it for
        the cost and again for the features).

        The plant's sensor and actuator models (``armrl.sim.sensing``) run as in armrl's
        simulator, by the same functions and the same key stream (``plants.step``): the
        command goes through the actuator's delay and noise before MuJoCo steps, and the
        sensor reads MuJoCo's normal force after it."""
        read: dict[int, plants.Observation] = {}
        models = _SensingSteps.of(self.plant)

        def initial_state(plant, q0, key=None) -> plants.PlantState:
            self.reset(np.asarray(q0, float))
            read.clear()
            state = self.state(0)
            if models is None:
                return state
            force = 0.0 if self.surface is None else float(self.reading().force)
            return models.start(state, force, key, self.n)

        def step(plant, state: plants.PlantState, tau) -> plants.PlantState:
            if models is None:
                self.step(tau)
                read.clear()
                return self.state(int(state.k) + 1)
            state, k_sensor, tau = models.command(state, tau)
            self.step(tau)
            read.clear()
            new = self.state(int(state.k) + 1)._replace(
                actuator=state.actuator, sensor=state.sensor, key=state.key
            )
            force = 0.0 if self.surface is None else float(self.reading().force)
            return models.read(new, force, k_sensor)

        def observe(plant, state: plants.PlantState) -> plants.Observation:
            k = int(state.k)
            if k not in read:
                read[k] = _observe(state)
            return read[k]

        def _observe(state: plants.PlantState) -> plants.Observation:
            diverged = self.diverged
            tip = self.tip()
            velocity = np.full(2, np.nan) if diverged else self.tip_jacobian() @ self.dq
            contact = None if self.surface is None else self.reading()
            true = None
            if contact is not None and state.sensor is not None:
                true = contact.force
                reading = np.nan if diverged else float(state.sensor.reading)
                contact = contact._replace(force=reading)
            return plants.Observation(
                state.q, state.dq, tip, velocity, contact, np.int32(self.failure()), true
            )

        def jacobian(plant, state: plants.PlantState) -> np.ndarray:
            return self.tip_jacobian()

        return plants.PlantInterface(initial_state, step, observe, jacobian, np)

    def state(self, k: int) -> plants.PlantState:
        """The arm's joint state now, as an armrl ``PlantState`` at step ``k``."""
        return plants.PlantState(self.q, self.dq, np.int32(k))

    def failure(self) -> int:
        """The ``armrl.sim.plants.Failure`` code of the state (armrl's rule, on MuJoCo's
        joints and tip)."""
        tip = None if self.n == 1 else self.tip()
        return int(plants.failure_code(self.plant, self.q, self.dq, tip, np))

    def tip_jacobian(self) -> np.ndarray:
        self._mujoco.mj_jacSite(self.model, self.data, self._jac, None, self._tip)
        return self._jac[:2, :2].copy()

    def _friction_torque(self) -> np.ndarray:
        """J^T f_t t: armrl's friction along the travel tangent, f_t = -(mu F tanh(v_t /
        V_SMOOTH) + b_v v_t) while F > 0 (``armrl.sim.contact``), at the current reading."""
        mu, viscous = self._friction
        reading = self.reading()
        force, v_t = float(reading.force), float(reading.tangential_velocity)
        f_t = -(mu * force * np.tanh(v_t / V_SMOOTH) + viscous * v_t) if force > 0 else 0.0
        return self.tip_jacobian().T @ (f_t * np.asarray(reading.tangent))

    def tip_force(self) -> np.ndarray:
        """The force of the surface on the tip [N], from the constraint force on the arm's
        joints: f = J^-T qfrc_constraint."""
        tau = self.data.qfrc_constraint[:2]
        return np.linalg.solve(self.tip_jacobian().T, tau)

    def reading(self) -> ContactReading:
        """The force sensor (normal force, from ``tip_force``) and the surface frame at the tip
        (from the surface's known geometry, as on a real cell)."""
        if self.surface is None:
            raise ConfigError("surface", None, "the plant has no surface to read")
        if self.diverged:  # NaN throughout, as armrl's sensor reads a non-finite state
            nan = np.full(2, np.nan)
            return ContactReading(np.nan, np.nan, np.nan, np.nan, nan, nan)
        p = self.tip()
        v = self.tip_jacobian() @ self.dq
        depth, n, t = contact_frame(self.surface, p)
        force = max(0.0, -float(self.tip_force() @ n))
        return ContactReading(force, depth, float(v @ t), float(v @ n), n, t)


def _command(model, actuator, key, tau):
    """``plants.step``'s first part: the stream split (``plants.noise_keys``), the command
    through the actuator (``sensing.actuator_step``; none: as sent)."""
    from armrl.sim import sensing

    key, k_act, k_sensor = plants.noise_keys(key)
    if model is not None:
        actuator, tau = sensing.actuator_step(model, actuator, tau, k_act)
    return key, k_sensor, actuator, tau


class _SensingSteps:
    """The sensor and actuator steps of ``armrl.sim.sensing`` for a host-stepped plant: the
    functions armrl's simulator calls (``plants.initial_state``, ``plants.step``), jitted once,
    in the same order on the same key stream."""

    def __init__(self, sensor, actuator) -> None:
        import jax

        from armrl.sim import sensing

        self.sensor, self.actuator = sensor, actuator
        self._sensing = sensing
        self._command = jax.jit(_command)
        self._sense = jax.jit(sensing.sensor_step)

    @classmethod
    def of(cls, plant) -> _SensingSteps | None:
        sensor, actuator = getattr(plant, "sensor", None), getattr(plant, "actuator", None)
        return None if sensor is None and actuator is None else cls(sensor, actuator)

    def start(self, state: plants.PlantState, force: float, key, joints: int):
        """``plants.initial_state``'s models: the sensor at rest on ``force`` [N], no command
        in flight, the noise stream from ``key`` (default ``jax.random.key(0)``)."""
        import jax

        if self.sensor is not None:
            state = state._replace(sensor=self._sensing.sensor_init(self.sensor, force))
        if self.actuator is not None:
            state = state._replace(actuator=self._sensing.actuator_init(self.actuator, joints))
        return state._replace(key=jax.random.key(0) if key is None else key)

    def command(self, state: plants.PlantState, tau):
        """Split the stream as ``plants.step`` does; the torque the actuator applies now."""
        key, k_sensor, actuator, tau = self._command(
            self.actuator, state.actuator, state.key, np.asarray(tau, float)
        )
        return state._replace(actuator=actuator, key=key), k_sensor, np.asarray(tau, float)

    def read(self, state: plants.PlantState, force: float, k_sensor):
        """The sensor's step on the true normal force ``force`` [N] of the new state."""
        if self.sensor is None:
            return state
        return state._replace(sensor=self._sense(self.sensor, state.sensor, force, k_sensor))


__all__ = ["Bore", "Disc", "Line", "MujocoArm", "SurfaceModel"]
