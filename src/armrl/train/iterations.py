"""armrl mode, Sec. 5: compensators around the paper's PID / PD, and the peers.

Every method runs the same disturbed task of ``armrl.tasks.trajectory_tracking`` (1 ms physics,
the paper's controller at every step) and is scored by the RMS error of a deterministic run,
as a ratio to the controller alone on the same case:

* ``pid_x2`` / ``pid_x3``: the controller's gains doubled / tripled (a learner that only adds
  gain has not learned compensation);
* ``ilc``: PD-type ILC with a zero-phase Q-filter (``armrl.learn.ilc``), a time-indexed
  feed-forward: the ceiling on the trained trajectory, no help on a new one;
* ``fel``: feedback-error learning (``armrl.learn.fel``), a feed-forward of the desired
  motion that generalises to new moves and loads;
* ``fel_ilc``: FEL plus an ILC residual on top (the ILC learns what FEL leaves);
* ``fel_model`` / ``fel_model_ilc``: FEL on the arm's regressor (the structure of eqs. 13-15
  known, the masses and frictions learned from zero), alone and with an ILC residual;
* ``adaptive_ff``: the same feed-forward with its parameters identified on line by recursive
  least squares from the applied torque and the measured motion (indirect adaptive control);
* ``td``: the TD actor-critic (``armrl.learn.td``) adding a torque every 10 ms block, and its
  null control (``armrl.train.td_tracking``);
* ``ct_exact`` / ``ct_no_load``: computed torque with the exact model / with the load unknown;
  ``pid_ff``: the PID plus the exact model's feed-forward.

Unseen cases (generalisation): experiment 1, a 120° move in 1.2 s, the reversed 180° move, and
loads 0-5 kg; experiment 2, theta_d = -60° cos(270° t).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl.control.computed_torque import (
    ComputedTorque,
    computed_torque,
    inverse_dynamics,
    regressor,
)
from armrl.control.joint import Controller, TrackingObs, controller_agent, paper_pd, paper_pid
from armrl.learn import fel, ilc, rls
from armrl.sim import plants
from armrl.tasks import trajectory
from armrl.tasks import trajectory_tracking as tt
from armrl.tasks.trajectory_tracking import rms

# ---------------------------------------------------------------- tasks and desired motion


def move_trajectory(angle_deg: float, duration: float, steps: int, dt: float = 1e-3) -> np.ndarray:
    """Eqs. (18)-(19)'s profile for any move: ramp up over a third, hold, ramp down [deg]."""
    return trajectory.move(angle_deg, duration, steps, dt)


def with_trajectory(task: tt.TrackingTask, theta_d) -> tt.TrackingTask:
    """The same plant and controller limits on another desired trajectory [deg] (an array, or
    a ``trajectory.Trajectory`` with its rate and acceleration), starting on it at rest."""
    if not isinstance(theta_d, trajectory.Trajectory):
        theta_d = trajectory.Trajectory(np.asarray(theta_d))
    as_array = lambda a: None if a is None else jnp.asarray(a)  # noqa: E731
    theta = jnp.asarray(theta_d.theta)
    return task._replace(
        theta_d=theta,
        q0=jnp.radians(theta[0]),
        rate_d=as_array(theta_d.rate),
        accel_d=as_array(theta_d.accel),
    )


def experiment_task(experiment: int) -> tuple[tt.TrackingTask, Controller]:
    """The paper's task of experiment 1 or 2 and its controller."""
    return config_task(_standard(experiment))


def _standard(experiment: int):
    from armrl import config as cfg

    return cfg.TrackingConfig(experiment=experiment)


def config_task(config, load: float | None = None) -> tuple[tt.TrackingTask, Controller]:
    """The trained task of a ``TrackingConfig`` (experiment, duration, load, friction,
    trajectory) and the paper's controller; ``load`` [kg] replaces the config's."""
    exp = config.experiment
    load = config.load if load is None else load
    default_steps = 2500 if exp == 1 else 2000
    steps = default_steps if config.duration is None else max(2, round(config.duration / 1e-3))
    if exp == 1:
        task = tt.one_link_task(3.0 if load is None else load, config.friction, steps=steps)
        ctrl = paper_pid()
    else:
        task = tt.two_link_task(True, config.friction, steps=steps)
        if load is not None:
            task = task._replace(plant=task.plant.replace(arm=task.plant.arm._replace(m_load=load)))
        ctrl = paper_pd()
    if config.trajectory != "paper":
        dt = float(task.plant.dt)
        task = with_trajectory(task, trajectory.sample(config.trajectory, task.theta_d, dt))
    return task, ctrl


def standard_cases(experiment: int) -> list:
    """The cases no method trains on, as config tables: experiment 1, a 120° move in 1.2 s,
    the reversed move and loads 0-5 kg; experiment 2, theta_d = -60° cos(270° t)."""
    from armrl import config as cfg

    if experiment == 1:
        cases = [
            {
                "name": "move_120deg_1.2s",
                "trajectory": {"kind": "move", "angle": [120.0], "duration": 1.2},
            },
            {
                "name": "reversed_move",
                "trajectory": {"kind": "move", "angle": [-180.0], "duration": 1.5},
            },
        ]
        cases += [{"name": f"load_{m:g}kg", "load": m} for m in (0.0, 1.0, 2.0, 4.0, 5.0)]
    else:
        wave = {"kind": "waves", "amplitudes": [-60.0, -60.0], "frequencies": [0.75, 0.75]}
        cases = [{"name": "wave_60deg_0.75Hz", "trajectory": {**wave, "offsets": [0.0, 0.0]}}]
    return [cfg.TrackingCaseConfig.model_validate(c) for c in cases]


def config_cases(config) -> dict[str, tt.TrackingTask]:
    """The unseen cases of a ``TrackingConfig`` (its ``unseen`` list, or the standard
    ones), each on the config's plant: another trajectory and/or load."""
    trained, _ = config_task(config)
    out = {}
    for case in config.unseen if config.unseen is not None else standard_cases(config.experiment):
        task, _ = config_task(config, case.load) if case.load is not None else (trained, None)
        spec = case.trajectory
        if spec == "paper":
            paper, _ = config_task(config.model_copy(update={"trajectory": "paper"}), case.load)
            task = task._replace(theta_d=paper.theta_d, q0=paper.q0, rate_d=None, accel_d=None)
        elif spec != "trained":
            dt = float(task.plant.dt)
            task = with_trajectory(task, trajectory.sample(spec, trained.theta_d, dt))
        out[case.name] = task
    return out


def unseen_cases(experiment: int) -> dict[str, tt.TrackingTask]:
    """The standard cases no method trained on (see the module docstring)."""
    return config_cases(_standard(experiment))


class Desired(NamedTuple):
    theta_d: Array  #: [deg] (steps, n)
    rate: Array  #: [deg/s]
    accel: Array  #: [deg/s²]


def desired(task: tt.TrackingTask) -> Desired:
    """theta_d with its rate and acceleration: the trajectory's own where it carries them
    (``armrl.tasks.trajectory``), else forward differences (eq. 19's rate samples)."""
    th = task.theta_d
    if task.rate_d is not None:
        return Desired(th, task.rate_d, task.accel_d)
    dt = task.plant.dt
    rate = jnp.concatenate([(th[1:] - th[:-1]) / dt, jnp.zeros_like(th[:1])], axis=0)
    accel = jnp.concatenate([(rate[1:] - rate[:-1]) / dt, jnp.zeros_like(th[:1])], axis=0)
    return Desired(th, rate, accel)


def fel_features(d: Desired) -> Array:
    """FEL inputs of the desired motion, normalised; the state is appended in the rollout."""
    return jnp.concatenate([d.theta_d / 180.0, d.rate / 180.0, d.accel / 360.0], axis=-1)


# ---------------------------------------------------------------- the per-step rollout


class Rollout(NamedTuple):
    e: Array  #: [deg] error per step
    fel: fel.FELParams | None


def rollout(
    task: tt.TrackingTask,
    ctrl: Controller,
    u_ff: Array | None = None,
    fel_cfg: fel.FELConfig | None = None,
    fel_params: fel.FELParams | None = None,
    fel_state_inputs: bool = False,
    learn: bool = False,
) -> Rollout:
    """One run from rest: motor torque Ka (U_fb + u_ff(k) + N(z_k)) [N·m]; FEL learns if asked."""
    agent = controller_agent(ctrl, task)
    d = desired(task)
    z_d = fel_features(d)
    n = task.theta_d.shape[-1]
    u_ff = jnp.zeros_like(task.theta_d) if u_ff is None else u_ff
    key = jax.random.key(0)

    def body(carry, inputs):
        s, c_state, e1, e2, fp = carry
        theta_d, uff, z = inputs
        e = theta_d - tt.degrees(s.q)
        tau_fb, c_state = agent.act(c_state, TrackingObs(e, e1, e2, s.q, s.dq), key, False)
        u_fb = tau_fb / task.ka
        ff = uff
        if fel_cfg is not None:
            if fel_state_inputs:
                z = jnp.concatenate([z, tt.degrees(s.q) / 90.0, tt.degrees(s.dq) / 180.0])
            ff = ff + fel.output(fp, z)
            if learn:
                fp = fel.update(fel_cfg, fp, z, u_fb)
        s = plants.step(task.plant, s, task.ka * (u_fb + ff))
        return (s, c_state, e, e1, fp), e

    zeros = jnp.zeros(n)
    start = (plants.initial_state(task.plant, task.q0), agent.init(key), zeros, zeros, fel_params)
    (_, _, _, _, fp), e = jax.lax.scan(body, start, (task.theta_d, u_ff, z_d))
    return Rollout(e, fp)


def rollout_model(task: tt.TrackingTask, ctrl: Controller, mode: str, model) -> Array:
    """Computed torque (``ct``) or the PID plus model feed-forward (``ff``); errors [deg]."""
    agent = controller_agent(ctrl, task)
    d = desired(task)
    q_d, dq_d, ddq_d = (jnp.radians(x) for x in d)
    ct = ComputedTorque(model)
    key = jax.random.key(0)

    def body(carry, inputs):
        s, c_state, e1, e2 = carry
        theta_d, qd, dqd, ddqd = inputs
        e = theta_d - tt.degrees(s.q)
        if mode == "ct":
            tau = computed_torque(ct, s.q, s.dq, qd, dqd, ddqd)
        else:
            tau_fb, c_state = agent.act(c_state, TrackingObs(e, e1, e2, s.q, s.dq), key, False)
            tau = tau_fb + inverse_dynamics(model, qd, dqd, ddqd)
        return (plants.step(task.plant, s, tau), c_state, e, e1), e

    n = task.theta_d.shape[-1]
    zeros = jnp.zeros(n)
    start = (plants.initial_state(task.plant, task.q0), agent.init(key), zeros, zeros)
    return jax.lax.scan(body, start, (task.theta_d, q_d, dq_d, ddq_d))[1]


# ---------------------------------------------------------------- learners over iterations


def over_iterations(run, state, iterations: int, keys: Array | None = None):
    """The loop every iterative learner shares: ``run(state, key) -> (state, rms)`` once per
    run of the trajectory from rest (``key`` None for the deterministic learners); returns the
    final learner and the online RMS error per iteration [deg], (iterations, n)."""
    return jax.lax.scan(run, state, keys, length=iterations)


def learn_ilc(
    task: tt.TrackingTask, ctrl: Controller, params: ilc.ILCParams, iterations: int, u0=None
) -> tuple[Array, Array]:
    """ILC runs: (final feed-forward u, RMS per iteration (iterations, n)) [U], [deg]."""
    u0 = jnp.zeros_like(task.theta_d) if u0 is None else u0

    def body(u, _):
        e = rollout(task, ctrl, u).e
        return ilc.update(params, u, e), rms(e)

    return over_iterations(body, u0, iterations)


def fel_config(task: tt.TrackingTask, with_state: bool, lr: float = 1e-4) -> fel.FELConfig:
    n = int(task.theta_d.shape[-1])
    return fel.FELConfig(n_inputs=(5 if with_state else 3) * n, n_outputs=n, lr=lr)


def learn_fel(
    task: tt.TrackingTask,
    ctrl: Controller,
    cfg: fel.FELConfig,
    key: Array,
    iterations: int,
    with_state: bool,
) -> tuple[fel.FELParams, Array]:
    def body(p, _):
        out = rollout(task, ctrl, None, cfg, p, with_state, learn=True)
        return out.fel, rms(out.e)

    return over_iterations(body, fel.init(cfg, key), iterations)


def evaluate_fel(task, ctrl, cfg, params, with_state, u_ff=None) -> Array:
    return rms(rollout(task, ctrl, u_ff, cfg, params, with_state).e)


def learn_fel_ilc(task, ctrl, cfg, key, iterations, with_state, ilc_params, fel_share=0.5):
    """FEL alone for ``fel_share`` of the iterations, then FEL frozen and an ILC residual
    learned on top for the rest. (Measured on experiment 1, 10 seeds: a share of 0.7 gave 0.034
    instead of 0.026; FEL learning on under the ILC gave about 0.10.)"""
    first = max(1, min(iterations - 1, round(fel_share * iterations)))
    p, curve1 = learn_fel(task, ctrl, cfg, key, first, with_state)

    def body(u, _):
        e = rollout(task, ctrl, u, cfg, p, with_state).e
        return ilc.update(ilc_params, u, e), rms(e)

    u, curve2 = over_iterations(body, jnp.zeros_like(task.theta_d), iterations - first)
    return p, u, jnp.concatenate([curve1, curve2])


# ---------------------------------------------------------------- FEL on the arm's regressor


def desired_regressor(task: tt.TrackingTask) -> Array:
    """Y(theta_d, dtheta_d, ddtheta_d) along the trajectory, (steps, n, 4), angles in rad."""
    d = desired(task)
    rad = jnp.radians
    return regressor(task.plant.arm, rad(d.theta_d), rad(d.rate), rad(d.accel))


class ModelRollout(NamedTuple):
    e: Array  #: [deg] error per step
    w: Array  #: the regressor weights after the run


def _regressor_run(task, ctrl, learner, weights_of, update, u_ff=None):
    """One run from rest with tau = sat(Ka U_fb + Y_d w + Ka u_ff(k)), w = ``weights_of(learner)``.
    With ``update``, ``learner = update(learner, y_d, state, next_state, tau_fb, tau)`` after
    every step (tau: the saturated torque the plant applied). Returns errors [deg], learner."""
    agent = controller_agent(ctrl, task)
    y_d = desired_regressor(task)
    n = task.theta_d.shape[-1]
    u_ff = jnp.zeros_like(task.theta_d) if u_ff is None else u_ff
    key = jax.random.key(0)

    def body(carry, inputs):
        s, c_state, e1, e2, learner = carry
        theta_d, uff, y = inputs
        e = theta_d - tt.degrees(s.q)
        tau_fb, c_state = agent.act(c_state, TrackingObs(e, e1, e2, s.q, s.dq), key, False)
        w = weights_of(learner)
        tau = plants.clip_motor(task.plant, tau_fb + fel.model_output(w, y) + task.ka * uff)
        nxt = plants.step(task.plant, s, tau)
        if update is not None:
            learner = update(learner, y, s, nxt, tau_fb, tau)
        return (nxt, c_state, e, e1, learner), e

    zeros = jnp.zeros(n)
    start = (plants.initial_state(task.plant, task.q0), agent.init(key), zeros, zeros, learner)
    (*_, learner), e = jax.lax.scan(body, start, (task.theta_d, u_ff, y_d))
    return e, learner


def rollout_fel_model(
    task: tt.TrackingTask,
    ctrl: Controller,
    cfg: fel.ModelFELConfig,
    w: Array,
    learn: bool = False,
    u_ff: Array | None = None,
) -> ModelRollout:
    """One run from rest with tau = Ka U_fb + Y_d w (+ Ka u_ff(k)); w learns if asked."""

    def update(w, y, s, nxt, tau_fb, tau):
        return fel.model_update(cfg, w, y, tau_fb)

    e, w = _regressor_run(task, ctrl, w, lambda w: w, update if learn else None, u_ff)
    return ModelRollout(e, w)


def model_weights(task: tt.TrackingTask) -> Array:
    """The regressor weights before learning: zero, no model."""
    return jnp.zeros(4, task.theta_d.dtype)


def learn_fel_model(
    task: tt.TrackingTask, ctrl: Controller, cfg: fel.ModelFELConfig, iterations: int
) -> tuple[Array, Array]:
    """``iterations`` learning runs from w = 0: the final weights and the RMS per run."""

    def body(w, _):
        out = rollout_fel_model(task, ctrl, cfg, w, learn=True)
        return out.w, rms(out.e)

    return over_iterations(body, model_weights(task), iterations)


def evaluate_fel_model(task, ctrl, cfg, w, u_ff=None, learn=False) -> Array:
    return rms(rollout_fel_model(task, ctrl, cfg, w, learn, u_ff).e)


def learn_fel_model_ilc(task, ctrl, cfg, iterations, ilc_params, share=0.5):
    """Regressor FEL alone for ``share`` of the iterations, then frozen under an ILC residual
    (as ``learn_fel_ilc``)."""
    first = max(1, min(iterations - 1, round(share * iterations)))
    w, curve1 = learn_fel_model(task, ctrl, cfg, first)

    def body(u, _):
        e = rollout_fel_model(task, ctrl, cfg, w, False, u).e
        return ilc.update(ilc_params, u, e), rms(e)

    u, curve2 = over_iterations(body, jnp.zeros_like(task.theta_d), iterations - first)
    return w, u, jnp.concatenate([curve1, curve2])


# ---------------------------------------------------------------- adaptive feed-forward (RLS)


def rollout_adaptive_ff(
    task: tt.TrackingTask,
    ctrl: Controller,
    cfg: rls.RLSConfig,
    theta: Array,
    learn: bool = True,
) -> tuple[Array, Array]:
    """One run from rest with tau = Ka U_fb + Y_d p_hat, starting from the estimate ``theta``.

    With ``learn``, p_hat is identified from every step's applied torque and measured motion,
    tau = Y(q, dq, ddq) p, where ddq is the change of the measured joint rate over the period
    (exact for the semi-implicit Euler plant; a disturbance torque biases it). The covariance
    is reset at the start of every run: the estimate is kept, its confidence is not, since a
    new run may carry a new load. Returns the errors [deg] and the final estimate."""
    dt = task.plant.dt

    def update(est, y, s, nxt, tau_fb, tau):
        return rls.update(cfg, est, regressor(task.plant.arm, s.q, s.dq, (nxt.dq - s.dq) / dt), tau)

    e, est = _regressor_run(
        task, ctrl, rls.init(cfg, theta), lambda est: est.theta, update if learn else None
    )
    return e, est.theta


def learn_adaptive_ff(
    task: tt.TrackingTask, ctrl: Controller, cfg: rls.RLSConfig, iterations: int
) -> tuple[Array, Array]:
    """``iterations`` runs, the estimate carried from run to run, from p_hat = 0."""

    def body(theta, _):
        e, theta = rollout_adaptive_ff(task, ctrl, cfg, theta)
        return theta, rms(e)

    return over_iterations(body, model_weights(task), iterations)


def evaluate_adaptive_ff(task, ctrl, cfg, theta, learn=False) -> Array:
    return rms(rollout_adaptive_ff(task, ctrl, cfg, theta, learn)[0])


def finite_weights(state) -> Array:
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(w)) for w in jax.tree.leaves(state)]))


def ratio(value: Array, base: Array) -> Array:
    return value / jnp.maximum(base, 1e-12)
