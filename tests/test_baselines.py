"""SB3 smoke runs (SAC and PPO, a few hundred steps) through `armrl baseline`."""

from __future__ import annotations

import json
import tempfile

import pytest
from conftest import cached_env

from armrl import cli

FORCE_KEYS = (
    "survival_s",
    "mean_abs_force_error_N",
    "mean_abs_velocity_error_cm_s",
    "contact_fraction",
)


@pytest.mark.parametrize("algorithm", ["sac", "ppo"])
def test_baseline_smoke_writes_the_force_tracking_schema(tmp_path, monkeypatch, algorithm):
    out = tmp_path / algorithm
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    args = ["baseline", algorithm, "--seeds", "1", "--steps", "300", "--out", str(out)]
    assert cli.main(args) == 0
    assert list(scratch.glob("SB3-*")) == []  # SB3's default logger's folder
    summary = json.loads((out / "summary.json").read_text())
    row = summary["seeds"]["0"]
    for key in FORCE_KEYS:
        assert isinstance(row[key], list) and len(row[key]) >= 1
        assert all(v >= 0 for v in row[key])
    assert sum(row["survival_s"]) <= row["simulated_s"] + 1e-9
    assert row["env_steps"] >= 300
    assert row["first_success_trial"] is None or isinstance(row["first_success_trial"], int)
    assert set(FORCE_KEYS) <= set(row["final"]) and isinstance(row["final"]["success"], bool)


def test_baseline_on_a_tracking_env(tmp_path):
    out = tmp_path / "ppo"
    args = ["baseline", "ppo", "--env", "one-link", "--seeds", "1", "--steps", "300"]
    assert cli.main([*args, "--out", str(out)]) == 0
    row = json.loads((out / "summary.json").read_text())["seeds"]["0"]
    assert row["final"]["rms_error_deg_joint1"] > 0


def test_first_seed_runs_the_same_seed_as_a_run_from_zero(tmp_path):
    """``--first-seed 1 --seeds 1`` trains seed 1 alone: its final episode is the final episode
    of seed 1 in a run of seeds 0 and 1 (the step budget ends both first)."""
    args = ["baseline", "ppo", "--env", "one-link", "--steps", "300"]
    assert cli.main([*args, "--seeds", "2", "--out", str(tmp_path / "both")]) == 0
    assert (
        cli.main([*args, "--first-seed", "1", "--seeds", "1", "--out", str(tmp_path / "one")]) == 0
    )
    both = json.loads((tmp_path / "both" / "summary.json").read_text())["seeds"]
    one = json.loads((tmp_path / "one" / "summary.json").read_text())["seeds"]
    assert list(both) == ["0", "1"] and list(one) == ["1"]
    assert (
        one["1"]["final"] == both["1"]["final"] and one["1"]["env_steps"] == both["1"]["env_steps"]
    )
    assert one["1"]["final"] != both["0"]["final"]


def test_a_killed_baseline_keeps_its_finished_seeds(tmp_path, capsys):
    """A baseline killed by a real SIGKILL once its first seed's row is written: the same
    command trains only seed 1 and keeps seed 0's row as written; a damaged row, another
    command on the folder, or the finished run run again exit 2 naming what is wrong."""
    import shutil
    import signal
    import subprocess
    import sys
    import time

    args = ["baseline", "ppo", "--env", "one-link", "--steps", "300", "--seeds", "2"]
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "armrl.cli", *args, "--out", str(out)],
        env=cached_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    first = out / "seeds" / "0.json"
    deadline = time.monotonic() + 300
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert first.exists() and not (out / "seeds" / "1.json").exists()
    assert not (out / "summary.json").exists()
    kept = json.loads(first.read_text())

    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    (damaged / "seeds" / "0.json").write_text('{"env_steps": ')
    assert cli.main([*args, "--out", str(damaged)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"armrl: error: {damaged / 'seeds' / '0.json'}: ") and "\n" not in err

    assert cli.main([*args, "--seeds", "3", "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith("armrl: error: --out: ")

    assert cli.main([*args, "--out", str(out)]) == 0
    assert "(kept from the killed run)" in capsys.readouterr().err
    seeds = json.loads((out / "summary.json").read_text())["seeds"]
    assert list(seeds) == ["0", "1"] and seeds["0"] == kept
    assert seeds["1"]["final"] != kept["final"]

    assert cli.main([*args, "--out", str(out)]) == 2  # finished: never written over
    assert capsys.readouterr().err.startswith("armrl: error: --out: ")


@pytest.mark.parametrize(
    "args, field",
    [
        (["baseline", "dqn"], "algorithm"),
        (["baseline", "sac", "--env", "pendulum"], "--env"),
        (["baseline", "sac", "--seeds", "0"], "--seeds"),
        (["baseline", "sac", "--first-seed", "-1"], "--first-seed"),
        (["baseline", "sac", "--minutes", "nan"], "--minutes"),
        (["baseline", "sac", "--env-arg", "stiffness=-5"], "--env-arg"),
        (["baseline", "sac", "--env-arg", "colour=red"], "--env-arg"),
    ],
)
def test_baseline_bad_input_exits_2(tmp_path, capsys, args, field):
    out = tmp_path / "never"
    assert cli.main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"armrl: error: {field}:"), err
    assert "\n" not in err and not out.exists()
