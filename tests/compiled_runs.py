"""Checks every learner trained inside one compiled program (``armrl.train.compiled``: PPO,
SAC) must pass on a tiny run through the CLI; the learners' test modules call them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from conftest import strip_timings

from armrl import cli, policy


def assert_the_saved_policies_run_as_the_engine_judged(run: Path) -> None:
    """`armrl evaluate RUN`: each seed's policy file, run deterministically on the trained
    task, gives the engine's final run (the summary's ``final``) to float32 rounding."""
    assert cli.main(["evaluate", str(run)]) == 0
    evaluation = json.loads((run / "evaluations" / "trained.json").read_text())
    summary = json.loads((run / "summary.json").read_text())
    for seed, row in summary["stiffness"]["100"]["learner"]["seeds"].items():
        got = evaluation["groups"]["k100"]["seeds"][seed]
        for key in ("survival_s", "mean_abs_force_error_N", "mean_abs_velocity_error_cm_s"):
            np.testing.assert_allclose(got[key], row["final"][key], rtol=1e-5, atol=1e-6)
        assert got["pass"] == row["final"]["success"]


def assert_the_contact_frame_options_run(
    tmp_path: Path, tiny: list[str], features: dict, n_inputs: int
) -> None:
    """A tiny compiled run (``tiny``, the learner's own args) with contact-frame inputs, a
    tip-force action of (3, 1) N and the input options ``features`` (field: value): the policy
    header records each, names a tip-force action, the first layer has ``n_inputs`` inputs
    (``armrl.tasks.force_features``), and the saved policies run as the engine judged them."""
    out = tmp_path / "run"
    sets = {"contact_frame": True, "tip_force_action": True, **features}
    args = [*tiny, "--set", "learner.torque_scale=[3.0, 1.0]"]
    for name, value in sets.items():
        args += ["--set", f"{name}={str(value).lower()}"]
    assert cli.main([*args, "--out", str(out)]) == 0
    p = policy.load(out / "policies" / "k100" / "seed0.policy")
    for name, value in sets.items():
        assert p.header["features"][name] == value, name
    assert p.header["action"].startswith("[N] tip force")
    assert p.weights[0][0].shape[0] == n_inputs
    assert_the_saved_policies_run_as_the_engine_judged(out)


def assert_a_bad_field_exits_2_naming_it(tmp_path, capsys, preset: str, override: str, field):
    """`armrl train --config PRESET --set OVERRIDE` exits 2 with one line naming ``field`` and
    leaves no run folder."""
    out = tmp_path / "bad"
    assert cli.main(["train", "--config", preset, "--set", override, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"armrl: error: {field}:"), err
    assert not out.exists()


def assert_the_null_control_has_its_own_rows(plain_run: Path, args, out: Path, checkpoint: str):
    """``null_control=true`` on the run ``args`` made as ``plain_run``: the summary holds a
    ``null_control`` entry beside the learner's, on the same seeds and env steps, with other
    final numbers; the learner's entry is the plain run's; no null-control policy files, its
    own checkpoint (``checkpoint``)."""
    assert cli.main([*args, "--set", "null_control=true", "--out", str(out)]) == 0
    block = json.loads((out / "summary.json").read_text())["stiffness"]["100"]
    plain = json.loads((plain_run / "summary.json").read_text())["stiffness"]["100"]
    assert list(block) == ["learner", "null_control"] and list(plain) == ["learner"]
    assert strip_timings(block["learner"]) == strip_timings(plain["learner"])
    null, learner = block["null_control"], block["learner"]
    assert sorted(null["seeds"]) == ["0", "1"] and set(null["criteria"]) == set(learner["criteria"])
    for seed, row in null["seeds"].items():
        assert row["env_steps"] == learner["seeds"][seed]["env_steps"]
        assert row["final"] != learner["seeds"][seed]["final"]
    assert sorted(p.name for p in (out / "policies" / "k100").iterdir()) == [
        "seed0.policy",
        "seed1.policy",
    ]
    assert (out / "checkpoints" / checkpoint).is_file()
