"""``armrl sweep`` on a config of an arm from a file (``force-hybrid-ur5e``): each trial an
ordinary run on the UR5e, best.toml naming the arm file, the report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from armrl import cli, policy
from armrl.policy.header import file_sha256

optuna = pytest.importorskip("optuna")
pytest.importorskip("mujoco")  # MuJoCo's compiler reads the arm file

#: The trials differ in their budget only (2 or 4 s: one or two chunks of 100 blocks of 20 ms),
#: so they share one compiled chunk; the objective is the hybrid's cut in force error.
SPACE = """
[objective]
metric = "force_error_cut"
direction = "maximize"
[params]
"simulated_seconds" = { choices = [2.0, 4.0] }
"""
TINY = ["seeds=1", "simulated_seconds=2", "chunk_blocks=100", "null_control=false"]


@pytest.mark.slow
def test_a_sweep_of_the_ur5e_hybrid_runs_its_trials_and_writes_best_toml(tmp_path):
    from armrl.config import load_any

    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    out = tmp_path / "sweep"
    sets = [word for value in TINY for word in ("--set", value)]
    args = ["sweep", "--config", "force-hybrid-ur5e", "--space", str(space), "--trials", "2"]
    assert cli.main([*args, "--study", "ur5e", "--quiet", *sets, "--out", str(out)]) == 0
    study = optuna.load_study(study_name="ur5e", storage=f"sqlite:///{out / 'study.db'}")
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == 2
    for trial in complete:  # each trial an ordinary run on the arm file, its policy naming it
        folder = Path(trial.user_attrs["folder"])
        summary = json.loads((folder / "summary.json").read_text())
        assert list(summary["stiffness"]) == ["5000"]
        arm = policy.load(folder / "policies" / "k5000" / "seed0.policy").header["arm"]
        assert (arm["model"], arm["sha256"]) == ("ur5e.xml", file_sha256("ur5e.xml"))
    best = load_any(out / "best.toml")
    assert best.simulated_seconds == study.best_params["simulated_seconds"]
    assert (best.task.arm.model, best.task.arm.tip) == ("ur5e.xml", "flange")
    assert study.best_value == max(t.value for t in complete)
    report = (out / "report" / "README.md").read_text()
    assert report.count("armrl train --config force-hybrid-ur5e") == 2
