"""Paper Sec. 5 in paper mode: PID/PD plus the on-line SRV compensator of Fig. 8.

Per control period k: e(k) = theta_d(k) - theta(k) [deg]; the PID (exp. 1, eq. 22) or PD
(exp. 2, eq. 25) gives U(k); the compensator, an SRV unit with one hidden layer of 10 and the
inputs e(k), e(k-1), e(k-2), U(k-1), theta, dtheta per joint, adds a torque; the motor torque
is Ka · U(k) + compensator torque, held for T. The compensator learns from r(k+1) of eq. (20).

An iteration is one run of the trajectory from rest; the plant resets and the weights carry
over. All iterations of all seeds are one compiled computation: ``lax.scan`` over iterations of
``lax.scan`` over periods, ``vmap`` over seeds. "After learning" is a deterministic run: the
compensator's mean torque, no exploration, no learning.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from armrl import plants
from armrl.controllers import pid
from armrl.learners import srv
from armrl.tasks.trajectory_tracking import TrackingTask, degrees, tracking_cost


class Controller(NamedTuple):
    """The conventional controller: incremental PID (eq. 22) or PD (eq. 25), per joint."""

    kind: str  #: "pid" or "pd" (static)
    kp: Array
    ki: Array
    kd: Array


def paper_pid() -> Controller:
    """Sec. 5.1: Kp = 3.0, Ki' = 0.005, Kd' = 1.5."""
    return Controller("pid", jnp.array([3.0]), jnp.array([0.005]), jnp.array([1.5]))


def paper_pd() -> Controller:
    """Sec. 5.2: Kp = (3, 1), Kd' = (1.5, 0.5)."""
    return Controller("pd", jnp.array([3.0, 1.0]), jnp.zeros(2), jnp.array([1.5, 0.5]))


def compensator_config(
    n_joints: int, scale: Sequence[float], null_control: bool = False, **changes: float
) -> srv.SRVConfig:
    """The Fig. 8 compensator: 6 inputs per joint, one hidden layer of 10, one output per joint."""
    return srv.SRVConfig(
        n_inputs=6 * n_joints, action_scale=tuple(scale), hidden=(10,), null_control=null_control
    )._replace(**changes)


class RunTrace(NamedTuple):
    e: Array  #: [deg] tracking error per step, shape (steps, n_joints)
    theta: Array  #: [deg] joint angles per step
    u: Array  #: [U] controller output per step
    comp: Array  #: [N·m] compensator torque per step


def _controller_step(ctrl: Controller, task: TrackingTask, state, e):
    if ctrl.kind == "pid":
        return pid.incremental_update(
            pid.IncrementalPID(ctrl.kp, ctrl.ki, ctrl.kd, task.u_max), state, e
        )
    return pid.pd_update(pid.PD(ctrl.kp, ctrl.kd, task.u_max), state, e)


def _controller_init(ctrl: Controller, n: int):
    return pid.incremental_init((n,)) if ctrl.kind == "pid" else pid.pd_init((n,))


def _features(e: Array, e1: Array, e2: Array, u1: Array, q: Array, dq: Array) -> Array:
    """Compensator inputs per joint: e(k), e(k-1), e(k-2) [deg], U(k-1), theta [rad], dtheta."""
    return jnp.concatenate([e, e1, e2, u1, q, dq])


def run_iteration(
    task: TrackingTask,
    ctrl: Controller,
    comp_cfg: srv.SRVConfig | None,
    comp: srv.SRVState | None,
    key: Array,
    learn: bool,
) -> tuple[srv.SRVState | None, RunTrace]:
    """One run of the trajectory. ``comp=None``: the controller alone. ``learn=False``: the
    deterministic evaluation (mean torque, no exploration, no update)."""
    n = task.theta_d.shape[-1]
    state0 = plants.initial_state(task.plant, task.q0)
    zeros = jnp.zeros(n)

    def body(carry, inputs):
        s, c_state, comp_state, e1, e2, u1, key = carry
        theta_d, k_next_d = inputs
        e = theta_d - degrees(s.q)
        u, c_state = _controller_step(ctrl, task, c_state, e)
        tau = task.ka * u
        comp_tau = zeros
        key, k_act, k_upd = jax.random.split(key, 3)
        if comp is not None:
            x = _features(e, e1, e2, u1, s.q, s.dq)
            if learn:
                comp_tau, comp_state = srv.act(comp_cfg, comp_state, x, k_act)
            else:
                comp_tau = srv.act_deterministic(comp_cfg, comp_state, x)
        s_next = plants.step(task.plant, s, tau + comp_tau)
        if comp is not None and learn:
            r_next = tracking_cost(k_next_d - degrees(s_next.q), task.critic_scale)
            comp_state = srv.update(comp_cfg, comp_state, r_next, k_upd)
        carry = (s_next, c_state, comp_state, e, e1, u, key)
        return carry, RunTrace(e, degrees(s.q), u, comp_tau)

    next_d = jnp.concatenate([task.theta_d[1:], task.theta_d[-1:]], axis=0)
    carry = (state0, _controller_init(ctrl, n), comp, zeros, zeros, zeros, key)
    carry, trace = jax.lax.scan(body, carry, (task.theta_d, next_d))
    return carry[2], trace


def rms(e: Array) -> Array:
    """RMS over steps, per joint [deg]."""
    return jnp.sqrt(jnp.mean(e * e, axis=0))


class Learning(NamedTuple):
    rms: Array  #: [deg] per iteration and joint (online run, exploring and learning)
    max: Array  #: [deg] per iteration and joint
    final: srv.SRVState


def initial_compensator(comp_cfg: srv.SRVConfig, key: Array) -> srv.SRVState:
    """The compensator a learning run with ``key`` starts from."""
    return srv.init(comp_cfg, jax.random.split(key)[0])


def learn(
    task: TrackingTask, ctrl: Controller, comp_cfg: srv.SRVConfig, key: Array, iterations: int
) -> Learning:
    """``iterations`` learning runs from a fresh compensator; one ``lax.scan`` over iterations."""
    comp = initial_compensator(comp_cfg, key)
    k_run = jax.random.split(key)[1]

    def body(comp_state, k):
        comp_state, trace = run_iteration(task, ctrl, comp_cfg, comp_state, k, learn=True)
        return comp_state, (rms(trace.e), jnp.max(jnp.abs(trace.e), axis=0))

    final, (r, m) = jax.lax.scan(body, comp, jax.random.split(k_run, iterations))
    return Learning(r, m, final)


def build_section5(config) -> tuple[TrackingTask, TrackingTask, Controller, srv.SRVConfig]:
    """Disturbed task, undisturbed task, controller and compensator from a validated config
    (``armrl.config.OneLinkConfig`` or ``TwoLinkConfig``)."""
    from armrl.config import OneLinkConfig
    from armrl.tasks import trajectory_tracking as tt

    comp = config.compensator
    steps = max(1, round(config.duration / config.dt))
    if isinstance(config, OneLinkConfig):
        common = dict(
            friction=config.friction,
            tau_max=config.tau_max,
            ka=config.ka,
            steps=steps,
            dt=config.dt,
            critic_scale=comp.critic_scale_deg,
        )
        task, clean = tt.one_link_task(config.load, **common), tt.one_link_task(0.0, **common)
        ctrl = Controller(
            "pid", jnp.array([config.kp]), jnp.array([config.ki]), jnp.array([config.kd])
        )
        scale = comp.scale or (3.0,)
    else:
        common = dict(
            friction=config.friction,
            tau_max=config.tau_max,
            ka=config.ka,
            steps=steps,
            dt=config.dt,
            noise_magnitude=config.noise_torque,
            noise_window_deg=config.noise_window_deg,
            critic_scale=comp.critic_scale_deg,
        )
        task, clean = tt.two_link_task(True, **common), tt.two_link_task(False, **common)
        ctrl = Controller("pd", jnp.asarray(config.kp), jnp.zeros(2), jnp.asarray(config.kd))
        scale = comp.scale or (6.0, 3.0)
    n = int(task.theta_d.shape[-1])
    if len(scale) != n:
        from armrl.errors import ConfigError

        raise ConfigError("compensator.scale", list(scale), f"needs {n} value(s), one per joint")
    comp_cfg = compensator_config(
        n,
        scale,
        hidden=(comp.hidden,),
        alpha=comp.alpha,
        beta=comp.beta,
        momentum=comp.momentum,
        sigma_scale=comp.sigma_scale,
        init_range=comp.init_range,
    )
    return task, clean, ctrl, comp_cfg


def run_section5(out, config, progress=print) -> dict[str, Path]:
    """`armrl one-link` / `armrl two-link`: learner, null control and baselines over seeds."""
    from armrl import figures
    from armrl.config import OneLinkConfig, to_toml
    from armrl.runs import atomic_write_text, save_figure, write_json

    experiment = 1 if isinstance(config, OneLinkConfig) else 2
    task, clean, ctrl, base_cfg = build_section5(config)
    iterations = config.iterations
    seeds = list(range(config.seeds))
    n = int(task.theta_d.shape[-1])
    seeds = list(seeds)
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, dtype=jnp.uint32))
    started = time.perf_counter()
    results = {}
    for name, null in (("learner", False), ("null_control", True)):
        cfg = base_cfg._replace(null_control=null)
        run = jax.jit(jax.vmap(lambda k, cfg=cfg: learn(task, ctrl, cfg, k, iterations)))
        res = run(keys)
        evaluate = jax.jit(
            jax.vmap(
                lambda c, cfg=cfg: run_iteration(
                    task, ctrl, cfg, c, jax.random.key(0), learn=False
                )[1]
            )
        )
        results[name] = (res, evaluate(res.final))
        if not null:
            initial = jax.vmap(lambda k, cfg=cfg: initial_compensator(cfg, k))(keys)
            before = evaluate(initial)
        if progress is not None:
            progress(f"  {name}: {iterations} iterations x {len(seeds)} seeds done")
    alone = jax.jit(lambda t: run_iteration(t, ctrl, None, None, jax.random.key(0), False)[1])
    base, base_clean = alone(task), alone(clean)
    wall = time.perf_counter() - started

    per_seed = {}
    for i, seed in enumerate(seeds):
        res, det = results["learner"]
        null_res, null_det = results["null_control"]
        per_seed[str(seed)] = {
            "rms_error_deg": np.asarray(res.rms[i]).tolist(),
            "max_error_deg": np.asarray(res.max[i]).tolist(),
            "baseline_rms_error_deg": np.asarray(rms(base.e)).tolist(),
            "baseline_no_disturbance_rms_error_deg": np.asarray(rms(base_clean.e)).tolist(),
            "null_control_rms_error_deg": np.asarray(rms(null_det.e[i])).tolist(),
            "null_control_online_rms_error_deg": np.asarray(null_res.rms[i]).tolist(),
            "initial_rms_error_deg": np.asarray(rms(before.e[i])).tolist(),
            "final_rms_error_deg": np.asarray(rms(det.e[i])).tolist(),
            "final_max_error_deg": np.asarray(jnp.max(jnp.abs(det.e[i]), axis=0)).tolist(),
        }
    summary = {
        "experiment": f"paper-section5-exp{experiment}",
        "iterations": iterations,
        "controller": ctrl.kind,
        "wall_clock_s": wall,
        "seeds": per_seed,
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "config": atomic_write_text(out / "config.toml", to_toml(config)),
        "summary": write_json(out / "summary.json", summary),
    }
    t = np.arange(task.theta_d.shape[0]) * float(task.plant.dt)
    det0 = jax.tree.map(lambda x: np.asarray(x[0]), results["learner"][1])
    base_np = jax.tree.map(np.asarray, base)
    theta_d = np.asarray(task.theta_d)
    if experiment == 1:
        figs = {
            "fig10_response": figures.before_after(
                t,
                theta_d[:, 0],
                {
                    "PID, before learning": base_np.theta[:, 0],
                    "PID + compensator, after learning": det0.theta[:, 0],
                },
                "joint 2 angle [deg]",
                "Fig. 10: one link with 3 kg load, response",
            ),
            "fig11_error": figures.before_after(
                t,
                None,
                {"before learning": base_np.e[:, 0], "after learning": det0.e[:, 0]},
                "position error [deg]",
                "Fig. 11: one link, position error",
            ),
        }
    else:
        figs = {
            "fig12_tracking": figures.before_after(
                t,
                theta_d[:, 0],
                {f"θ{j + 1}, after learning": det0.theta[:, j] for j in range(2)},
                "joint angle [deg]",
                "Fig. 12: two links with noise torques, after learning",
            ),
        }
    online = np.asarray(results["learner"][0].rms)
    null_online = np.asarray(results["null_control"][0].rms)
    for j in range(n):
        figs[f"rms_per_iteration_joint{j + 1}"] = figures.learning_curves(
            {"SRV compensator": online[:, :, j], "null control": null_online[:, :, j]},
            float(rms(base.e)[j]),
            "iteration",
            f"RMS error, joint {j + 1} [deg]",
            f"Experiment {experiment}: online RMS error per iteration",
        )
    for name, fig in figs.items():
        files[name] = save_figure(fig, out / f"{name}.png")
    return files


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of a normal-approximation 95% confidence interval."""
    v = np.asarray(values, dtype=float)
    half = 1.96 * v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else math.nan
    return float(v.mean()), float(half)
