"""The TD compensator on the task-space controller of an arm from a file: the block task on
``armrl.sim.arm_plant`` through the plant interface, inputs in the contact frame, a tip-force
action; its presets, policy headers (the arm file and its sha256) and the refusal of another
arm file."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from armrl import config
from armrl.config import reading
from armrl.errors import ConfigError
from armrl.tasks import force_features as ff
from armrl.tasks import force_tracking as ft

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
ARMS = ROOT / "configs" / "arms"
PLANAR3_Q0_DEG = list(np.degrees([0.3, 0.6, 0.6]))  #: tests/controllers/test_task_space.py's


def planar3_task(**changes):
    data = {
        "surface": "line",
        "stiffness": 5000.0,
        "desired_force": 10.0,
        "desired_speed": 5.0,
        "arm": {"model": str(ARMS / "planar3.xml"), "tip": "tip", "q0_deg": PLANAR3_Q0_DEG},
    } | changes
    return reading.load_dict(config.ForceTask, data)


def test_contact_frame_inputs_replace_the_joints():
    planar = ff.names()
    assert planar[:6] == ("force_error", "speed_error", "q1", "q2", "dq1", "dq2")
    names = ff.names(ff.FeatureOptions(contact_frame=True))
    assert names == (
        "force_error",
        "speed_error",
        "normal_velocity",
        "force_error_integral",
        "force_rate",
    )
    m = ff.Measurements(2.0, 5.0, 1.5, 0.04, None, None, None, 0.1, 3.0, 0.0, normal_velocity=-2e-3)
    x = ff.features(np, m, ff.FeatureOptions(contact_frame=True))
    # eF = 0.5 N; (5 - 4) / 5; 100 v_n [cm/s]; ∫eF / 0.5; dF/dt / 20
    np.testing.assert_allclose(x, [0.5, 0.2, -0.2, 0.2, 0.15], rtol=1e-12)


def test_success_scales_with_the_set_points():
    assert ft.SUCCESS == ft.SuccessCriterion()  # the paper's 0.1 N and 0.5 cm/s
    c = ft.success_for(10.0, -4.0)
    assert (c.force_error, c.speed_error) == (pytest.approx(1.0), pytest.approx(0.4))
    assert c.passes(10.0, 0.99, 0.39) and not c.passes(10.0, 1.01, 0.1)


@pytest.mark.parametrize("name, joints", [("force-hybrid-ur5e", 6), ("force-hybrid-panda", 7)])
def test_presets_build_the_task_space_hybrid(name, joints, monkeypatch):
    from armrl.control import task_space as ts
    from armrl.experiments import force
    from armrl.sim import arm_plant

    monkeypatch.chdir(ROOT)  # the presets name configs/arms/ from the repository root
    cfg = config.load_any(config.preset_path(name))
    setup = force.force_setup(cfg, cfg.task.stiffness[0])
    assert setup.plant is arm_plant.INTERFACE
    assert isinstance(setup.task.base, ts.TaskSpaceParams)
    assert setup.task.tip_force_action and setup.task.contact_frame
    assert setup.task.task.plant.arm.dof == joints
    assert setup.learner.n_inputs == 6  # the five contact-frame inputs and the time
    fd, vd = cfg.task.desired_force, cfg.task.desired_speed
    assert setup.success == ft.success_for(fd, vd)


def test_file_arm_refuses_planar_only_options():
    from armrl.train import blocks as bf

    task = planar3_task().file_arm_params()
    with pytest.raises(ConfigError) as err:
        bf.make_setup("pd", task)
    assert err.value.field == "base"
    with pytest.raises(ConfigError) as err:
        bf.make_setup("pid", task, stiffness_range=(1e3, 1e4))
    assert err.value.field == "train_stiffness_range"


def test_a_policy_refuses_another_arm_file(tmp_path):
    from armrl.policy.header import check_file_arm, file_arm_to_json

    ur5e = str(ARMS / "ur5e.xml")
    trained = file_arm_to_json(ur5e, "flange", 6)
    check_file_arm(trained, ur5e, 6)  # the same file
    edited = tmp_path / "ur5e.xml"
    edited.write_text((ARMS / "ur5e.xml").read_text() + "\n<!-- edited -->\n")
    cases = [(str(edited), 6, "sha256"), (str(ARMS / "panda.xml"), 7, "7 joints"), (None, None, "")]
    for model, joints, words in cases:
        with pytest.raises(ConfigError) as err:
            check_file_arm(trained, model, joints)
        assert err.value.field == "task.arm.model" and "\n" not in str(err.value)
        assert words in str(err.value)
        # the option of `armrl evaluate` (the same check refuses `armrl animate`, which has none)
        assert ("armrl evaluate RUN --other-arm" in str(err.value)) == (model is not None)
    with pytest.raises(ConfigError):  # a paper-arm policy on a file arm
        check_file_arm({"l1": 0.4}, ur5e, 6)
    # --other-arm: any arm file (the inputs and action are in the contact frame), never the
    # paper arm, whose policies read its joints
    check_file_arm(trained, str(ARMS / "panda.xml"), 7, other_arm=True)
    check_file_arm(trained, str(edited), 6, other_arm=True)
    with pytest.raises(ConfigError) as err:
        check_file_arm(trained, None, None, other_arm=True)
    assert err.value.field == "task.arm.model"
    with pytest.raises(ConfigError) as err:
        check_file_arm({"l1": 0.4}, None, None, other_arm=True)
    assert err.value.field == "--other-arm"


@pytest.mark.parametrize(
    "override, field",
    [
        ("task.arm.model=nope.xml", "task.arm.model"),
        ("arm.model=nope.xml", "arm.model"),
        ("task.arm.tip=nosuch", "task.arm.tip"),
        ("task.arm.q0_deg=[0, 0]", "task.arm.q0_deg"),
        ("task.arm.tip=link1", "task.arm.tip"),  # a body in the middle of the chain
    ],
)
def test_evaluate_names_an_arm_field_as_its_set_wrote_it(override, field):
    """``armrl evaluate RUN --set task.arm.model=...`` on a file arm's run: the refusal names
    ``task.arm.model``, as written (``armrl.train.evaluate.task_config``)."""
    from armrl.train.evaluate import task_config

    with pytest.raises(ConfigError) as err:
        task_config({"task": planar3_task().model_dump()}, [override])
    assert err.value.field == field, str(err.value)
    assert err.value.value == reading.parse_value(override.partition("=")[2])


def test_planar3_preset_learns_alone_on_the_servo_layer(monkeypatch):
    """``force-td-planar3``: no force or speed loop under the learner (base none: the servo
    layer ``ServoParams``), the contact-frame inputs with the start-up time, the tip force as
    its action, and force-td's criterion (Fd 1 N, Vd 5 cm/s: 0.1 N and 0.5 cm/s)."""
    from armrl.control import task_space as ts
    from armrl.experiments import force

    cfg = config.load_any("force-td-planar3")
    setup = force.force_setup(cfg, cfg.task.stiffness[0])
    assert type(setup.task.base) is ts.ServoParams
    assert setup.task.tip_force_action and setup.task.contact_frame
    assert setup.learner.n_inputs == 6
    assert setup.success == ft.success_for(1.0, 5.0) == ft.SUCCESS


@pytest.mark.slow
def test_zero_compensator_is_the_task_space_controller_alone():
    """The block task's physics steps with a zero tip-force action give the closed loop of
    ``control.task_space_loop.trial`` (an independent loop over the same plant and controller)
    step for step."""
    import jax
    import jax.numpy as jnp

    from armrl.control import task_space_loop as loop
    from armrl.tasks import force_blocks as fb
    from armrl.train import blocks as bf

    task = planar3_task()
    setup = bf.make_setup("pid", task.file_arm_params(), period=0.02)
    state, _ = fb.reset(setup.task, setup.plant)

    def run(state):
        def body(s, _):
            s, _, _, _, info = fb.step(setup.task, s, jnp.zeros(2), 20, setup.plant)
            return s, info.force

        return jax.lax.scan(body, state, None, length=10)[1]

    forces = jax.jit(run)(state)
    plant, q0, _ = loop.from_task(task)
    trace = jax.jit(lambda: loop.trial(setup.task.base, plant, q0, 200))()
    np.testing.assert_allclose(forces, trace.force[19::20], rtol=1e-5)


@pytest.mark.slow
def test_tiny_ur5e_run_evaluates_and_refuses_another_arm(tmp_path, monkeypatch, capsys):
    from armrl import cli
    from armrl import policy as pol

    monkeypatch.chdir(ROOT)
    out = tmp_path / "run"
    tiny = ["seeds=1", "simulated_seconds=0.2", "max_trials=2", "null_control=false"]
    args = ["train", "--config", "force-hybrid-ur5e", "--out", str(out)]
    assert cli.main([*args, *[a for t in tiny for a in ("--set", t)]]) == 0
    header = pol.load(out / "policies" / "k5000" / "seed0.policy").header
    assert header["arm"]["model"] == "ur5e.xml" and header["arm"]["joints"] == 6  # shipped
    digest = __import__("hashlib").sha256((ARMS / "ur5e.xml").read_bytes()).hexdigest()
    assert header["arm"]["sha256"] == digest
    capsys.readouterr()
    assert cli.main(["evaluate", str(out)]) == 0
    result = json.loads(next((out / "evaluations").glob("*.json")).read_text())
    block = result["groups"]["k5000"]
    row = block["seeds"]["0"]
    assert math.isfinite(row["mean_abs_force_error_N"])
    assert block["conventional_controller"]["survival_s"] == pytest.approx(10.0)
    edited = tmp_path / "ur5e.xml"
    shutil.copy(ARMS / "ur5e.xml", edited)
    edited.write_text(edited.read_text() + "\n<!-- edited -->\n")
    capsys.readouterr()
    assert cli.main(["evaluate", str(out), "--set", f"task.arm.model={edited}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sha256" in err[0], err
    panda = ["task.arm.model=panda.xml", "task.arm.q0_deg=[-90, -45, 0, -135, 0, 90, 45]"]
    other = ["evaluate", str(out), "--other-arm", "--name", "panda"]
    assert cli.main([*other, *[a for t in panda for a in ("--set", t)]]) == 0
    result = json.loads((out / "evaluations" / "panda.json").read_text())
    assert result["other_arm"] and result["groups"]["k5000"]["trained_arm"]["joints"] == 6
    assert result["groups"]["k5000"]["task"]["arm"]["model"] == "panda.xml"


@pytest.mark.slow
def test_mujoco_on_the_same_file_agrees_with_armrl():
    """A compensator with random weights on planar3, its 10 s deterministic trial in armrl's
    engine and in MuJoCo on the same file (``armrl.mujoco.arm.policy_trial``, an independent
    host loop over MuJoCo's dynamics): the same survival and end, errors within 2%, and both
    differ from the controller alone (the compensator acts in both)."""
    import jax
    import jax.numpy as jnp

    from armrl.learn import td
    from armrl.mujoco import evaluate as mj_evaluate
    from armrl.train import blocks as bf

    task = planar3_task()
    setup = bf.make_setup("pid", task.file_arm_params(), td.TDConfig(n_inputs=5))
    hidden, out = td.init(setup.learner, jax.random.key(3)).actor
    w = 0.2 * jax.random.normal(jax.random.key(4), out[0].shape)
    actor = (hidden, (w, out[1] + 0.1))
    alone = td.init(setup.learner, jax.random.key(0)).actor
    judge = jax.jit(lambda a: bf.deterministic_trial(setup, a))
    ours, base = np.asarray(judge(actor)), np.asarray(judge(alone))
    theirs = mj_evaluate.file_arm_trial(setup, actor, task)
    # planar3 leaves its reach along the line at about 3.7 s (r = 1) under both, as alone
    assert theirs[0] == pytest.approx(ours[0], abs=2e-3) and theirs[4] == ours[4]
    np.testing.assert_allclose(theirs[1:3], ours[1:3], rtol=0.02)
    assert abs(ours[1] - base[1]) > 0.2 * base[1] or abs(ours[2] - base[2]) > 0.2 * base[2]
    assert jnp.all(jnp.isfinite(jnp.asarray(ours)))


def _planar3_run(run):
    """A run folder holding one force-td-planar3 policy (fresh weights) at k = 100 N/m: the
    policy file's path."""
    import jax

    from armrl import policy as pol
    from armrl.experiments import force
    from armrl.learn import td

    cfg = config.load_any("force-td-planar3")
    setup = force.force_setup(cfg, 100.0)
    actor = td.init(setup.learner, jax.random.key(0)).actor
    path = run / "policies" / "k100" / "seed0.policy"
    path.parent.mkdir(parents=True)
    return pol.save(path, force.policy_header(cfg, setup, 100.0, 0), actor)


def test_suites_refuse_a_file_arms_policies(tmp_path):
    """A suite draws the paper arm's tasks: a run of an arm file's policies gets one line
    naming ``--suite`` and the arm file, before any task is judged."""
    from armrl import jobs
    from armrl import policy as pol

    path = _planar3_run(tmp_path / "run")
    with pytest.raises(ConfigError) as err:
        jobs.evaluate_suite(tmp_path / "run", "general", [], None, "armrl")
    assert err.value.field == "--suite" and "planar3.xml" in str(err.value)
    # nor does the planar per-step rule of armrl.policy.load's policy run on it
    loaded = pol.load(path)
    for call in (loaded.init_state, loaded.reset):
        with pytest.raises(ConfigError) as err:
            call()
        assert err.value.field == "policy" and "armrl.policy.file_arm" in str(err.value)


def test_mujoco_surface_settings_are_refused_for_a_file_arms_policies(tmp_path):
    """``--plant mujoco --set mujoco.friction=...`` on a run of an arm file's policies: its
    MuJoCo trial takes no ``mujoco.*`` surface model (``armrl.mujoco.evaluate.file_arm_trial``),
    so the setting is one line naming it, before any trial, in place of silently ignored."""
    from armrl import jobs

    _planar3_run(tmp_path / "run")
    with pytest.raises(ConfigError) as err:
        jobs.evaluate(tmp_path / "run", ["mujoco.friction=0.2"], None, "mujoco")
    assert (err.value.field, err.value.value) == ("mujoco.friction", "0.2")
    assert not (tmp_path / "run" / "evaluations").exists()
