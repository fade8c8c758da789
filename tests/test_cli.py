"""The `armrl` command: demo smoke run, outputs, atomic writes, bad input -> exit 2, one line."""

from __future__ import annotations

import csv
import json
import os

import pytest

from armrl import cli
from armrl.runs import atomic_write_bytes


def test_simulate_smoke_writes_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["simulate", "--out", str(out), "--set", "task.duration=0.5"])
    assert code == 0
    printed = capsys.readouterr().out
    for name in ("trace.csv", "contact.png", "summary.json", "config.toml"):
        assert (out / name).is_file() and name in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failure"] is None and summary["contact_fraction"] == 1.0
    assert summary["mean_abs_force_error_N"] < 0.5
    with (out / "trace.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0][0] == "t [s]" and len(rows) == 1 + 500
    assert float(rows[-1][0]) == pytest.approx(0.5)
    assert (out / "contact.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_with_polynomial_trig_gives_the_same_run(tmp_path):
    """`[plant] trig` reaches the plant; the sin/cos differ by rounding, the run does not."""
    summaries = []
    for trig in ("xla", "polynomial"):
        out = tmp_path / trig
        args = ["simulate", "--out", str(out), "--set", "task.duration=0.5"]
        assert cli.main([*args, "--set", f"plant.trig={trig}"]) == 0
        summaries.append(json.loads((out / "summary.json").read_text()))
    xla, poly = summaries
    assert poly["mean_abs_force_error_N"] == pytest.approx(xla["mean_abs_force_error_N"], abs=1e-4)
    assert 'trig = "polynomial"' in (tmp_path / "polynomial" / "config.toml").read_text()


@pytest.mark.parametrize("path", ["line", "disc"])
def test_force_controller_tracks_on_other_paths(tmp_path, path):
    out = tmp_path / path
    assert cli.main(["simulate", "--out", str(out), "--set", f"task.surface={path}"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # docs/paper-readings.md, "Force tracking, conventional": this controller holds |eF|
    # near 0.04 N; settled means over the last 2/3 of 10 s.
    assert summary["mean_abs_force_error_N"] < 0.05
    assert summary["mean_abs_velocity_error_cm_s"] < 0.5


@pytest.mark.parametrize(
    "args, field",
    [
        (["--set", "task.arm.m1=-1"], "task.arm.m1"),
        (["--set", "task.surface=square"], "task.surface"),
        (["--set", "plant.dt=nan"], "plant.dt"),
        (["--set", "plant.trig=chebyshev"], "plant.trig"),
        (["--config", "missing.toml"], "--config"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, args, field):
    out = tmp_path / "never"
    assert cli.main(["simulate", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"armrl: error: {field}:")
    assert "\n" not in err and "Traceback" not in err
    assert not out.exists()


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "demo" in text and "simulate" in text


def test_atomic_write_leaves_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    target.write_text("old")

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        atomic_write_bytes(target, b"new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_written_files_are_readable_by_others(tmp_path):
    target = atomic_write_bytes(tmp_path / "x.json", b"{}")
    mode = target.stat().st_mode & 0o777
    assert mode == 0o666 & ~_current_umask()


def _current_umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize(
    "command, options",
    [
        ("demo", ["--out"]),
        ("simulate", ["--config", "--set", "--out"]),
        ("force-tracking", ["--path", "--seeds", "--trials", "--null-control", "--out"]),
        ("one-link", ["--seeds", "--iterations", "--config", "--set"]),
        ("two-link", ["--seeds", "--iterations", "--config", "--set"]),
        ("train", ["--resume", "--config", "--set"]),
        ("evaluate", ["--set"]),
        ("plot", []),
        ("animate", ["--trial", "--fps", "--seconds"]),
        ("reproduce", ["--quick", "--out"]),
        ("baseline", ["--env", "--seeds", "--steps", "--minutes", "--env-arg", "--out"]),
    ],
)
def test_every_subcommand_has_help(capsys, command, options):
    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in options:
        assert option in text
