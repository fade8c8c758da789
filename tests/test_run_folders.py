"""A run folder is never overwritten by another job: every command that writes a run claims its
folder under an OS lock, and refuses one holding anything but this same job and configuration."""

from __future__ import annotations

import multiprocessing
import time
from pathlib import Path

import pytest
from conftest import SIMULATE, snapshot

from armrl import cli, jobs
from armrl.errors import ConfigError


@pytest.fixture(scope="module")
def simulate_run(tmp_path_factory):
    """A finished simulate run (the cheapest job that writes a whole run folder)."""
    run = tmp_path_factory.mktemp("runs") / "sim"
    assert cli.main(["simulate", "--out", str(run), *SIMULATE]) == 0
    return run


def _refused(capsys, argv, run: Path, says: str) -> None:
    before = snapshot(run)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("armrl: error: ") and "\n" not in err, err
    assert str(run) in err and says in err, err
    assert snapshot(run) == before


@pytest.mark.parametrize(
    "argv, says",
    [
        (["force-tracking", "--seeds", "1", "--trials", "2"], "holds a simulate run"),
        (["simulate", "--set", "task.duration=0.06"], "holds a simulate run of another config"),
        (["train", "--set", "seeds=1", "--set", "trials=2"], "holds a simulate run"),
        (["one-link", "--seeds", "1", "--iterations", "1"], "holds a simulate run"),
        (["demo"], "holds a simulate run of another configuration"),
    ],
)
def test_a_run_of_another_job_or_config_is_refused(simulate_run, capsys, argv, says):
    _refused(capsys, [*argv, "--out", str(simulate_run)], simulate_run, says)


def test_the_same_job_and_config_reruns_into_its_folder(simulate_run):
    before = snapshot(simulate_run)
    assert cli.main(["simulate", "--out", str(simulate_run), *SIMULATE]) == 0
    assert snapshot(simulate_run).keys() == before.keys()
    assert snapshot(simulate_run)["config.toml"] == before["config.toml"]


def test_resume_of_an_emptied_config_is_refused_and_changes_nothing(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["simulate", "--out", str(run), *SIMULATE]) == 0
    (run / "config.toml").write_bytes(b"")
    _refused(capsys, ["train", "--resume", str(run)], run, "the run's config.toml is damaged")
    (run / "config.toml").write_bytes(b"\xff\xfe not toml")
    _refused(capsys, ["train", "--resume", str(run)], run, "the run's config.toml is damaged")
    (run / "config.toml").write_text('family = "force"\n[task\n')
    _refused(capsys, ["train", "--resume", str(run)], run, "config.toml is damaged: not valid TOML")
    (run / "config.toml").write_text('family = "force"\n[task]\nstiffness = [-1.0]\n')
    _refused(capsys, ["train", "--resume", str(run)], run, "is damaged: task.stiffness.0: got -1.0")
    (run / "config.toml").write_text('family = "simulate"\n')
    _refused(capsys, ["train", "--resume", str(run)], run, "a simulate run has no checkpoints")


def test_a_folder_of_other_files_is_refused(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine\n")
    _refused(capsys, ["simulate", "--out", str(folder), *SIMULATE], folder, "not an armrl run")


def test_a_job_that_fails_at_once_leaves_no_folder(tmp_path):
    """The claim's config.toml goes again when the job fails before writing anything else."""
    from armrl import config as cfg

    out = tmp_path / "never"
    with pytest.raises(ConfigError, match="refused"), jobs.claimed(out, cfg.SimulateConfig()):
        assert (out / "config.toml").is_file()
        raise ConfigError("task", "x", "refused by the runner")
    assert not out.exists()


def _hold(out: str, started, release) -> None:
    from armrl import config as cfg
    from armrl import jobs

    with jobs.claimed(Path(out), cfg.SimulateConfig()):
        started.set()
        release.wait(60)


def test_a_second_writer_of_a_folder_exits_2_at_once(tmp_path, capsys):
    out = tmp_path / "busy"
    spawn = multiprocessing.get_context("spawn")
    started, release = spawn.Event(), spawn.Event()
    holder = spawn.Process(target=_hold, args=(str(out), started, release))
    holder.start()
    try:
        assert started.wait(120), "the first writer never claimed the folder"
        begun = time.monotonic()
        code = cli.main(["demo", "--out", str(out)])
        waited = time.monotonic() - begun
    finally:
        release.set()
        holder.join(60)
    assert code == 2 and waited < 5.0
    err = capsys.readouterr().err.strip()
    assert err == f"armrl: error: --out: got '{out}'; is being written by another armrl job"
    assert holder.exitcode == 0
    assert sorted(p.name for p in out.iterdir()) == [jobs.LOCK, "config.toml"]
