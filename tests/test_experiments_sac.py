"""`armrl train --config force-sac` end to end at a tiny budget: the run's files, its policies
loading and acting deterministically as the engine judged them, a bad field, and resume after
a real SIGKILL."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from compiled_runs import (
    assert_a_bad_field_exits_2_naming_it,
    assert_the_contact_frame_options_run,
    assert_the_null_control_has_its_own_rows,
    assert_the_saved_policies_run_as_the_engine_judged,
)
from conftest import assert_a_killed_run_resumes

from armrl import cli, policy
from armrl.policy import ForceObservation

#: 2 seeds, 2 env copies: 0.04 s of simulated time per iteration per seed.
TINY = [
    "train", "--config", "force-sac",
    "--set", "seeds=2",
    "--set", "learner.num_envs=2",
    "--set", "learner.hidden=[16]",
    "--set", "learner.batch_size=32",
    "--set", "learner.learning_starts=20",
    "--set", "max_trials=60",
    "--set", "unseen_stiffness=[300.0]",
]  # fmt: skip


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sac") / "run"
    args = [*TINY, "--set", "simulated_seconds=4", "--set", "chunk_iterations=50"]
    assert cli.main([*args, "--out", str(out)]) == 0
    return out


def _observation(k: int) -> ForceObservation:
    s = 0.01 * k
    return ForceObservation(
        np.array([0.8 + s, -0.7]), np.array([0.1, -s]), np.asarray(0.9 + s), np.asarray(0.05),
        np.asarray(0.0), np.array([1.0, 0.0]), np.array([0.0, 1.0]),
    )  # fmt: skip


def test_a_tiny_run_writes_its_summary_and_policies_that_act_deterministically(tiny_run):
    summary = json.loads((tiny_run / "summary.json").read_text())
    assert summary["experiment"] == "force-sac"
    entry = summary["stiffness"]["100"]["learner"]
    assert sorted(entry["seeds"]) == ["0", "1"]
    for row in entry["seeds"].values():
        assert row["env_steps"] == 100 * 2  # 4 s / 0.04 s per iteration
        assert row["trials"] == len(row["survival_s"]) > 0
        assert row["finite_weights"]
        assert set(row["final"]) >= {"mean_abs_force_error_N", "success"}
    assert set(entry["criteria"]) >= {"seeds_with_success", "final_pass", "final_force_error_N"}
    assert len(entry["unseen_stiffness"]["300"]) == 2
    torques = []
    for seed in (0, 1):
        p = policy.load(tiny_run / "policies" / "k100" / f"seed{seed}.policy")
        assert p.kind == "sac-force" and p.header["trained"]["seed"] == seed
        assert p.header["learner"]["buffer_size"] == 200  # capped at the budget's transitions
        runs = []
        for _ in range(2):  # the same observations, the same torques, run after run
            p.reset()
            runs.append(np.stack([p.act(_observation(k)) for k in range(25)]))
        np.testing.assert_array_equal(runs[0], runs[1])
        assert np.all(np.abs(runs[0]) <= np.array([1.0, 0.5]))  # within torque_scale [N·m]
        torques.append(runs[0])
    assert not np.array_equal(*torques)  # two seeds, two policies
    assert (tiny_run / "force_error_per_trial.png").is_file()


@pytest.mark.precision
def test_a_saved_policys_deterministic_run_is_the_engines(tiny_run):
    assert_the_saved_policies_run_as_the_engine_judged(tiny_run)


@pytest.mark.parametrize(
    "override, field",
    [
        ("learner.tau=0", "learner.tau"),
        ("learner.gamma=1.0", "learner.gamma"),
        ("learner.batch_size=0", "learner.batch_size"),
        ("learner.gradient_steps=0", "learner.gradient_steps"),
        ("learner.alpha_init=-1", "learner.alpha_init"),
        ("learner.hidden=[]", "learner.hidden"),
        ("chunk_iterations=0", "chunk_iterations"),
    ],
)
def test_a_bad_sac_field_exits_2_naming_it(tmp_path, capsys, override, field):
    assert_a_bad_field_exits_2_naming_it(tmp_path, capsys, "force-sac", override, field)


def test_a_killed_run_resumes_to_the_same_summary_and_policy_bytes(tmp_path):
    args = [*TINY, "--set", "simulated_seconds=6", "--set", "chunk_iterations=5"]  # 30 chunks
    assert_a_killed_run_resumes(tmp_path, args, "k100-sac.ckpt", 150)


def test_the_null_control_writes_its_own_rows_beside_the_learners(tiny_run, tmp_path):
    """``null_control=true``: its own rows (its actor's steps with random signs, per gradient
    step)."""
    args = [*TINY, "--set", "simulated_seconds=4", "--set", "chunk_iterations=50"]
    out = tmp_path / "null"
    assert_the_null_control_has_its_own_rows(tiny_run, args, out, "k100-sac-null_control.ckpt")


def test_a_saved_policy_evaluates_in_mujoco_as_in_armrl(tiny_run):
    """`armrl evaluate RUN --plant mujoco`: MuJoCo's contact model (an independent simulator of
    the same arm and surface) runs each seed's policy close to the engine's final run, within
    the tolerance of the td-force check (tests/mujoco/test_mujoco_env.py)."""
    pytest.importorskip("mujoco")
    assert cli.main(["evaluate", str(tiny_run), "--plant", "mujoco"]) == 0
    evaluation = json.loads((tiny_run / "evaluations" / "trained-mujoco.json").read_text())
    assert evaluation["plant"] == "mujoco"
    summary = json.loads((tiny_run / "summary.json").read_text())
    for seed, row in summary["stiffness"]["100"]["learner"]["seeds"].items():
        final, got = row["final"], evaluation["groups"]["k100"]["seeds"][seed]
        assert abs(got["survival_s"] - final["survival_s"]) <= 0.1 * final["survival_s"] + 0.05
        assert abs(got["mean_abs_force_error_N"] - final["mean_abs_force_error_N"]) < 0.03


def test_a_saved_policy_animates(tiny_run):
    """`armrl animate RUN`: seed 0's policy on its trained task, drawn to a GIF."""
    assert cli.main(["animate", str(tiny_run), "--fps", "10", "--seconds", "1"]) == 0
    gif = tiny_run / "seed0_trained.gif"
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_a_sweep_of_force_sac_runs_its_trials_and_writes_the_best(tmp_path):
    """`armrl sweep --config force-sac`: two tiny trials over the learning rate, each an
    ordinary run with its policies, ranked by the median simulated seconds to the first
    success (a number on every run); best.toml holds the best trial's values."""
    optuna = pytest.importorskip("optuna")
    from armrl.config import load_any
    from armrl.tune.sweep import run_sweep

    space = tmp_path / "space.toml"
    space.write_text(
        '[objective]\nmetric = "median_simulated_s_to_first_success"\ndirection = "minimize"\n'
        '[params]\n"learner.learning_rate" = { low = 1e-4, high = 1e-3, log = true }\n'
    )
    out = tmp_path / "sweep"
    sets = TINY[4::2]  # the values of TINY's --set flags
    sets += ["simulated_seconds=4", "chunk_iterations=50", "unseen_stiffness=[]"]
    stats = run_sweep("force-sac", space, 2, "tiny", None, out, sets, progress=False)
    assert stats["trials_run_here"] == [0, 1]
    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{out / 'study.db'}")
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == 2
    for trial in complete:
        folder = Path(trial.user_attrs["folder"])
        summary = json.loads((folder / "summary.json").read_text())
        crit = summary["stiffness"]["100"]["learner"]["criteria"]
        assert trial.value == crit["median_simulated_s_to_first_success"]
        assert sorted(p.name for p in (folder / "policies" / "k100").iterdir()) == [
            "seed0.policy", "seed1.policy"]  # fmt: skip
    best = load_any(out / "best.toml")
    assert best.family == "force-sac"
    assert best.learner.learning_rate == study.best_params["learner.learning_rate"]


@pytest.mark.precision
def test_contact_frame_inputs_and_tip_force_actions_run_as_the_engine_judged(tmp_path):
    """eF, eV, v.n, ∫eF, ∫eV (``speed_integral``) and dF/dt: 6 inputs."""
    tiny = [*TINY, "--set", "simulated_seconds=1.0"]
    assert_the_contact_frame_options_run(tmp_path, tiny, {"speed_integral": True}, 6)
