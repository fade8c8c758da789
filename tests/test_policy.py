"""Policy files: save / load round trips, the same bytes for the same weights, damaged files
refused, and a loaded policy's deterministic run equal to the training engine's."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import X64, perturbed_actor

from armrl import cli, policy
from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.experiments import force as ef
from armrl.experiments import paper_force as pf
from armrl.learn import srv, td
from armrl.tasks import force_tracking as ft
from armrl.train import blocks as bf
from armrl.train import evaluate as ev


def _td_policy(tmp_path, preset: str, overrides=(), seed=0):
    config = cfg.load(cfg.ForceConfig, preset, list(overrides))
    setup = ef.force_setup(config, config.task.stiffness[0])
    actor = perturbed_actor(td.init(setup.learner, jax.random.key(seed)).actor, seed)
    path = tmp_path / "p.policy"
    policy.save(path, ef.policy_header(config, setup, config.task.stiffness[0], seed), actor)
    return config, setup, actor, path


CASES = [
    ("force-td", ()),
    ("force-hybrid-pi", ()),
    ("force-hybrid-pid", ()),
    (
        "force-hybrid-pid",
        ("gain_action=true", "learner.torque_scale=[0.7, 2.8]", "base_gains.speed_ramp=0.02"),
    ),
    (
        "force-td",
        (
            "tip_force_action=true",
            "time_feature=2.0",
            "force_rate_asinh=true",
            "contact_frame=true",
            "learner.torque_scale=[2.0, 1.0]",
        ),
    ),
    (
        "force-td",
        (
            'task.desired_force={kind="steps", times=[0.0, 0.2, 0.4], values=[1.0, 1.3, 0.8]}',
            'task.desired_speed={kind="ramp", times=[0.0, 1.0], values=[5.0, 3.0]}',
            "set_point_lookahead=0.2",
        ),
    ),
    (
        "force-td",
        ("task.arm.m_load=0.5", "task.arm.b2=0.2", "task.radius=0.05", "task.q0_deg=[50.0, -45.0]"),
    ),
    (
        "force-hybrid-pi",
        (
            'task.desired_force={kind="sine", offset=1.0, amplitude=0.3, frequency=2.0}',
            "set_point_lookahead=0.1",
        ),
    ),
    (
        "force-td",
        (
            "speed_integral=true",
            "contact_frame=true",
            "tip_force_action=true",
            'task.desired_speed={kind="ramp", times=[0.0, 1.0], values=[3.0, 6.0]}',
            "learner.torque_scale=[2.0, 1.0]",
        ),
    ),
]


@pytest.mark.precision
@pytest.mark.parametrize(("preset", "overrides"), CASES)
def test_loaded_policy_runs_the_engines_deterministic_trial(tmp_path, preset, overrides):
    _, setup, actor, path = _td_policy(tmp_path, preset, overrides)
    engine_row = np.asarray(jax.jit(lambda a: bf.deterministic_trial(setup, a))(actor))
    loaded = policy.load(path)
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    # the header carries the whole task: the evaluated plant is the trained one
    assert task.plant.arm == setup.task.task.plant.arm
    np.testing.assert_allclose(task.q0, setup.task.task.q0)
    for a, b in zip(
        jax.tree.leaves(task.plant.surface),
        jax.tree.leaves(setup.task.task.plant.surface),
        strict=True,
    ):
        np.testing.assert_allclose(a, b, rtol=1e-6)
    row, _ = jax.jit(lambda w: ev.force_trial(loaded.spec, w, task, 10_000))(loaded.weights)
    row = np.asarray(row)
    assert engine_row[0] > 0.5, "a trial this short tests little"
    # The two loops sum the same steps in another order (per step here, per block there): equal
    # in float64; in float32 two programs round apart, and a 4 s trial amplifies it (2.3e-5 of
    # the mean |F - Fd| measured with the suite's unoptimised compile, conftest.FAST_COMPILE).
    np.testing.assert_allclose(row[:4], engine_row[:4], rtol=0 if X64 else 1e-4, atol=1e-6)
    assert row[4] == engine_row[4]


def test_act_keeps_the_state_of_the_pure_step(tmp_path):

    *_, path = _td_policy(tmp_path, "force-hybrid-pi")
    loaded = policy.load(path)
    task = ev.force_task(loaded.header, ev.task_config(loaded.header))
    state, _ = ft.reset(task)
    pure = loaded.init_state()
    for _ in range(12):  # two control blocks and a bit: the held action and its refresh
        obs = policy.ForceObservation.of_task(task, state)
        torque = loaded.act(obs)
        expected, pure = loaded.step(pure, obs)  # eager, not the jitted call act makes
        np.testing.assert_allclose(torque, np.asarray(expected), rtol=1e-9 if X64 else 1e-6)
        state, *_ = ft.step(task, state, jnp.asarray(torque))
    assert int(loaded._state[0].k) == 12
    loaded.reset()
    assert int(loaded._state[0].k) == 0


def test_the_same_weights_give_the_same_bytes_and_round_trip(tmp_path):
    config, setup, actor, path = _td_policy(tmp_path, "force-td")
    again = tmp_path / "again.policy"
    policy.save(again, ef.policy_header(config, setup, config.task.stiffness[0], 0), actor)
    assert path.read_bytes() == again.read_bytes()
    loaded = policy.load(path)
    jax.tree.map(np.testing.assert_array_equal, loaded.weights, actor)
    assert loaded.kind == "td-force" and loaded.spec.period_steps == setup.period_steps
    assert loaded.header["task"]["stiffness"] == 100.0
    assert set(loaded.header["observation"]) == set(policy.ForceObservation._fields)


def test_srv_policy_runs_the_paper_learners_mean_action(tmp_path):
    config = cfg.load(cfg.ForceTrackingConfig, "paper-force")
    task, learner, _ = pf.build_section4(config)
    state = srv.init(learner, jax.random.key(3))
    path = policy.save(tmp_path / "s.policy", pf.policy_header(config, learner, 3), state.actor)
    loaded = policy.load(path)
    jax.tree.map(np.testing.assert_array_equal, loaded.weights, state.actor)
    steps = 2000
    row, _ = jax.jit(lambda w: ev.force_trial(loaded.spec, w, task, steps))(loaded.weights)

    def body(c, _):  # the learner's own deterministic act, stepped on the task
        s, done, n, err = c
        action = srv.act_deterministic(learner, state, s_obs(s))
        s2, _, _, failed, info = ft.step(task, s, action)
        live = ~done
        return (
            jax.tree.map(lambda a, b: jnp.where(live, a, b), s2, s),
            done | failed,
            n + live,
            err + jnp.where(live, jnp.abs(task.desired_force - info.force), 0.0),
        ), None

    def s_obs(s):
        return ft.observation(task, s)

    start, _ = ft.reset(task)
    (_, _, n, err), _ = jax.lax.scan(body, (start, False, 0, 0.0), None, length=steps)
    np.testing.assert_allclose(float(row[0]), float(n) * 1e-3, rtol=1e-6)
    np.testing.assert_allclose(float(row[1]), float(err) / float(n), rtol=1e-5)


@pytest.mark.parametrize("damage", ["truncate", "flip", "magic", "missing", "header"])
def test_damaged_policy_files_are_one_line_errors(tmp_path, damage, capsys):
    _, _, _, path = _td_policy(tmp_path, "force-td")
    raw = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(raw[: len(raw) - 40])
    elif damage == "flip":
        path.write_bytes(raw[:-5] + bytes([raw[-5] ^ 0xFF]) + raw[-4:])
    elif damage == "magic":
        path.write_bytes(b"PK" + raw[2:])
    elif damage == "header":
        path.write_bytes(raw.replace(b'"kind"', b'"kinx"'))
    else:
        path.unlink()
    with pytest.raises(ConfigError) as info:
        policy.load(path)
    assert str(info.value).startswith("policy:") and "\n" not in str(info.value)
    run = tmp_path / "run"
    (run / "policies" / "k100").mkdir(parents=True)
    if path.exists():
        (run / "policies" / "k100" / "seed0.policy").write_bytes(path.read_bytes())
    capsys.readouterr()
    assert cli.main(["evaluate", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armrl: error:") and err.count("\n") == 1


@pytest.mark.parametrize("experiment", [1, 2])
def test_tracking_presets_leave_policies_that_rerun_their_numbers(tmp_path, experiment):
    """Smoke run of each tracking preset (tiny settings); every learner's policies rerun its
    figures."""
    run = tmp_path / f"exp{experiment}"
    args = ["train", "--config", f"tracking-exp{experiment}", "--seeds", "2"]
    args += ["--set", "iterations=3"]
    if experiment == 2:  # the suite stays fast: experiment 1 runs every learner
        args += ["--set", 'methods=["pid_x2", "fel", "fel_ilc", "td", "ct_exact"]']
    assert cli.main([*args, "--out", str(run)]) == 0
    summary = json.loads((run / "summary.json").read_text())
    methods = summary["methods"]
    if experiment == 1:  # the preset runs every method
        preset = cfg.load(cfg.TrackingConfig, "tracking-exp1")
        assert set(preset.methods) <= set(methods)
        assert methods["ilc"]["ratio"][0]["mean"] < 1.0  # three ILC runs already help
    # Doubling the gains beats the controller alone; the exact model nearly removes the error.
    assert methods["pid_x2"]["ratio"][0]["mean"] < 1.0
    assert methods["ct_exact"]["ratio"][0]["mean"] < 0.1
    assert methods["td"]["finite_weights"] == 2
    assert (run / "learning_curves_joint1.png").read_bytes()[:4] == b"\x89PNG"
    assert cli.main(["evaluate", str(run)]) == 0
    evaluation = json.loads((run / "evaluations" / "trained.json").read_text())
    learners = {"ilc", "fel", "fel_ilc", "fel_model", "fel_model_ilc", "adaptive_ff", "td"}
    if experiment == 2:
        learners = {"fel", "fel_ilc", "td"}
    assert set(evaluation["groups"]) == learners
    for name, block in evaluation["groups"].items():
        method = summary["methods"][name]
        expected = method["ratio_per_seed"]
        if name == "adaptive_ff":  # the file holds the estimate frozen
            expected = [method["ratio_frozen"]]
        for i, seed in enumerate(sorted(block["seeds"])):
            got = block["seeds"][seed]["ratio"]
            want = expected[min(i, len(expected) - 1)]  # deterministic learners: one row
            # The tables (regressor, FEL inputs) are computed outside the training's compiled
            # rollout, so their last float32 bits may differ; errors of 1% of the
            # controller's (adaptive_ff) amplify them to 7e-6 of the controller's error
            # (8e-4 of the ratio), hence the absolute term in float32.
            tol = {"rtol": 1e-9} if X64 else {"rtol": 1e-4, "atol": 5e-5}
            np.testing.assert_allclose(got, want, err_msg=name, **tol)
        path = run / "policies" / name / "seed0.policy"
        loaded = policy.load(path)
        assert policy.to_bytes(loaded.header, loaded.arrays) == path.read_bytes()
    if experiment == 1:
        assert cli.main(["evaluate", str(run), "--set", "case=reversed_move"]) == 0
        other = json.loads((run / "evaluations" / "case-reversed_move.json").read_text())
        assert "trained trajectory only" in other["groups"]["ilc"]["note"]
        assert "note" not in other["groups"]["fel"]
        assert cli.main(["evaluate", str(run), "--set", "case=nowhere"]) == 2
        args = ["animate", str(run), "--group", "fel", "--set", "case=reversed_move"]
        assert cli.main([*args, "--seconds", "0.2", "--fps", "10"]) == 0
        gif = run / "fel_seed0_case-reversed_move.gif"
        assert gif.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("model", [cfg.OneLinkConfig, cfg.TwoLinkConfig])
def test_paper_compensator_policies_rerun_the_learned_compensator(tmp_path, model):
    """The Fig. 8 compensator's policy equals the engine's deterministic run of the learned
    agent with the controller started from zero (the engine's own runs carry the PID state of
    the previous run into the next; a deployed controller starts at rest)."""
    from armrl.experiments import paper_tracking as pt
    from armrl.tasks.trajectory_tracking import rms
    from armrl.train import srv_tracking as st

    config = cfg.load(model, None, ["seeds=2", "iterations=2"])
    task, _, ctrl, comp = st.build_section5(config)
    agent = st.fig8_agent(ctrl, task, comp)
    keys = jax.vmap(jax.random.key)(jnp.arange(2, dtype=jnp.uint32))
    res = jax.jit(jax.vmap(lambda k: st.learn(task, agent, k, 2)))(keys)
    fresh = agent.init(jax.random.key(0))
    pt.write_policies(tmp_path, config, (model is cfg.TwoLinkConfig and 2) or 1, task, ctrl, comp,
                      {"learner": (res,)})  # fmt: skip
    block = ev.evaluate_run(tmp_path)["groups"]["srv"]
    for i in range(2):
        learned = jax.tree.map(lambda x, i=i: x[i], res.final)
        start = fresh._replace(learner=learned.learner)
        _, trace = st.run_iteration(task, agent, start, jax.random.key(0), False)
        want = np.asarray(rms(trace.e))
        got = block["seeds"][str(i)]["rms_error_deg"]
        np.testing.assert_allclose(got, want, rtol=1e-9 if X64 else 1e-4)


def test_paper_runs_write_compensator_policies(tmp_path):
    run = tmp_path / "one"
    # 2 seeds x 2 iterations: the shape of the other one-link tests (one compiled learner)
    assert cli.main(["one-link", "--seeds", "2", "--iterations", "2", "--out", str(run)]) == 0
    loaded = policy.load(run / "policies" / "srv" / "seed0.policy")
    assert loaded.spec.compensator == "srv" and loaded.header["task"]["config"]["load"] == 3.0
