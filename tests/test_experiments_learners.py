"""Smoke runs of every armrl-mode preset (tiny settings), determinism, and the schema."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import FORCE_SHAPE, RTOL, X64

from armrl import cli
from armrl import config as cfg
from armrl.learn import td
from armrl.tasks import force_tracking as ft
from armrl.tasks import trajectory_tracking as tt
from armrl.train import blocks as bf
from armrl.train import iterations as bt
from armrl.train import td_tracking as tdt

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize(
    "preset",
    [
        "force-td",
        "force-td-randomized",
        "force-hybrid-pi",
        "force-hybrid-pid",
        "force-td-profile",
    ],
)
def test_force_presets_smoke(tmp_path, preset):
    out = tmp_path / preset
    args = ["force", "--config", str(CONFIGS / f"{preset}.toml"), "--seeds", "2"]
    args += ["--set", "simulated_seconds=10", "--set", "task.stiffness=[100.0]", "--out", str(out)]
    args += FORCE_SHAPE
    if preset != "force-td":  # the null control's path is the same code: run it once
        args += ["--set", "null_control=false"]
    assert cli.main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    block = summary["stiffness"]["100"]
    for name in block:  # the learner, and the null control where the preset runs it
        row = block[name]["seeds"]["0"]
        for key in ("survival_s", "mean_abs_force_error_N", "mean_abs_velocity_error_cm_s"):
            assert isinstance(row[key], list)
        assert row["trials"] >= 1 and len(row["survival_s"]) == min(row["trials"], 100)
        reasons = [summary["end_reason_codes"][c] for c in row["end_reason"]]
        assert len(reasons) == len(row["survival_s"])
        for reason, survived in zip(reasons, row["survival_s"], strict=True):
            assert (reason == "timeout") == (survived >= 10 - 1e-6) and reason != "none"
        assert set(row["final"]) >= {"survival_s", "mean_abs_force_error_N", "success"}
        assert "summary" in block[name]["criteria"]
    assert (out / "force_error_per_trial.png").stat().st_size > 0
    if preset == "force-td":  # `armrl plot` redraws the figures from summary.json alone
        drawn = {p.name: p.read_bytes() for p in out.glob("*.png")}
        for path in out.glob("*.png"):
            path.unlink()
        assert cli.main(["plot", str(out)]) == 0
        assert {p.name: p.read_bytes() for p in out.glob("*.png")} == drawn


def test_the_arm_surface_and_start_of_a_force_config_reach_the_plant():
    from armrl.experiments import force as ef
    from armrl.sim.dynamics import tip_position
    from armrl.sim.surfaces import Bore

    config = cfg.load(
        cfg.ForceConfig,
        "force-td",
        ["task.arm.m_load=0.5", "task.arm.l2=0.25", "task.radius=0.05", "task.direction=cw",
         "task.q0_deg=[50.0, -60.0]", "task.failure_cost=0.8"],
    )  # fmt: skip
    task = ef.force_setup(config, 300.0).task.task
    assert task.failure_cost == 0.8
    assert task.plant.arm.m_load == 0.5 and task.plant.arm.l2 == 0.25
    surface = task.plant.surface
    assert isinstance(surface, Bore) and float(surface.radius) == 0.05
    assert float(surface.direction) == -1.0 and float(surface.stiffness) == 300.0
    # the tip starts Fd / k = 1/300 m inside the bore's wall (docs/paper-readings.md)
    tip = tip_position(task.plant.arm, task.q0)
    depth = float(jnp.linalg.norm(tip - surface.center)) - 0.05
    np.testing.assert_allclose(depth, 1.0 / 300.0, rtol=1e-4)
    np.testing.assert_allclose(np.degrees(np.asarray(task.q0)), [50.0, -60.0], rtol=1e-6)


def test_force_training_is_deterministic_and_vmap_equals_single_seeds():
    setup = bf.make_setup(learner=td.TDConfig(), max_trials=50)
    keys = jax.vmap(jax.random.key)(jnp.arange(2, dtype=jnp.uint32))
    run = jax.jit(jax.vmap(lambda k: bf.train_chunk(setup, bf.init_carry(setup, k), 400)))
    a, b = run(keys), run(keys)
    np.testing.assert_array_equal(a.metrics, b.metrics)
    single = jax.jit(lambda k: bf.train_chunk(setup, bf.init_carry(setup, k), 400))(
        jax.random.key(1)
    )
    np.testing.assert_allclose(single.metrics, a.metrics[1], rtol=1e-5, atol=1e-6)
    assert int(a.trial[0]) >= 1


def test_the_trial_buffers_record_every_trial_and_do_not_change_the_training():
    """Rows and snapshots land at their trial's index, whatever the buffer size; a full buffer
    stops recording and the learning goes on exactly as with a larger one."""

    def run(max_trials):
        setup = bf.make_setup(learner=td.TDConfig(), max_trials=max_trials)
        setup = setup._replace(snapshot_every=2)
        carry = bf.init_carry(setup, jax.random.key(3))
        return jax.jit(lambda c: bf.train_chunk(setup, c, 600))(carry)

    small, large = run(4), run(200)
    trials = int(large.trial)
    assert trials > 5  # the small buffer overflows
    np.testing.assert_array_equal(small.metrics, large.metrics[:4])
    assert (np.asarray(large.metrics[:trials, 0]) > 0).all()  # a survival time per trial
    assert (np.asarray(large.metrics[trials:]) == 0).all()  # nothing past the last trial
    for a, b in zip(jax.tree.leaves(small.learner), jax.tree.leaves(large.learner), strict=True):
        np.testing.assert_array_equal(a, b)
    # Snapshot k is the actor after trial 2k: slot 0 the initial actor, the small buffer's
    # last slot (trial 4) the same as the large one's.
    for a, b in zip(
        jax.tree.leaves(small.snapshots), jax.tree.leaves(large.snapshots), strict=True
    ):
        np.testing.assert_array_equal(a, b[: a.shape[0]])
        assert not np.array_equal(b[1], b[0])


def test_move_trajectory_reproduces_eqs_18_19():
    """The generic move with 180° in 1.5 s is the paper's experiment-1 trajectory."""
    np.testing.assert_allclose(
        bt.move_trajectory(180.0, 1.5, 2500), tt.one_link_trajectory(2500), atol=1e-9
    )


def test_zero_td_compensator_leaves_the_controller_alone():
    """Outputs start at zero, so an untrained TD compensator's run equals the PID alone."""
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train.srv_tracking import run_alone

    task, ctrl = bt.experiment_task(1)
    config = tdt.td_config(task)
    state = td.init(config, jax.random.key(0))
    _, got = tdt.td_iteration(task, ctrl, config, state, jax.random.key(0), 10, learn=False)
    np.testing.assert_allclose(got, rms(run_alone(task, ctrl).e), rtol=1e-4)


def test_every_preset_loads():
    for path in CONFIGS.glob("[ft][or]*-*.toml"):
        family = __import__("tomllib").loads(path.read_text())["family"]
        model = cfg.family_model(family)
        loaded = cfg.load(model, path)
        assert cfg.load_dict(model, __import__("tomllib").loads(cfg.to_toml(loaded))) == loaded


@pytest.mark.parametrize(
    "args, field",
    [
        (["force", "--set", "base=lqr"], "base"),
        (["force", "--set", "task.stiffness=[-5.0]"], "task.stiffness"),
        (["force", "--set", "noise_hold=0"], "noise_hold"),
        (["force", "--set", "actor_substeps=3"], "actor_substeps"),  # 20 ms: 20 steps
        (["tracking", "--set", 'methods=["magic"]'], "methods"),
        (["tracking", "--set", "experiment=3"], "experiment"),
        (["tracking", "--set", "td_torque_scale=[1.0, 2.0]"], "td_torque_scale"),
    ],
)
def test_bad_input_exits_2(tmp_path, capsys, args, field):
    assert cli.main([*args, "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"armrl: error: {field}"), err
    assert not (tmp_path / "never").exists()


def test_presets_ship_with_the_package_and_unknown_names_are_errors():
    assert cfg.preset_path("force-td").is_file()
    with pytest.raises(cfg.ConfigError, match="preset"):
        cfg.preset_path("force-magic")


@pytest.mark.parametrize("path", ["circle", "line", "disc"])
def test_with_stiffness_replaces_the_surface_so_the_start_force_is_fd(path):
    """docs/paper-readings.md, "Surface placement": the tip starts Fd/k inside the surface, so
    F(0) = k · Fd/k = Fd."""
    from armrl.tasks import force_blocks as fb

    setup = bf.make_setup(task=ft.make_params(path, contact_loss_grace=0.1))
    for k in (30.0, 700.0):
        task = bf.with_stiffness(setup.task, jnp.asarray(k))
        state, obs = fb.reset(task)
        # The 1.4 mm penetration at 700 N/m is a difference of ~0.5 m coordinates: it keeps
        # about 1e-10 of float64's precision and 1e-5 of float32's.
        tol = 1e-8 if X64 else RTOL
        np.testing.assert_allclose(state.reading.force, 1.0, rtol=tol)
        np.testing.assert_allclose(task.task.plant.surface.stiffness, k, rtol=1e-6)
        assert abs(float(obs[0])) < tol  # eF = 0 at the start


def test_randomised_training_draws_a_new_stiffness_per_trial_within_the_range():
    setup = bf.make_setup(learner=td.TDConfig(), max_trials=50, stiffness_range=(30.0, 1500.0))
    carry = bf.init_carry(setup, jax.random.key(0))
    seen = {float(carry.stiffness)}

    def body(c, _):
        c = bf._block(setup, c)
        return c, c.stiffness

    carry, ks = jax.jit(lambda c: jax.lax.scan(body, c, None, length=300))(carry)
    seen |= set(np.unique(np.asarray(ks)).tolist())
    assert int(carry.trial) >= 3 and len(seen) >= int(carry.trial)
    assert min(seen) >= 30.0 and max(seen) <= 1500.0
    # The judged run ignores the range: it stays on the setup's 100 N/m surface.
    row = bf.deterministic_trial(setup, carry.learner.actor)
    assert np.isfinite(np.asarray(row)).all()


def test_adaptive_feed_forward_handles_an_unseen_load_like_the_exact_model():
    """Trained at 3 kg, run on line at 0 kg: the identified feed-forward tracks about as well as
    the PID plus the exact 0 kg model's feed-forward (an independent model-based rollout)."""
    from armrl.learn import rls
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train.srv_tracking import run_alone

    task, ctrl = bt.experiment_task(1)
    cfg = rls.RLSConfig()
    theta, _ = jax.jit(lambda: bt.learn_adaptive_ff(task, ctrl, cfg, 3))()
    np.testing.assert_allclose(np.asarray(theta)[[1, 3]], [6.0, 2.0], rtol=1e-3)
    light = bt.unseen_cases(1)["load_0kg"]
    base = float(rms(run_alone(light, ctrl).e)[0])
    adaptive = float(bt.evaluate_adaptive_ff(light, ctrl, cfg, theta, learn=True)[0]) / base
    frozen = float(bt.evaluate_adaptive_ff(light, ctrl, cfg, theta)[0]) / base
    exact = float(rms(bt.rollout_model(light, ctrl, "ff", light.plant.arm))[0]) / base
    assert adaptive < 1.5 * exact + 0.005 and adaptive < 0.1 < frozen


def test_a_tip_force_action_is_the_joint_torque_j_transpose_f():
    """With ``tip_force_action`` the action (a_n, a_t) [N] acts as the joint torque
    J^T (a_n n + a_t t), J from autodiff of the tip position (independent of the closed form)."""
    from armrl.sim.dynamics import tip_position
    from armrl.tasks import force_blocks as fb

    joint = bf.make_setup("none")
    tip = bf.make_setup("none", tip_force_action=True)
    state, _ = fb.reset(tip.task)
    arm = tip.task.task.plant.arm
    jac = jax.jacfwd(lambda q: tip_position(arm, q))(state.task.plant.q)
    a = jnp.array([0.7, -0.4])
    force = a[0] * state.reading.normal + a[1] * state.reading.tangent
    torque = jac.T @ force
    by_tip = fb.step(tip.task, state, a, 1)[0]
    by_joint = fb.step(joint.task, state, torque, 1)[0]
    np.testing.assert_allclose(by_tip.task.plant.dq, by_joint.task.plant.dq, rtol=1e-4, atol=1e-9)
    assert float(jnp.abs(by_tip.task.plant.dq).max()) > 0  # the action moved the arm


def test_annealing_counts_only_trials_within_the_anneal_force_error():
    """The damped base alone passes the 0.1 N test at 100 N/m (0.057 N), so with the default
    threshold the success average rises after one trial; with 0.01 N it stays at zero."""
    cfg_ = td.TDConfig(anneal_depth=0.9, null_control=False)
    averages = []
    for threshold in (bf.FORCE_OK_N, 0.01):
        setup = bf.make_setup("pid", learner=cfg_, max_trials=4, anneal_force_error=threshold)
        carry = bf.init_carry(setup, jax.random.key(0))
        carry = jax.jit(lambda c, s=setup: bf.train_chunk(s, c, s.trial_blocks))(carry)
        assert int(carry.trial) == 1 and bf.passes(carry.metrics[0])
        averages.append(float(carry.learner.success))
    assert averages[0] == pytest.approx(cfg_.anneal_rate) and averages[1] == 0.0


def test_the_asinh_force_rate_feature_is_asinh_of_the_linear_one():
    from armrl.tasks import force_blocks as fb

    linear = bf.make_setup("none", force_rate_scale=2.0)
    compressed = bf.make_setup("none", force_rate_scale=2.0, force_rate_asinh=True)
    state, _ = fb.reset(linear.task)
    torque = jnp.array([0.4, -0.2])
    _, f_lin, *_ = fb.step(linear.task, state, torque, 20)
    _, f_asinh, *_ = fb.step(compressed.task, state, torque, 20)
    assert 0.1 < abs(float(f_lin[7])) < 5.0  # the push changed F, inside the clip
    np.testing.assert_allclose(f_asinh[7], np.arcsinh(f_lin[7]), rtol=10 * RTOL)
    np.testing.assert_array_equal(f_asinh[:7], f_lin[:7])


def test_the_time_feature_decays_from_one_at_the_trial_start():
    """With ``time_feature`` = tau the 9th input is exp(-t / tau), t the time in the trial."""
    from armrl.tasks import force_blocks as fb

    tau = 0.25
    setup = bf.make_setup("pi", time_feature=tau)
    assert fb.n_features(tau) == 9 and fb.n_features() == fb.N_FEATURES == 8
    state, feats = fb.reset(setup.task)
    assert feats.shape == (9,) and float(feats[8]) == 1.0
    plain = bf.make_setup("pi")
    _, plain_feats = fb.reset(plain.task)
    for _ in range(3):
        state, feats, *_ = fb.step(setup.task, state, jnp.zeros(2), 20)
    np.testing.assert_allclose(feats[8], np.exp(-0.06 / tau), rtol=RTOL)
    # A learner over the 9 inputs trains through the run (the config sizes it).
    learner = td.TDConfig(n_inputs=9)
    carry = bf.init_carry(setup._replace(learner=learner), jax.random.key(0))
    assert carry.feats.shape == (9,) and plain_feats.shape == (8,)


def test_the_options_reach_the_run_through_the_cli(tmp_path):
    out = tmp_path / "options"
    args = ["force", "--config", str(CONFIGS / "force-hybrid-pi.toml")]
    args += ["--seeds", "1", "--set", "simulated_seconds=12", "--set", "task.stiffness=[100.0]"]
    args += ["--set", "null_control=false", "--set", "time_feature=0.25"]
    args += ["--set", "force_rate_asinh=true", "--set", "tip_force_action=true"]
    assert cli.main([*args, "--set", "anneal_force_error=0.03", "--out", str(out)]) == 0
    written = cfg.read_toml(out / "config.toml")
    assert written["time_feature"] == 0.25 and written["tip_force_action"] is True
    assert written["force_rate_asinh"] is True and written["anneal_force_error"] == 0.03
    row = json.loads((out / "summary.json").read_text())["stiffness"]["100"]["learner"]
    assert row["seeds"]["0"]["trials"] >= 1


def _acted(setup, key):
    """A trained-looking actor (random output weights) that has just acted on the reset."""
    from armrl.tasks import force_blocks as fb

    learner = td.init(setup.learner, jax.random.key(5))
    out_w, out_b = learner.actor[1]
    out_w = 0.5 * jax.random.normal(jax.random.key(6), out_w.shape, out_w.dtype)
    learner = learner._replace(actor=(learner.actor[0], (out_w, out_b)))
    state, feats = fb.reset(setup.task)
    action, learner = td.act(setup.learner, learner, feats, key)
    return state, feats, action, learner


def test_actor_substeps_recompute_the_mean_with_the_noise_held():
    """With ``actor_substeps`` = 2 a 10 ms block is two 5 ms ``fb.step`` calls, the second with
    mu(x at 5 ms) + (a - mu at the start); the cost is the mean over the 10 steps, and the
    eligibility is the gradient of -sum_i |a_i - mu(x_i)|^2 / (2 sigma) (eq. 4's direction)."""
    from armrl.tasks import force_blocks as fb

    setup = bf.make_setup("none", learner=td.TDConfig(), period=0.01, actor_substeps=2)
    state, feats, action, learner = _acted(setup, jax.random.key(1))
    got = bf._substep_block(setup, setup.task, learner, state, action, True)
    noise = action - learner.mu
    mid, x_mid, c1, *_ = fb.step(setup.task, state, action, 5)
    second = td.policy_mean(setup.learner, learner.actor, x_mid) + noise
    end, x_end, c2, failed, _ = fb.step(setup.task, mid, second, 5)
    np.testing.assert_allclose(got[0].task.plant.q, end.task.plant.q, rtol=RTOL)
    np.testing.assert_allclose(got[1], x_end, rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(got[2], (c1 + c2) / 2, rtol=RTOL)
    assert not bool(got[3]) and not bool(failed)
    assert float(jnp.abs(second - action).max()) > 1e-4  # the mean really changed

    def log_likelihood(actor):
        total = 0.0
        for x, a in ((feats, action), (x_mid, second)):
            mu = td.policy_mean(setup.learner, actor, x)
            total = total - jnp.sum((a - mu) ** 2 / (2 * learner.sigma))
        return total

    expected = jax.grad(log_likelihood)(learner.actor)
    for a, b in zip(jax.tree.leaves(got[5]), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_a_fixed_mean_over_actor_substeps_gives_the_physics_of_one_block():
    """With a zero actor the mean never changes, so two sub-steps give the physics, cost and
    block statistics of one 10 ms block."""
    from armrl.tasks import force_blocks as fb

    two = bf.make_setup("none", learner=td.TDConfig(), period=0.01, actor_substeps=2)
    learner = td.init(two.learner, jax.random.key(5))  # output weights zero: mu = 0
    state, feats = fb.reset(two.task)
    action, learner = td.act(two.learner, learner, feats, jax.random.key(3))
    got = bf._substep_block(two, two.task, learner, state, action, True)
    want = fb.step(two.task, state, action, 10)
    np.testing.assert_allclose(got[0].task.plant.q, want[0].task.plant.q, rtol=RTOL)
    np.testing.assert_allclose(got[2], want[2], rtol=RTOL)
    for name in ("abs_force_error", "abs_speed_error", "contact", "live_steps"):
        np.testing.assert_allclose(getattr(got[4], name), getattr(want[4], name), rtol=10 * RTOL)


def test_actor_substeps_must_divide_the_block():
    from armrl.errors import ConfigError

    with pytest.raises(ConfigError, match="actor_substeps"):
        bf.make_setup(period=0.01, actor_substeps=3)


def test_noise_hold_shares_one_exploration_draw_over_consecutive_blocks():
    """With ``noise_hold`` = 2 blocks 0 and 1 of a trial take the same standard normal draw
    (a - mu) / sigma, block 2 a new one; with 1 every block draws afresh."""

    def draws(hold):
        setup = bf.make_setup(learner=td.TDConfig(), period=0.01, max_trials=4, noise_hold=hold)
        carry = bf.init_carry(setup, jax.random.key(4))
        out = []
        for _ in range(3):
            carry = jax.jit(lambda c, s=setup: bf.train_chunk(s, c, 1))(carry)
            last = carry.learner
            out.append(np.asarray((last.action - last.mu) / last.sigma))
        assert int(carry.blocks_in_trial) == 3  # one trial throughout
        return out

    held, fresh = draws(2), draws(1)
    np.testing.assert_allclose(held[1], held[0], rtol=1e-5)
    assert np.abs(held[2] - held[1]).max() > 1e-3
    assert np.abs(fresh[1] - fresh[0]).max() > 1e-3
    np.testing.assert_allclose(held[0], fresh[0], rtol=1e-6)  # the first draw is the same


def _row(force_error: float, survival: float = 10.0) -> list[float]:
    """A metrics row (``armrl.train.blocks.trial_row``): a trial of ``survival`` s at mean
    |F - Fd| ``force_error``, |V - Vd| 0.1 cm/s, in contact throughout."""
    return [survival, force_error, 0.1, 1.0, 0.0]


def test_final_policy_best_keeps_the_passing_actor_with_the_least_force_error():
    from types import SimpleNamespace

    from armrl.experiments.force import kept_actors

    # two seeds, 100 trials each, snapshot slot s = the actor after trial 20 s; each actor a
    # single weight that names where it came from
    last = {"w": jnp.asarray([100.0, 200.0])}
    snapshots = {"w": jnp.asarray([[10.0 + s for s in range(6)], [20.0 + s for s in range(6)]])}
    carry = SimpleNamespace(
        trial=np.asarray([100, 100]), learner=SimpleNamespace(actor=last), snapshots=snapshots
    )
    setup = SimpleNamespace(snapshot_every=20, success=ft.SUCCESS)
    last_rows = np.asarray([_row(0.05), _row(0.5)])  # seed 1's last actor fails (0.5 N)
    windows = [
        # seed 0: slot 2 is better than the last actor, slot 3 better still but it fails
        # (survives 4 s), slots 4 and 5 tie with slot 2: the latest of the tie, slot 5, is kept
        ([2, 3, 4, 5], np.asarray([_row(0.02), _row(0.01, 4.0), _row(0.02), _row(0.02)])),
        ([3], np.asarray([_row(0.2)])),  # seed 1: nothing passes: the last actor is kept
    ]
    actor, kept = kept_actors(setup, carry, last_rows, windows, "best")
    assert np.asarray(actor["w"]).tolist() == [15.0, 200.0] and kept == [100, 100]
    windows[0] = ([2, 3], np.asarray([_row(0.02), _row(0.01, 4.0)]))
    actor, kept = kept_actors(setup, carry, last_rows, windows, "best")
    assert np.asarray(actor["w"]).tolist() == [12.0, 200.0] and kept == [40, 100]
    actor, kept = kept_actors(setup, carry, last_rows, windows, "last")
    assert actor is last and kept == [100, 100]


def test_final_policy_best_judges_and_writes_the_kept_actor(tmp_path):
    """The hybrid passes from its first trial, so every snapshot is a candidate: a run with
    ``final_policy=best`` keeps, per seed, an actor whose deterministic error is at most the
    last actor's, judges it as the summary's final run and writes it as the policy file's
    actor (the rest of the learner its last state). At 220 s (22 trials, one snapshot) seed
    0 keeps its snapshot after trial 20 and seed 1 its last actor: both paths run."""
    from armrl import policy
    from armrl.experiments import force

    overrides = ["seeds=2", "chunk_blocks=500", "max_trials=100", "null_control=false"]
    overrides += ["simulated_seconds=220", "final_policy=best", "task.stiffness=[100.0]"]
    config = cfg.load(cfg.ForceConfig, "force-hybrid-pid", overrides)
    carries = []
    force.run_force(tmp_path, config, False, lambda _, carry, *__: carries.append(carry))
    carry = carries[-1]
    setup = force.force_setup(config, 100.0)
    last = force._deterministic(setup, carry.learner.actor)
    summary = json.loads((tmp_path / "summary.json").read_text())
    seeds = summary["stiffness"]["100"]["learner"]["seeds"]
    kept_last = set()
    for i, seed in enumerate(("0", "1")):
        row, kept = seeds[seed], seeds[seed]["final_policy_trial"]
        kept_last.add(kept == row["trials"])
        if kept == row["trials"]:
            actor = jax.tree.map(lambda w, i=i: w[i], carry.learner.actor)
        else:
            actor = jax.tree.map(lambda s, i=i, k=kept: s[i, k // 20], carry.snapshots)
        loaded = policy.load(tmp_path / "policies" / "k100" / f"seed{seed}.policy")
        for got, want in zip(jax.tree.leaves(loaded.weights), jax.tree.leaves(actor), strict=True):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
        assert loaded.header["trained"]["final_policy"] == {"rule": "best", "trial": kept}
        err = row["final"]["mean_abs_force_error_N"]
        assert row["final"]["success"] and err <= float(last[i][1])
        assert (err < float(last[i][1])) == (kept != row["trials"])
    assert kept_last == {True, False}
