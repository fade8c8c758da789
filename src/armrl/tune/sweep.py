"""``armrl sweep``: an Optuna study over a config's fields, each trial an ordinary ``armrl train``
run in its own folder.

Storage is a SQLite file in the sweep folder by default, or any SQLAlchemy URL
(``postgresql://user@host:port/db``): the same command started on several machines, or several
times on one, joins one study. ``--trials N`` is the study's total of finished trials (complete
or pruned), not each worker's: a worker stops when the study has them. Each trial holds a
heartbeat; a trial whose worker died (its heartbeat stale for ``3 x heartbeat`` s) is failed and
queued again with the same parameters, and the worker that takes it continues the dead one's
run folder from its checkpoints. Rerunning the command continues the study.

Trials are numbered by the storage, so the budget is race-free: a trial that finds ``N``
unfailed trials numbered before it (two workers asked at the same moment) ends at once as
failed, marked ``surplus``, and runs nothing.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import socket
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from armrl.errors import ConfigError
from armrl.tune.space import Space, check_against, load_space, override

HEARTBEAT_S = 10  #: [s] how often a running trial tells the storage it is alive
STALE_AFTER = 3  #: [heartbeats] a running trial silent this long is failed and queued again
MAX_RETRY = 3  #: times a trial whose worker died is queued again
#: The sampler of a study with ``n`` trials is seeded ``seed * SEED_STRIDE + n``, which NumPy
#: takes below 2**32: seeds to MAX_SAMPLER_SEED leave room for 2.9e8 trials.
SEED_STRIDE = 1_000_003
MAX_SAMPLER_SEED = 4000


def _optuna():
    try:
        import optuna
    except ImportError:
        raise ConfigError(
            "armrl sweep", "optuna", "is not installed: pip install 'armrl[sweep]'"
        ) from None
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", category=FutureWarning, module="optuna")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


#: Attempts at opening a storage whose tables another worker is creating at the same moment.
CREATE_ATTEMPTS = 20


def _created_elsewhere(exc: Exception) -> bool:
    """Whether ``exc`` is another worker winning the race to create the same tables or study
    (SQLite: ``table studies already exists``; PostgreSQL: a duplicate table or type)."""
    from sqlalchemy.exc import IntegrityError, OperationalError, ProgrammingError

    if isinstance(exc, IntegrityError):
        return True
    return isinstance(exc, OperationalError | ProgrammingError) and "already exists" in str(exc)


@contextmanager
def _first_start_lock(url: str):
    """Workers on one SQLite file take turns at opening it (an OS lock on ``FILE.lock``), so
    creating its tables and its study is never raced; a server storage needs no lock here
    (its races are retried, ``open_storage``)."""
    prefix = "sqlite:///"
    if not url.startswith(prefix) or url == prefix + ":memory:":
        yield
        return
    lock_path = Path(url[len(prefix) :]).with_name(Path(url[len(prefix) :]).name + ".lock")
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def open_storage(url: str, heartbeat: int = HEARTBEAT_S):
    """An Optuna RDB storage with heartbeats and retry of trials whose worker died; a server
    that cannot be reached fails within seconds, naming the URL. Another worker creating the
    same tables at the same moment is waited for, not an error."""
    _optuna()
    from optuna.storages import RDBStorage

    retry = _retry_callback()

    if url.startswith("sqlite"):
        engine = {"connect_args": {"timeout": 60}}
    elif url.startswith("postgresql"):
        engine = {"connect_args": {"connect_timeout": 5}, "pool_pre_ping": True}
    else:
        engine = {}
    for attempt in range(CREATE_ATTEMPTS):
        try:
            return RDBStorage(
                url,
                engine_kwargs=engine,
                heartbeat_interval=heartbeat,
                grace_period=STALE_AFTER * heartbeat,
                heartbeat_stale_trial_callback=retry(max_retry=MAX_RETRY),
            )
        except ImportError as exc:
            raise ConfigError("--storage", url, f"no database driver for it ({exc})") from None
        except Exception as exc:  # SQLAlchemy's connection errors, whatever the driver
            if _created_elsewhere(exc) and attempt < CREATE_ATTEMPTS - 1:
                time.sleep(0.05 * (attempt + 1))  # the other worker is creating the tables
                continue
            text = str(exc).strip()
            message = text.splitlines()[0] if text else type(exc).__name__
            raise ConfigError("--storage", url, f"cannot open it: {message}") from None
    raise AssertionError("unreachable")


def open_study(url: str, name: str, directions, signature: str, attrs: dict, heartbeat: int):
    """``(storage, study)``: the study ``name`` in ``url``, created by whichever worker comes
    first and tagged with the sweep's ``signature`` (config, space and overrides); a study that
    holds another sweep's signature is a ``ConfigError``. Any number of workers may call this
    at the same moment on a new storage."""
    optuna = _optuna()
    with _first_start_lock(url):
        rdb = open_storage(url, heartbeat)
        for attempt in range(CREATE_ATTEMPTS):
            try:
                study = optuna.create_study(
                    study_name=name, storage=rdb, directions=list(directions), load_if_exists=True
                )
                break
            except Exception as exc:
                if not _created_elsewhere(exc) or attempt == CREATE_ATTEMPTS - 1:
                    raise
                time.sleep(0.05 * (attempt + 1))
        known = study.user_attrs.get("armrl_sweep")
        if known is None:
            study.set_user_attr("armrl_sweep", signature)
            for key, value in attrs.items():
                study.set_user_attr(key, value)
            known = optuna.load_study(study_name=name, storage=rdb).user_attrs["armrl_sweep"]
        if known != signature:
            raise ConfigError(
                "--study",
                name,
                "holds a sweep of another config, space or --set; choose another study name",
            )
    return rdb, study


def _retry_callback():
    """Optuna's re-queueing of a trial whose heartbeat went stale (renamed in Optuna 4.9)."""
    from optuna import storages

    return getattr(storages, "RetryHeartbeatStaleTrialCallback", None) or (
        storages.RetryFailedTrialCallback
    )


class BoundPruner:
    """Stop a trial once its objective is sure to end worse than the median of the complete
    trials' (``percentile`` 50).

    The reported learning curve is a running bound of the objective: for the median trials to
    the first success, the median over seeds of each seed's first success so far, or the
    trials it has run where it has none yet. It only grows, so Optuna's ``MedianPruner``, which
    compares a curve's best point (here its first) with the other trials' at the same step,
    would never fire. Comparing the bound with the complete trials' final values does, and never
    stops a trial that could still beat the median.
    """

    def __init__(self, n_startup_trials: int = 5, percentile: float = 50.0) -> None:
        self.n_startup_trials, self.percentile = n_startup_trials, percentile

    def prune(self, study, trial) -> bool:
        from optuna.study import StudyDirection
        from optuna.trial import TrialState

        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if len(complete) < self.n_startup_trials or trial.last_step is None:
            return False
        bound = trial.intermediate_values[trial.last_step]
        values = np.asarray([t.value for t in complete], float)
        if study.direction == StudyDirection.MINIMIZE:
            return bound > np.percentile(values, self.percentile)
        return bound < np.percentile(values, 100.0 - self.percentile)


def _pruner(name: str):
    optuna = _optuna()
    if name == "none":
        return optuna.pruners.NopPruner()
    if name == "median":
        # Optuna calls any object with ``prune(study, trial)`` through BasePruner's interface.
        return type("ArmrlBoundPruner", (BoundPruner, optuna.pruners.BasePruner), {})()
    raise ConfigError("--pruner", name, "allowed: median, none")


# -- the objective ---------------------------------------------------------------------------


def _censored_median(first: list[int | None], trials: list[int]) -> float:
    """Median over seeds of the trial of the first success, a seed without one counting as
    the trials it ran plus one (a lower bound of its first success)."""
    from armrl.tasks.force_tracking import median_first_success

    censored = [f if f is not None else n + 1 for f, n in zip(first, trials, strict=True)]
    return float(median_first_success(censored))


def _lookup(summary: dict, path: str) -> Any:
    node: Any = summary
    for part in path.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise ConfigError("objective.metric", path, f"summary.json has no {part!r} there")
    return node


def _as_number(metric: str, value: Any) -> float:
    if isinstance(value, dict) and "mean" in value:
        value = value["mean"]
    if isinstance(value, bool):
        value = int(value)
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError("objective.metric", metric, f"is {value!r} in this run, not a number")
    return float(value)


def objective_value(summary: dict, metric: str, direction: str) -> float:
    """A run's value of ``metric``: a dotted path into summary.json, or a force criteria key,
    taken at every trained stiffness (the learner, not its null control) and the worst one
    kept. ``median_trials_to_first_success`` counts a seed without a success as the trials
    it ran plus one, so that a run where most seeds fail still ranks."""
    if "." in metric:
        return _as_number(metric, _lookup(summary, metric))
    values = []
    for block in summary["stiffness"].values():
        learner = block["learner"]
        if metric == "median_trials_to_first_success":
            rows = learner["seeds"].values()
            firsts = [r["first_success_trial"] for r in rows]
            values.append(_censored_median(firsts, [r["trials"] for r in rows]))
        else:
            values.append(_as_number(metric, learner["criteria"].get(metric)))
    return max(values) if direction == "minimize" else min(values)


class _FirstSuccessBound:
    """The running bound of ``median_trials_to_first_success`` (``BoundPruner``), reported to
    the trial after every chunk of training."""

    def __init__(self, trial, seconds: float) -> None:
        self.trial, self.finished, self.seconds = trial, [], seconds

    def __call__(self, index: int, carry, done: int, blocks: int) -> None:
        import optuna

        from armrl.train import blocks as bf

        metrics, trials = np.asarray(carry.metrics), np.asarray(carry.trial)
        firsts = [
            bf.first_success(metrics[i], min(int(n), metrics.shape[1]))
            for i, n in enumerate(trials)
        ]
        current = _censored_median(firsts, [int(n) for n in trials])
        if done >= blocks:
            self.finished.append(current)
        bound = max([*self.finished, current])
        step = round(self.seconds * (index + done / blocks))
        self.trial.report(bound, step)
        if self.trial.should_prune():
            raise optuna.TrialPruned(f"the median first success is already >= {bound:g}")


# -- the study -------------------------------------------------------------------------------


def trial_command(config: str, overrides: list[str], folder: Path) -> str:
    import shlex

    parts = ["armrl", "train", "--config", str(config)]
    for item in overrides:
        parts += ["--set", item]
    return shlex.join([*parts, "--out", str(folder)])


def _signature(config_text: str, space: Space, overrides: list[str]) -> str:
    return json.dumps(
        {
            "config": config_text,
            "overrides": overrides,
            "metrics": space.metrics,
            "directions": space.directions,
            "params": [repr(p) for p in space.params],
        },
        sort_keys=True,
    )


def run_sweep(
    config: str,
    space_path: str | Path,
    n_trials: int,
    study_name: str | None = None,
    storage: str | None = None,
    out: str | Path = "runs/sweep",
    overrides: list[str] | None = None,
    pruner: str = "median",
    seed: int = 0,
    progress: bool = True,
    heartbeat: int = HEARTBEAT_S,
) -> dict[str, Any]:
    """Run trials of the study until it has ``n_trials`` finished ones; write best.toml (or
    pareto/ for several objectives) and report/; returns what this worker did."""
    from armrl import jobs
    from armrl.config import load_any, to_toml
    from armrl.runs import atomic_write_text, make_folder

    if n_trials < 1:
        raise ConfigError("--trials", n_trials, "must be >= 1")
    if heartbeat < 1:
        raise ConfigError("--heartbeat", heartbeat, "must be >= 1 s")
    if not 0 <= seed <= MAX_SAMPLER_SEED:
        raise ConfigError("--seed", seed, f"must be 0 to {MAX_SAMPLER_SEED}")
    if study_name is not None and not study_name.strip():
        raise ConfigError("--study", study_name, "must not be empty (leave it out: CONFIG-SPACE)")
    optuna = _optuna()
    from optuna.trial import TrialState

    overrides = list(overrides or [])
    space = load_space(space_path)
    base = check_against(space, config, overrides)
    out = make_folder(out, "--out")
    name = study_name or f"{Path(str(config)).stem}-{Path(space_path).stem}"
    url = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    sampler_seed = seed
    prune = _pruner("none" if space.multi_objective else pruner)
    signature = _signature(to_toml(base), space, overrides)
    attrs = {"config": str(config), "overrides": overrides}
    rdb, study = open_study(url, name, space.directions, signature, attrs, heartbeat)
    bound_metric = (
        not space.multi_objective
        and pruner != "none"
        and space.metrics[0] == "median_trials_to_first_success"
    )
    alive = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING, TrialState.WAITING)
    ran: list[int] = []
    run_s = 0.0

    def objective(trial):
        nonlocal run_s
        everyone = trial.study.get_trials(deepcopy=False)
        before = [t for t in everyone if t.state in alive and t.number < trial.number]
        if len(before) >= n_trials:
            trial.set_user_attr("surplus", True)
            raise _Surplus(f"trial {trial.number}: the study already has {n_trials} trials")
        values = {p.name: p.suggest(trial) for p in space.params}
        sets = [*overrides, *(override(k, v) for k, v in values.items())]
        me = next(t for t in everyone if t.number == trial.number)
        history = _retry_callback().retry_history(me)
        folder = out / "trials" / f"{(history[0] if history else trial.number):04d}"
        trial_config = load_any(config, sets)
        trial.set_user_attr("folder", str(folder))
        trial.set_user_attr("command", trial_command(str(config), sets, folder))
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        observe = (
            _FirstSuccessBound(trial, trial_config.simulated_seconds) if bound_metric else None
        )
        if progress:
            print(f"trial {trial.number}: {' '.join(sets) or '(base config)'}", file=sys.stderr)
        started = time.perf_counter()
        try:
            jobs.run(trial_config, folder, observe=observe, progress=progress)
        finally:
            run_s += time.perf_counter() - started
        summary = json.loads((folder / "summary.json").read_text())
        result = [
            objective_value(summary, m, d)
            for m, d in zip(space.metrics, space.directions, strict=True)
        ]
        trial.set_user_attr("run_wall_clock_s", float(summary.get("wall_clock_s", 0.0)))
        ran.append(trial.number)
        if progress:
            print(
                f"trial {trial.number}: {dict(zip(space.metrics, result, strict=True))}",
                file=sys.stderr,
            )
        return result if space.multi_objective else result[0]

    started = time.perf_counter()
    while True:
        optuna.storages.fail_stale_trials(study)
        trials = study.get_trials(deepcopy=False)
        finished = sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in trials)
        if finished >= n_trials:
            break
        live = sum(t.state in (TrialState.RUNNING, TrialState.WAITING) for t in trials)
        waiting = any(t.state == TrialState.WAITING for t in trials)
        if finished + live >= n_trials and not waiting:
            time.sleep(min(heartbeat, 2.0))  # the rest is running elsewhere: wait for it
            continue
        # Seeded by the study's size: one worker's sweep is the same every time it is run.
        sampler = optuna.samplers.TPESampler(
            seed=sampler_seed * SEED_STRIDE + len(trials), constant_liar=True, multivariate=True
        )
        study = optuna.load_study(study_name=name, storage=rdb, sampler=sampler, pruner=prune)
        study.optimize(objective, n_trials=1, catch=(_Surplus,))
    wall = time.perf_counter() - started
    from armrl.tune.report import write_best, write_report

    files = write_best(study, space, config, out)
    files["report"] = write_report(study, space, out, url)
    stats = {
        "study": name,
        "storage": url,
        "trials_run_here": ran,
        "wall_clock_s": wall,
        "runs_s": run_s,
        "overhead_s": wall - run_s,
        "files": {k: str(v) for k, v in files.items()},
    }
    worker = out / "workers" / f"{socket.gethostname()}-{os.getpid()}.json"
    atomic_write_text(worker, json.dumps(stats, indent=2) + "\n")
    stats["files"]["worker"] = str(worker)
    return stats


class _Surplus(Exception):
    """A trial asked for after the study had its trials (two workers asked at once)."""
