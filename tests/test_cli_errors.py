"""Every failure a user can cause is one line and exit status 2 (130 for Ctrl-C), with nothing
lost: damaged files, OS errors on the paths they name, bad options, and an interrupted run. The
config fields' own checks are fuzzed through the command (hypothesis), each case against a run
folder that must come out byte-identical."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
import typing
from pathlib import Path

import pytest
from conftest import SIMULATE, cached_env, snapshot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from armrl import cli, runs
from armrl import config as cfg
from armrl.errors import ConfigError


def _one_line(capsys, argv, code: int = 2) -> str:
    """Run the command; it must exit ``code`` with exactly one line on stderr, no traceback."""
    assert cli.main([str(a) for a in argv]) == code
    err = capsys.readouterr().err.strip()
    assert err.startswith("armrl: ") and "\n" not in err and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "sim"
    assert cli.main(["simulate", "--out", str(run), *SIMULATE]) == 0
    return run


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    """A tiny paper Sec. 4 run: summary.json, traces and SRV policies."""
    run = tmp_path_factory.mktemp("runs") / "paper"
    assert cli.main(["force-tracking", "--seeds", "1", "--trials", "2", "--out", str(run)]) == 0
    return run


def test_a_file_that_is_not_utf8_names_it(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe seeds = 1")
    assert "not UTF-8" in _one_line(capsys, ["train", "--config", bad, "--out", tmp_path / "o"])
    assert not (tmp_path / "o").exists()
    err = _one_line(capsys, ["sweep", "--config", "force-td", "--space", bad, "--trials", "1",
                             "--out", tmp_path / "s"])  # fmt: skip
    assert "--space" in err and "not UTF-8" in err


@pytest.mark.parametrize("content", [b"{}", b"[]", b"null", b"\xff", b'{"path": 3}', b""])
def test_plot_of_a_damaged_summary_names_the_run(paper_run, capsys, content):
    summary = paper_run / "summary.json"
    kept = summary.read_bytes()
    try:
        summary.write_bytes(content)
        assert str(paper_run) in _one_line(capsys, ["plot", paper_run])
    finally:
        summary.write_bytes(kept)


@pytest.fixture(scope="module")
def force_files(tmp_path_factory) -> Path:
    """A force run's config.toml, which is all ``armrl plot`` reads before summary.json."""
    run = tmp_path_factory.mktemp("runs") / "force"
    run.mkdir()
    (run / "config.toml").write_text(cfg.to_toml(cfg.load_any("force-td")))
    return run


@pytest.mark.parametrize(
    "content, says",
    [
        (None, "has no summary.json"),
        (b"", "summary.json is not JSON (expecting value at line 1 column 1)"),
        (b"\xff", "summary.json is not UTF-8 text (byte 0: invalid start byte)"),
        (b"[]", "summary.json holds a JSON array, not an object"),
        (b"null", "summary.json holds null, not an object"),
        (b"{}", "summary.json is not a RUN's summary: it has no "),
    ],
)
@pytest.mark.parametrize("run", ["paper_run", "force_files"])
def test_plot_of_a_damaged_summary_is_one_plain_line(request, capsys, run, content, says):
    """The file and what is wrong with it, once: no error inside another's message."""
    run = request.getfixturevalue(run)
    capsys.readouterr()  # the run's own progress, where this test made it
    summary = run / "summary.json"
    kept = summary.read_bytes() if summary.exists() else None
    try:
        summary.unlink(missing_ok=True)
        if content is not None:
            summary.write_bytes(content)
        err = _one_line(capsys, ["plot", run])
    finally:
        summary.unlink(missing_ok=True)
        if kept is not None:
            summary.write_bytes(kept)
    family = cfg.read_toml(run / "config.toml").get("family", "paper-force")
    assert err.startswith(f"armrl: error: RUN: got '{run}'; "), err
    assert says.replace("a RUN's", f"a {family} run's") in err, err
    assert "Error" not in err and err.count("got ") == 1, err


def test_paths_that_are_files_or_under_files(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert "is a file" in _one_line(capsys, ["demo", "--out", afile])
    assert "Not a directory" in _one_line(capsys, ["demo", "--out", afile / "sub"])
    assert afile.read_text() == "mine"


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EDQUOT])
def test_a_full_read_only_or_forbidden_disk_is_one_line(tmp_path, capsys, monkeypatch, code):
    """The tests run as root, for whom no folder is read-only: the file system's refusal is
    raised where a run's files are written, without the file name a write() error lacks."""

    def refused(path, data):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(runs, "atomic_write_bytes", refused)
    assert os.strerror(code) in _one_line(capsys, ["demo", "--out", tmp_path / "o"])


def test_evaluations_folder_that_is_a_file(paper_run, capsys):
    target = paper_run / "evaluations"
    existed = target.exists()
    if not existed:
        target.write_text("not a folder")
    try:
        before = snapshot(paper_run)
        _one_line(capsys, ["evaluate", paper_run])
        assert snapshot(paper_run) == before
    finally:
        if not existed:
            target.unlink()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["animate", "nope_dir"], "no such run folder"),
        (["evaluate", "nope_dir"], "no such run folder"),
        (["train", "--resume", "nope_dir"], "no such run folder"),
        (["train", "--seeds", "abc"], "invalid int value"),
        (["evaluate"], "required"),
        (["no-such-command"], "invalid choice"),
    ],
)
def test_bad_options_and_missing_runs(capsys, argv, says):
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's own exit, through _Parser.error
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and says in err, err


@pytest.mark.parametrize("seconds", ["nan", "inf", "-1", "0", "1e308"])
def test_animate_seconds_out_of_range(paper_run, capsys, seconds):
    assert "--seconds" in _one_line(capsys, ["animate", paper_run, "--seconds", seconds])


@pytest.mark.parametrize("trial", [[], ["--trial", "best"]])
def test_animate_of_a_run_without_trials_or_policies_names_its_family(sim_run, capsys, trial):
    err = _one_line(capsys, ["animate", sim_run, *trial])
    assert f"RUN: got '{sim_run}'; a simulate run has no trials" in err, err


def test_animate_out_a_folder_is_refused_and_a_missing_parent_is_made(paper_run, tmp_path, capsys):
    (tmp_path / "gifs").mkdir()
    assert "is a folder" in _one_line(capsys, ["animate", paper_run, "--out", tmp_path / "gifs"])
    gif = tmp_path / "new" / "parent" / "x.gif"
    assert cli.main(["animate", str(paper_run), "--seconds", "0.01", "--out", str(gif)]) == 0
    assert gif.is_file()


@pytest.mark.parametrize("name", ["../../x", "a/b", ".hidden", ""])
def test_evaluation_names_stay_inside_the_run(paper_run, capsys, name):
    before = snapshot(paper_run)
    assert "--name" in _one_line(capsys, ["evaluate", paper_run, "--name", name])
    assert snapshot(paper_run) == before


@pytest.mark.parametrize(
    "override, field, value",
    [
        ("task.stiffness=-1", "task.stiffness", "-1"),
        ("stiffness=-1", "stiffness", "-1"),
        ("task.q0_deg=[1e308, 0]", "task.q0_deg.0", "1e+308"),
        ("task.arm.model=nope.xml", "task.arm.tip", "None"),  # not set: in the --set's style
        ("task.stiffness.x=3", "task.stiffness.x", "'task.stiffness.x=3'"),
        ("task.=3", "--set", "'task.=3'"),
    ],
)
def test_evaluate_names_a_task_field_as_its_set_wrote_it(paper_run, capsys, override, field, value):
    """``--set task.stiffness=...`` and ``--set stiffness=...`` change the same field; the
    refusal names it the way the user wrote it."""
    err = _one_line(capsys, ["evaluate", paper_run, "--set", override])
    assert err.startswith(f"armrl: error: {field}: got {value};"), err


@pytest.mark.parametrize(
    "content, says",
    [(b"\xff\xfe", "not UTF-8"), (b"[[", "not valid TOML"), (b"", "distribution")],
)
def test_a_bad_suite_file_names_the_suite_and_the_file(tmp_path, capsys, content, says):
    suite = tmp_path / "mine.toml"
    suite.write_bytes(content)
    err = _one_line(capsys, ["evaluate", tmp_path, "--suite", suite])
    assert err.startswith("armrl: error: --suite") and str(suite) in err and says in err, err


def test_a_killed_writes_temporary_file_is_removed_when_the_run_continues(tmp_path):
    run = tmp_path / "sim"
    assert cli.main(["simulate", "--out", str(run), *SIMULATE]) == 0
    stale = run / ".summary.json.k1ll3d.tmp"
    stale.write_bytes(b"half")
    assert cli.main(["simulate", "--out", str(run), *SIMULATE]) == 0
    assert not stale.exists()


def _npz(**arrays) -> bytes:
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _header(text: str):
    import numpy as np

    return np.frombuffer(text.encode(), dtype=np.uint8)


@pytest.mark.parametrize(
    "content",
    [
        b"PK\x03\x04 not a zip",
        b"",  # an emptied file: numpy's EOFError
        _npz(header=_header("[]")),  # a header that is no JSON object
        _npz(header=_header('{"schema": 1, "kinds": 3}')),
        _npz(header=_header('{"schema": 1, "kinds": []}')),  # no treedef, sha256, meta
    ],
)
def test_a_damaged_checkpoint_says_how_to_go_on(tmp_path, content):
    path = tmp_path / "k100-learner.ckpt"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as info:
        runs.load_checkpoint(path, ())
    assert "delete it and resume" in str(info.value)


#: ``armrl`` as a terminal starts it: pytest-xdist's workers ignore SIGINT, and a child inherits
#: that (Python then installs no KeyboardInterrupt handler), so the child restores the default.
AS_FROM_A_TERMINAL = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv[0] = 'armrl'; runpy.run_module('armrl.cli', run_name='__main__')"
)


def test_ctrl_c_exits_130_with_one_line_saying_how_to_resume(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", AS_FROM_A_TERMINAL, "train", "--config", "force-td", "--seeds",
         "1", "--set", "simulated_seconds=100000", "--set", "chunk_blocks=500", "--out",
         str(run)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=cached_env(),
    )  # fmt: skip
    deadline = time.monotonic() + 240
    while not list(run.glob("checkpoints/*.ckpt")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 130, err
    assert (
        "Traceback" not in err
        and last == f"armrl: interrupted; continue it with: armrl train --resume {run}"
    ), err


# --- the fuzz test: every config field, values no field of its type takes --------------------

#: Values that no field of the type admits, as ``--set`` writes them.
BAD = {
    float: ["nan", "inf", "-inf", "1e39", "-1e39", '"text"', "true", "[1.0]", "{a = 1}"],
    int: ["1.5", '"x"', "true", "1e40", "[1]", "nan"],
    bool: ['"maybe"', "2", "[true]", "1.0"],
    "literal": ['"no-such-choice"', "7", "[1]"],
    "list": ['"text"', "{a = 1}", "[nan]", "[1e39]", '["x"]'],
    str: ['"no/such/arm.xml"', "1.5", "true", "[1]"],  # task.arm.model, .tip: a file, a name
}


def _kind(annotation) -> str | type | None:
    origin = typing.get_origin(annotation)
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if annotation in (float, int, bool, str):
        return annotation
    if origin is typing.Literal:
        return "literal"
    if origin in (list, tuple):
        return "list"
    if origin is typing.Annotated:
        return _kind(args[0])
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        kinds = {_kind(a) for a in args}
        if float in kinds and kinds <= {float, None}:  # float | None, float | profile
            return float
        if "list" in kinds and kinds <= {"list", None}:
            return "list"
        if kinds == {str}:  # str | None
            return str
    return None


def _fields(model, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for name, field in model.model_fields.items():
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            out += _fields(annotation, f"{prefix}{name}.")
        elif name != "family" and _kind(annotation) is not None:
            out.append((f"{prefix}{name}", _kind(annotation)))
    return out


#: (command prefix, the family's config model): every job that trains or simulates.
JOBS = [
    (["simulate"], cfg.SimulateConfig),
    (["train", "--config", "force-td"], cfg.ForceConfig),
    (["train", "--config", "paper-force"], cfg.ForceTrackingConfig),
    (["train", "--config", "tracking-exp1"], cfg.TrackingConfig),
    (["train", "--config", "paper-two-link"], cfg.TwoLinkConfig),
    (["train", "--config", "force-gains-general"], cfg.GainTuningConfig),
]
CASES = [
    (command, field, value)
    for command, model in JOBS
    for field, kind in _fields(model)
    for value in BAD[kind]
]


FIXTURES = [HealthCheck.function_scoped_fixture]  #: the run folder is shared, and checked intact


def _skipped(model, prefix: str = "") -> set[str]:
    """The fields the fuzz does not set (tables of several fields: a trajectory, a drawn
    profile)."""
    out = set()
    for name, field in model.model_fields.items():
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            out |= _skipped(annotation, f"{prefix}{name}.")
        elif name != "family" and _kind(annotation) is None:
            out.add(f"{prefix}{name}")
    return out


def test_the_fuzz_covers_every_field_but_the_tables():
    assert {kind for command, model in JOBS for _, kind in _fields(model)} == set(BAD)
    tables = {"trajectory", "train_desired_force", "train_distribution"}
    skipped = set().union(*(_skipped(m) for _, m in JOBS))
    # a required distribution (armrl tune-gains) is walked: its ranges are tables too
    assert {f if f in tables else f.split(".")[0] for f in skipped} == tables
    assert len({(tuple(c), f) for c, f, _ in CASES}) >= 140  # (job, field) pairs


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(case=st.sampled_from(CASES), extra=st.sampled_from(["", "seeds=1", "task.radius=0.08"]))
def test_fuzz_bad_config_values_through_the_command(sim_run, capsys, case, extra):
    command, field, value = case
    before = snapshot(sim_run)
    sets = ["--set", f"{field}={value}", *(["--set", extra] if extra else [])]
    err = _one_line(capsys, [*command, *sets, "--out", sim_run])
    assert snapshot(sim_run) == before
    assert err.startswith("armrl: error: ")


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    head=st.sampled_from([b"\xff", b"[[", b"zz_unknown = 1\n", b'family = "nope"\n', b"= 1\n",
                          b"seeds = nan\n", b"[task]\nstiffness = -1\n"]),
    body=st.binary(max_size=64),
)  # fmt: skip
def test_fuzz_config_files_through_the_command(sim_run, tmp_path_factory, capsys, head, body):
    path = tmp_path_factory.mktemp("fuzz") / "config.toml"
    path.write_bytes(head + body)
    before = snapshot(sim_run)
    _one_line(capsys, ["train", "--config", path, "--out", sim_run])
    assert snapshot(sim_run) == before


def test_a_baseline_never_writes_over_a_folder(sim_run, capsys):
    """``armrl baseline`` has no config to compare: it takes a new or empty folder only (it
    refuses before training, so this costs nothing)."""
    before = snapshot(sim_run)
    argv = ["baseline", "ppo", "--env", "one-link", "--seeds", "1", "--steps", "1"]
    assert "holds files" in _one_line(capsys, [*argv, "--out", sim_run])
    assert snapshot(sim_run) == before
