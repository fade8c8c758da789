"""``armrl sweep``: trials as ordinary runs, the study's budget, best.toml and the report, on
SQLite in-process and on a real PostgreSQL server shared by worker processes."""

from __future__ import annotations

import glob
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from conftest import FORCE_SHORT, cached_env

from armrl.tune.sweep import BoundPruner, objective_value, run_sweep

optuna = pytest.importorskip("optuna")

#: A tiny force-td run (the suite's shared shape): a few seconds per trial, most of it compiling.
TINY = ["--set", "simulated_seconds=30", *FORCE_SHORT]

#: The trials differ in their budget only, so they share one compiled chunk (the suite's
#: compilation cache serves the worker processes too): a trial costs a few seconds.
SPACE = """
[objective]
metric = "median_trials_to_first_success"
direction = "minimize"
[params]
"simulated_seconds" = { choices = [20.0, 25.0, 30.0] }
"""


def overrides():
    return [v for i, v in enumerate(TINY) if i % 2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def postgres_url():
    """``postgresql://postgres@127.0.0.1:PORT/postgres`` of a fresh server in a temporary
    folder, run as the ``postgres`` user where the tests run as root (the server refuses root)."""
    tools = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    if not tools:
        pytest.skip("PostgreSQL's server is not installed (Debian: apt-get install postgresql)")
    pytest.importorskip("psycopg", reason="the PostgreSQL driver psycopg is not installed")
    bin_dir = Path(tools[-1]).parent
    folder = Path(tempfile.mkdtemp(prefix="armrl-pg-"))
    as_user: list[str] = []
    if os.geteuid() == 0:
        shutil.chown(folder, "postgres", "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    port = _free_port()
    data = folder / "data"

    def run(*args: str) -> None:
        subprocess.run([*as_user, *args], check=True, capture_output=True, timeout=120)

    run(str(bin_dir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres")
    options = f"-p {port} -k {folder} -c listen_addresses=127.0.0.1"
    run(str(bin_dir / "pg_ctl"), "-D", str(data), "-o", options, "-l", str(folder / "log"),
        "-w", "-t", "60", "start")  # fmt: skip
    try:
        yield f"postgresql://postgres@127.0.0.1:{port}/postgres"
    finally:
        run(str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop")
        shutil.rmtree(folder, ignore_errors=True)


def test_censored_median_and_worst_stiffness():
    """A seed without a success counts as its trials plus one; the worst stiffness is kept."""

    def block(firsts, trials):
        seeds = {
            str(i): {"first_success_trial": f, "trials": n}
            for i, (f, n) in enumerate(zip(firsts, trials, strict=True))
        }
        return {"learner": {"seeds": seeds, "criteria": {"final_force_error_N": {"mean": 0.02}}}}

    summary = {
        "stiffness": {
            "50": block([10, None, 30], [400, 500, 600]),
            "100": block([5, 7, 9], [100, 100, 100]),
        }
    }
    # k=50: median(10, 501, 30) = 30; k=100: 7; minimize keeps the worse, 30.
    assert objective_value(summary, "median_trials_to_first_success", "minimize") == 30.0
    assert objective_value(summary, "median_trials_to_first_success", "maximize") == 7.0
    assert objective_value(summary, "final_force_error_N", "minimize") == 0.02
    assert objective_value(summary, "stiffness.100.learner.seeds.1.trials", "minimize") == 100.0


class _Trial:
    def __init__(self, value=None, bound=None):
        self.value, self.last_step = value, None if bound is None else 1
        self.intermediate_values = {} if bound is None else {1: bound}


class _Study:
    def __init__(self, values, direction):
        self.values = values
        self.direction = direction

    def get_trials(self, deepcopy, states):
        return [_Trial(v) for v in self.values]


def test_bound_pruner_stops_only_trials_sure_to_end_above_the_median():
    from optuna.study import StudyDirection

    study = _Study([300.0, 400.0, 500.0, 600.0, 700.0], StudyDirection.MINIMIZE)
    pruner = BoundPruner(n_startup_trials=5)
    assert pruner.prune(study, _Trial(bound=501.0))  # median 500
    assert not pruner.prune(study, _Trial(bound=499.0))
    assert not BoundPruner(n_startup_trials=6).prune(study, _Trial(bound=10_000.0))
    up = _Study([0.1, 0.2, 0.3, 0.4, 0.5], StudyDirection.MAXIMIZE)
    assert pruner.prune(up, _Trial(bound=0.29)) and not pruner.prune(up, _Trial(bound=0.31))


def test_sqlite_sweep_writes_runs_best_and_report_then_continues(tmp_path):
    from armrl.config import load_any

    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    out = tmp_path / "sweep"
    stats = run_sweep("force-td", space, 2, "tiny", None, out, overrides(), progress=False)
    assert stats["trials_run_here"] == [0, 1]
    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{out / 'study.db'}")
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == 2
    for trial in complete:  # each trial is an ordinary run in its own folder
        folder = Path(trial.user_attrs["folder"])
        assert (folder / "summary.json").is_file()
        assert sorted(p.name for p in (folder / "policies" / "k100").iterdir()) == [
            "seed0.policy", "seed1.policy"]  # fmt: skip
        assert f"--out {folder}" in trial.user_attrs["command"]
    best = load_any(out / "best.toml")
    assert best.simulated_seconds == study.best_params["simulated_seconds"] and best.seeds == 2
    assert study.best_value == min(t.value for t in complete)
    report = (out / "report" / "README.md").read_text()
    for png in ("history.png", "parallel.png"):
        assert f"({png})" in report and (out / "report" / png).stat().st_size > 1000
    assert report.count("armrl train --config force-td") == 2
    # Rerun with a larger budget: the study continues where it stopped.
    again = run_sweep("force-td", space, 3, "tiny", None, out, overrides(), progress=False)
    assert again["trials_run_here"] == [2]
    # The same study with another space is refused, not mixed in.
    space.write_text(SPACE.replace("30.0", "35.0"))
    from armrl.errors import ConfigError

    with pytest.raises(ConfigError, match="another config"):
        run_sweep("force-td", space, 5, "tiny", None, out, overrides(), progress=False)


@pytest.mark.parametrize("seed", [-1, 5000])
def test_a_sampler_seed_numpy_refuses_is_one_error_naming_it(tmp_path, seed):
    """The sampler's seed (``seed * SEED_STRIDE + trials``) must lie below 2**32: -1 and 5000
    ended in NumPy's ValueError once the first trial was drawn."""
    from armrl.errors import ConfigError

    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    with pytest.raises(ConfigError) as info:
        run_sweep("force-td", space, 1, None, None, tmp_path / "o", overrides(), seed=seed)
    assert str(info.value).startswith(f"--seed: got {seed};")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "option, value, says",
    [("--out", "afile", "is a file, not a folder"), ("--study", "", "must not be empty"),
     ("--study", "  ", "must not be empty")],
)  # fmt: skip
def test_an_out_that_is_a_file_or_an_empty_study_name_is_refused_naming_it(
    tmp_path, capsys, option, value, says
):
    """``--out FILE`` said "File exists"; ``--study ""`` ran under the default name."""
    from armrl import cli

    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    (tmp_path / "afile").write_text("mine")
    if option == "--out":
        value = str(tmp_path / value)
    argv = {"--out": str(tmp_path / "o"), "--study": None, option: value}
    argv = [a for k, v in argv.items() if v is not None for a in (k, v)]
    assert cli.main(["sweep", "--config", "force-td", "--space", str(space), "--trials", "1",
                     *argv, *TINY]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"armrl: error: {option}: got {value!r}; {says}") and "\n" not in err
    assert (tmp_path / "afile").read_text() == "mine" and not (tmp_path / "o").exists()


def test_unreachable_storage_fails_fast_naming_it(tmp_path):
    """Exit 2 naming --storage, well before a connection attempt's minutes-long wait. The
    bound is the same machine's time to start a process that imports what the sweep imports
    (JAX, Optuna, the storage driver), measured just before, plus 30 s: a loaded machine slows
    both alike."""
    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    started = time.monotonic()
    imports = "import armrl.cli, armrl.tune.sweep, jax, optuna, optuna.storages, sqlalchemy"
    subprocess.run([sys.executable, "-c", imports], check=True, timeout=600)
    startup = time.monotonic() - started
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "armrl.cli", "sweep", "--config", "force-td", "--space",
         str(space), "--trials", "1", "--out", str(tmp_path / "o"), "--storage",
         "postgresql://nobody@127.0.0.1:9/none"],
        capture_output=True, text=True, timeout=startup + 120,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert "--storage" in result.stderr and "cannot open it" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert time.monotonic() - started < startup + 30


def _worker(url: str, space: Path, out: Path, trials: int, study: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "armrl.cli", "sweep", "--config", "force-td", "--space",
         str(space), "--trials", str(trials), "--study", study, "--storage", url, "--out",
         str(out), "--heartbeat", "1", "--quiet", *TINY],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=cached_env(),  # armrl's CPU devices as in the suite: its programs are found
    )  # fmt: skip


def _finish(procs, timeout=300):
    outputs = []
    for p in procs:
        out, _ = p.communicate(timeout=timeout)
        outputs.append(out)
        assert p.returncode == 0, out
    return outputs


def _complete(url: str, study: str):
    s = optuna.load_study(study_name=study, storage=url)
    return s, s.get_trials(states=(optuna.trial.TrialState.COMPLETE,))


def test_two_workers_share_one_postgresql_study_and_a_killed_one_loses_no_trial(
    postgres_url, tmp_path
):
    """Two worker processes on one PostgreSQL study of 4 trials; the one running a trial with a
    chunk done and no summary yet is SIGKILLed. The survivor ends the study with 4 complete
    trials, none run twice; the killed trial is failed and run again with its parameters, in
    its own folder, from its checkpoints."""
    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    out = tmp_path / "shared"
    workers = [_worker(postgres_url, space, out, 4, "shared") for _ in range(2)]
    deadline = time.monotonic() + 180

    def running():  # a trial with a chunk done and no summary yet: mid-trial
        return [c.parent.parent for c in out.glob("trials/*/checkpoints/*.ckpt")
                if not (c.parent.parent / "summary.json").exists()]  # fmt: skip

    while not running():
        assert all(w.poll() is None for w in workers) and time.monotonic() < deadline
        time.sleep(0.02)
    killed_folder = running()[0]
    study = optuna.load_study(study_name="shared", storage=postgres_url)
    owner = next(
        t.user_attrs["worker"] for t in study.get_trials()
        if t.user_attrs.get("folder") == str(killed_folder)
    )  # fmt: skip
    victim = next(w for w in workers if owner.endswith(f":{w.pid}"))
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=30)
    assert not (killed_folder / "summary.json").exists()
    _finish([w for w in workers if w is not victim])
    study, complete = _complete(postgres_url, "shared")
    assert len(complete) == 4
    folders = [t.user_attrs["folder"] for t in complete]
    assert len(set(folders)) == 4  # none run twice
    for folder in folders:
        assert (Path(folder) / "summary.json").is_file()
    failed = study.get_trials(states=(optuna.trial.TrialState.FAIL,))
    assert len(failed) == 1 and failed[0].user_attrs["worker"] == owner
    retried = [t for t in complete if t.user_attrs["folder"] == str(killed_folder)]
    assert len(retried) == 1 and retried[0].params == failed[0].params
    assert retried[0].user_attrs["worker"] != owner


#: A worker that opens one new study per round (argv: go-file prefix, then one storage URL per
#: round): having imported everything first, it waits for round i's go file and opens that
#: round's storage, so that all workers open it within a millisecond or so; it prints what each
#: round gave (the study's signature, or the error on one line) and waits for the next go file.
#: One process serves every round: starting Python and importing Optuna and SQLAlchemy's dialect
#: is most of a worker's time, and the race is in the opening, which each round does afresh.
OPEN_ON_GO = """
import os, sys, time
from armrl.tune.sweep import _optuna, open_study
_optuna()
go, urls = sys.argv[1], sys.argv[2:]
print("ready", flush=True)
for i, url in enumerate(urls):
    while not os.path.exists(f"{go}{i}"):
        time.sleep(0.0005)
    try:
        rdb, study = open_study(url, "race", ["minimize"], "signature", {"config": "c"}, 10)
        print(study.user_attrs["armrl_sweep"], flush=True)
    except Exception as exc:
        print(repr(exc).replace(chr(10), " "), flush=True)
"""


def _open_together(urls: list[str], workers: int, go: Path) -> list[list[str]]:
    """``workers`` processes opening each new storage of ``urls`` at the same instant, one
    storage per round: each imports Optuna and armrl, says it is ready, then opens round i's
    storage once ``go``i appears. Each round's printed lines, one per worker; a worker still
    running after 120 s a round is killed (its missing lines fail the test)."""
    procs = [
        subprocess.Popen([sys.executable, "-c", OPEN_ON_GO, str(go), *urls], text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for _ in range(workers)
    ]  # fmt: skip
    watchdog = threading.Timer(120.0 * (len(urls) + 1), lambda: [p.kill() for p in procs])
    watchdog.start()
    try:
        assert [p.stdout.readline().strip() for p in procs] == ["ready"] * workers
        rounds = []
        for round_ in range(len(urls)):
            Path(f"{go}{round_}").touch()
            rounds.append([p.stdout.readline().strip() for p in procs])
        assert [(p.wait(), p.stdout.read()) for p in procs] == [(0, "")] * workers, rounds
        return rounds
    finally:
        watchdog.cancel()
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()


def test_workers_started_together_on_a_new_sqlite_file_all_open_its_study(tmp_path):
    """Creating a new SQLite study's tables at the same instant raced (``table studies already
    exists`` for one of two workers, 2 of 40 tries): every worker of 3 rounds of 4 on a new
    file must open the one study."""
    urls = [f"sqlite:///{tmp_path / f'race{round_}.db'}" for round_ in range(3)]
    for url, outs in zip(urls, _open_together(urls, 4, tmp_path / "go"), strict=True):
        assert outs == ["signature"] * 4, outs
        assert len(optuna.get_all_study_summaries(url)) == 1


def test_workers_started_together_on_a_new_postgresql_database_all_open_its_study(
    postgres_url, tmp_path
):
    from sqlalchemy import create_engine, text

    admin = create_engine(postgres_url, isolation_level="AUTOCOMMIT")
    urls = []
    for round_ in range(2):
        with admin.connect() as connection:
            connection.execute(text(f"CREATE DATABASE race{round_}"))
        urls.append(postgres_url.rsplit("/", 1)[0] + f"/race{round_}")
    for url, outs in zip(urls, _open_together(urls, 4, tmp_path / "go"), strict=True):
        assert outs == ["signature"] * 4, outs
        assert len(optuna.get_all_study_summaries(url)) == 1
    admin.dispose()


def test_a_study_of_another_sweep_is_refused_by_open_study(tmp_path):
    from armrl.errors import ConfigError
    from armrl.tune.sweep import open_study

    url = f"sqlite:///{tmp_path / 's.db'}"
    open_study(url, "s", ["minimize"], "one", {}, 10)
    with pytest.raises(ConfigError, match="another config"):
        open_study(url, "s", ["minimize"], "two", {}, 10)
