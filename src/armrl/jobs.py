"""The job families: for each ``family`` a config can name, its config model, the function that
runs it, the one that evaluates its policies, the one that redraws its figures, the policy kinds
it writes, and the ``armrl`` command that runs it (its default folder and convenience flags).

The CLI, ``armrl.tune`` and ``armrl.report`` run jobs through ``run``, the one way a run folder is
written: under an OS lock on the folder, into a folder that is new, empty, or holds this same job
and configuration (which then continues from its checkpoints). Functions are named as
``"module:attribute"`` and imported when first used, so importing this module is cheap.
"""

from __future__ import annotations

import contextlib
import importlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armrl.errors import ConfigError

EVALUATE = "armrl.train.evaluate:evaluate_run"  #: every training family's evaluator
LOCK = ".lock"  #: the file in a run folder its writer holds an exclusive OS lock on


def resolve(reference: str) -> Any:
    """The object a ``"module:attribute"`` reference names, imported now."""
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True)
class Flag:
    """A convenience option of a family's command: ``--name`` sets config field ``field``."""

    name: str  #: the option without dashes, with underscores (``null_control``)
    help: str
    type: type | None = None  #: None: a switch (store_true)
    metavar: str | None = None
    field: str | None = None  #: the config field (default: ``name``)

    @property
    def option(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def target(self) -> str:
        return self.field or self.name


@dataclass(frozen=True)
class Family:
    """One job family: everything the CLI, the sweep and the report need to run and read it."""

    name: str  #: the configs' ``family`` field
    model: str  #: the config model's name in ``armrl.config``
    runner: str  #: ``runner(out, config, **options) -> {kind: path}``
    command: str  #: the ``armrl`` command that runs it
    help: str
    description: str
    default_out: str
    flags: tuple[Flag, ...] = ()
    options: tuple[str, ...] = ("progress",)  #: keywords the runner takes besides out, config
    evaluator: str | None = EVALUATE  #: ``evaluator(run, overrides, name, plant, other_arm)``
    plotter: str | None = None  #: ``plotter(run) -> {kind: path}`` (``armrl plot``)
    policy_kinds: tuple[str, ...] = ()  #: the ``kind`` of its policy files
    criteria: str | None = None  #: ``criteria(config) -> names`` of its summary's criteria
    resumable: bool = False  #: checkpoints: ``armrl train --resume`` continues it
    label_width: int = 22  #: width of the file kinds its command prints

    @property
    def config_model(self) -> type:
        from armrl import config as cfg

        return getattr(cfg, self.model)


_SEEDS = Flag("seeds", "number of seeds 0..N-1 (default 10)", int)
_S5 = (
    "the controller plus the on-line SRV compensator (Fig. 8), a null control and the controller "
    "alone, over seeds; errors in degrees. Writes summary.json and the figures."
)

FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "simulate",
            "SimulateConfig",
            "armrl.jobs:simulate",
            "simulate",
            "contact simulation under the force controller, any config",
            "Like demo, with every field configurable (see configs/simulate.toml); lengths in m, "
            "masses in kg, stiffness in N/m, time in s, start angles in degrees.",
            "runs/simulate",
            options=(),
            evaluator=None,
            label_width=8,
        ),
        Family(
            "paper-force",
            "ForceTrackingConfig",
            "armrl.experiments.paper_force:run_paper_section4",
            "force-tracking",
            "paper Sec. 4: the SRV learner on force/velocity tracking (Figs 4-7)",
            "Train the paper-mode SRV learner (eqs. 1-12) on the force-tracking task (eq. 17: "
            "Fd = 1 N, Vd = 5 cm/s, k = 100 N/m, 10 s trials, reset to 45°/-45°) over several "
            "seeds; write summary.json (per seed, per trial: survival [s], mean |F - Fd| [N], "
            "mean |V - Vd| [cm/s], contact fraction) and the figures.",
            "runs/force-tracking",
            flags=(
                Flag("path", "circle (default), line, bore or disc", str, field="task.surface"),
                _SEEDS,
                Flag("trials", "trials per seed (default 1000)", int),
                Flag("null_control", "random-sign actor steps (control learner)"),
                Flag(
                    "contact_loss_grace",
                    "fail a trial after F < 0.1 N for this long [s] (default: off, paper mode)",
                    float,
                    "SECONDS",
                    "task.contact_loss_grace",
                ),
            ),
            plotter="armrl.experiments.paper_force:plot_run",
            policy_kinds=("srv-force",),
            resumable=True,
        ),
        *(
            Family(
                f"paper-{name}",
                model,
                "armrl.experiments.paper_tracking:run_section5",
                name,
                f"paper {what}",
                f"Paper {what}: {_S5}",
                f"runs/{name}",
                flags=(
                    _SEEDS,
                    Flag(
                        "iterations",
                        "learning iterations, one run of the trajectory each "
                        f"(default {iterations})",
                        int,
                    ),
                ),
                policy_kinds=("tracking",),
                label_width=26,
            )
            for name, model, what, iterations in (
                (
                    "one-link",
                    "OneLinkConfig",
                    "Sec. 5.1: one link, PID (eq. 22), 3 kg load (Figs 10-11)",
                    100,
                ),
                (
                    "two-link",
                    "TwoLinkConfig",
                    "Sec. 5.2: two links, PD (eq. 25), noise torques (Fig. 12)",
                    180,
                ),
            )
        ),
        Family(
            "force",
            "ForceConfig",
            "armrl.experiments.force:run_force",
            "force",
            "armrl mode: the TD learner on force tracking, alone or on a force controller",
            "Train the TD actor-critic (20 ms blocks, bounded TD(lambda) critic, annealing) on "
            "force tracking with contact loss on, alone (base none) or as the compensator of a "
            "PI/PID force controller, at each configured stiffness [N/m], with its null control; "
            "judge by the success criterion (10 s, |F - Fd| <= 0.1 N, |V - Vd| <= 0.5 cm/s) and "
            "write summary.json and figures. Presets: force-td, force-td-randomized, "
            "force-hybrid-pi, force-hybrid-pid.",
            "runs/force",
            flags=(_SEEDS,),
            options=("progress", "observe"),
            plotter="armrl.jobs:plot_force",
            policy_kinds=("td-force",),
            criteria="armrl.experiments.force:criteria_names",
            resumable=True,
            label_width=14,
        ),
        Family(
            "force-gains",
            "GainTuningConfig",
            "armrl.train.gain_tuning:run_tuning",
            "tune-gains",
            "the conventional force controller's gains chosen over drawn training tasks",
            "Run the damped PID force controller alone on tasks drawn from [train_distribution] "
            "(a training seed), its kp_force, ki_force, kd_normal, kp_speed and ki_speed the "
            "design's times every combination of the listed factors, with each listed soft "
            "start of its speed set point (speed_ramp); keep the one with the largest median "
            "cut of mean |F - Fd| that fails no task the design passes. Writes gains.json, "
            "gains.md and base-gains.toml (a [base_gains] table for a force config). Preset: "
            "force-gains-general.",
            "runs/tune-gains",
            options=(),
            evaluator=None,
            label_width=10,
        ),
        Family(
            "force-ppo",
            "PPOForceConfig",
            "armrl.experiments.ppo_force:run_ppo_force",
            "force-ppo",
            "PPO on force tracking, trained inside one compiled program",
            "Train PPO (clipped surrogate, GAE, Adam; env copies and seeds under vmap inside one "
            "jit) on force tracking with contact loss on, at each configured stiffness [N/m], on "
            "armrl/ForceTracking-v0's rules; judge by the success criterion (10 s, |F - Fd| <= "
            "0.1 N, |V - Vd| <= 0.5 cm/s) and write summary.json, figures and one ppo-force "
            "policy per seed. Presets: force-ppo, force-ppo-randomized, force-ppo-profile.",
            "runs/force-ppo",
            flags=(_SEEDS,),
            plotter="armrl.jobs:plot_force",
            policy_kinds=("ppo-force",),
            criteria="armrl.experiments.ppo_force:criteria_names",
            resumable=True,
            label_width=14,
        ),
        Family(
            "force-sac",
            "SACForceConfig",
            "armrl.experiments.sac_force:run_sac_force",
            "force-sac",
            "SAC on force tracking, trained inside one compiled program",
            "Train SAC (squashed Gaussian actor, twin critics with targets, tuned temperature, "
            "a replay buffer in the carry; env copies and seeds under vmap inside one jit) on "
            "force tracking with contact loss on, at each configured stiffness [N/m], on "
            "armrl/ForceTracking-v0's rules; judge by the success criterion (10 s, |F - Fd| <= "
            "0.1 N, |V - Vd| <= 0.5 cm/s) and write summary.json, figures and one sac-force "
            "policy per seed. Preset: force-sac.",
            "runs/force-sac",
            flags=(_SEEDS,),
            plotter="armrl.jobs:plot_force",
            policy_kinds=("sac-force",),
            criteria="armrl.experiments.sac_force:criteria_names",
            resumable=True,
            label_width=14,
        ),
        Family(
            "tracking",
            "TrackingConfig",
            "armrl.experiments.tracking:run_tracking",
            "tracking",
            "armrl mode, Sec. 5: ILC, FEL, FEL+ILC, TD, computed torque, PID x2/x3",
            "Run the compensators and peers on experiment 1 (one link, PID, 3 kg) or 2 (two "
            "links, PD, noise torques) and report RMS error [deg] as a ratio to the controller "
            "alone, after learning and on unseen moves and loads. Presets: "
            "configs/tracking-exp*.toml.",
            "runs/tracking",
            flags=(_SEEDS, Flag("iterations", "learning runs (default 100)", int)),
            policy_kinds=("tracking",),
            label_width=14,
        ),
    )
}

#: The family a command runs (``armrl force-tracking``: paper-force).
COMMANDS: dict[str, Family] = {f.command: f for f in FAMILIES.values()}


def family(name: str) -> Family:
    """The family of that name; ``ConfigError`` naming the known ones otherwise."""
    if name not in FAMILIES:
        raise ConfigError("family", name, f"allowed: {', '.join(sorted(FAMILIES))}")
    return FAMILIES[name]


def flag_overrides(job: Family, overrides: list[str], given: dict[str, Any]) -> list[str]:
    """``--set`` overrides for the convenience flags that were given (they win over
    ``--config``); ``given`` maps a flag's name to its value (None or False: not given)."""
    overrides = list(overrides)
    for flag in job.flags:
        value = given.get(flag.name)
        if value is not None and value is not False:
            text = "true" if value is True else repr(value)
            overrides.append(f"{flag.target}={text}")
    return overrides


def load(job: Family, path: str | None, overrides: list[str], given: dict[str, Any]):
    """The family's config from ``--config``, ``--set`` and its flags; an error in a field a flag
    sets under another name names the flag (``--path``, not ``task.surface``)."""
    from armrl import config as cfg

    try:
        return cfg.load(job.config_model, path, flag_overrides(job, overrides, given))
    except ConfigError as exc:
        flag = next((f for f in job.flags if f.field and f.field == exc.field), None)
        if flag is None or given.get(flag.name) is None:
            raise
        raise ConfigError(flag.option, exc.value, exc.allowed) from None


def run_config(path: Path, field: str = "RUN", default: str | None = None):
    """The config of the run in folder ``path``: its config.toml, whose ``family`` says the job
    (``default`` where it names none); ``ConfigError`` if it is missing or damaged."""
    from armrl import config as cfg

    where = Path(path) / "config.toml"
    if not Path(path).is_dir():
        raise ConfigError(field, str(path), "no such run folder")
    if not where.is_file():
        raise ConfigError(field, str(path), "has no config.toml (not a run?)")
    try:
        return cfg.load_any(where, default=default)
    except (ConfigError, UnicodeDecodeError) as exc:
        # the reader's error about the file itself says what is wrong with it, not its name again
        itself = isinstance(exc, ConfigError) and str(exc.value) == str(where)
        why = exc.allowed if itself else str(exc)
        raise ConfigError(field, str(path), f"the run's config.toml is damaged: {why}") from None


def _held_files(out: Path) -> str:
    """The names in ``out`` besides its lock, the first three shown ("": none)."""
    entries = sorted(p.name for p in out.iterdir() if p.name != LOCK)
    return ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")


def _holds(out: Path, config, job: Family) -> str | None:
    """What ``out`` holds that is not a run of ``config`` (None: nothing, or that run)."""
    from armrl import config as cfg

    shown = _held_files(out)
    if not shown:
        return None
    if not (out / "config.toml").is_file():
        return f"holds files that are not an armrl run ({shown}); choose a new or empty folder"
    try:
        held = cfg.load_any(out / "config.toml")
    except (ConfigError, UnicodeDecodeError) as exc:
        return f"holds a run whose config.toml is damaged ({exc}); choose a new folder"
    if held.family != config.family:
        return f"holds a {held.family} run, not a {config.family} one; choose a new folder"
    if held != config:
        again = ", or `armrl train --resume` that run" if job.resumable else ""
        return f"holds a {held.family} run of another configuration; choose a new folder{again}"
    return None


def _remove_partial_writes(out: Path) -> None:
    """Delete the temporary files of atomic writes that a killed job left in its run folder
    (``.NAME.XXXX.tmp``, ``armrl.runs.atomic_write_bytes``); called under the folder's lock,
    so no live writer owns them."""
    for tmp in out.rglob(".*.tmp"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def _locked(out: Path, field: str) -> Iterator[bool]:
    """An exclusive OS lock on ``out/.lock`` for this writer (a second one gets ``ConfigError``
    at once), the folder made where it was not; yields whether it existed before."""
    import fcntl

    from armrl.runs import make_folder

    existed = out.is_dir()
    make_folder(out, field)
    try:
        handle = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise ConfigError(field, str(out), f"cannot write there ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(field, str(out), "is being written by another armrl job") from None
        yield existed
    finally:
        os.close(handle)


def _forget(out: Path, existed: bool, written: tuple[str, ...] = ()) -> None:
    """Leave ``out`` as it was before a job that failed having written only ``written``."""
    if set(os.listdir(out)) <= {LOCK, *written}:
        for name in (*written, LOCK):
            (out / name).unlink(missing_ok=True)
        if not existed:
            out.rmdir()


@contextlib.contextmanager
def claimed(out: Path, config, field: str = "--out") -> Iterator[bool]:
    """Hold folder ``out`` for the run of ``config``: ``_locked``, then ``out`` must be new,
    empty, or hold this same job and configuration; yields whether it was new. A new folder
    gets its config.toml first (a run killed at any point is resumable); if the job fails
    before writing anything else, the folder is left as it was."""
    from armrl import config as cfg
    from armrl.runs import atomic_write_text

    out = Path(out)
    with _locked(out, field) as existed:
        held = _holds(out, config, family(config.family))
        if held is not None:
            raise ConfigError(field, str(out), held)
        new = not (out / "config.toml").is_file()
        if new:
            atomic_write_text(out / "config.toml", cfg.to_toml(config))
        else:
            _remove_partial_writes(out)
        try:
            yield new
        except BaseException:
            if new:
                _forget(out, existed, ("config.toml",))
            raise


@contextlib.contextmanager
def claimed_new(
    out: Path,
    field: str = "--out",
    same_run: Callable[[Path], bool] | None = None,
    written: tuple[str, ...] = (),
) -> Iterator[Path]:
    """Hold ``out`` for a writer with no config.toml (``armrl baseline``): ``_locked``, and
    nothing else in the folder unless ``same_run(out)`` says it holds this same job, unfinished
    (which then continues), so no run is written over; if the job fails having written nothing
    but ``written``, the folder is left as it was."""
    out = Path(out)
    with _locked(out, field) as existed:
        shown = _held_files(out)
        if shown and not (same_run is not None and same_run(out)):
            raise ConfigError(field, str(out), f"holds files ({shown}); choose a new folder")
        try:
            yield out
        except BaseException:
            _forget(out, existed, written)
            raise


def run(
    config,
    out: Path | str,
    *,
    observe: Callable | None = None,
    progress: bool = True,
    field: str = "--out",
) -> dict[str, Path]:
    """Run the job ``config.family`` names into folder ``out`` (``claimed``: locked, and new or
    this same run, which then continues from its checkpoints). ``observe(index, carry, done,
    total)`` is called after every training chunk of a family that streams them (``armrl
    sweep``'s pruning); ``field`` is the option named in errors about the folder."""
    job = family(config.family)
    options = {"progress": progress, "observe": observe}
    if observe is not None and "observe" not in job.options:
        raise ConfigError("family", job.name, "its runs do not report training chunks")
    runner = resolve(job.runner)
    with claimed(Path(out), config, field):
        return runner(Path(out), config, **{k: options[k] for k in job.options})


def resume(folder: Path) -> dict[str, Path]:
    """Continue the interrupted run in ``folder`` with its own config.toml."""
    config = run_config(folder, "--resume")
    if not family(config.family).resumable:
        raise ConfigError("--resume", str(folder), f"a {config.family} run has no checkpoints")
    return run(config, folder, field="--resume")


def evaluate(
    run_folder: Path, overrides: list[str], name: str | None, plant: str, other_arm: bool = False
) -> dict:
    """``armrl evaluate``: the run's family's evaluator (every family with policies shares
    ``armrl.train.evaluate.evaluate_run``, which reads each policy file's kind)."""
    if name is not None and (
        not name or name.startswith(".") or Path(name).name != name or "\\" in name
    ):
        raise ConfigError("--name", name, "must be a plain file name (no folders, no leading .)")
    if not Path(run_folder).is_dir():
        raise ConfigError("RUN", str(run_folder), "no such run folder")
    evaluator = EVALUATE
    with contextlib.suppress(ConfigError):  # no or a bad config.toml: its policy files tell
        config = run_config(run_folder)
        evaluator = family(config.family).evaluator
    if evaluator is None:
        raise ConfigError("RUN", str(run_folder), f"a {config.family} run has no policies")
    return resolve(evaluator)(run_folder, overrides, name, plant, other_arm)


def evaluate_suite(
    run_folder: Path, suite: str, overrides: list[str], name: str | None, plant: str
) -> dict:
    """``armrl evaluate RUN --suite NAME``: ``armrl.train.suite.evaluate_suite``."""
    from armrl.train.suite import evaluate_suite as run_suite

    if overrides:
        raise ConfigError("--set", overrides[0], "a suite sets its own tasks; leave out --set")
    if name is not None:
        raise ConfigError("--name", name, "a suite's tables are named for it (suite-NAME)")
    if not Path(run_folder).is_dir():
        raise ConfigError("RUN", str(run_folder), "no such run folder")
    return run_suite(Path(run_folder), suite, plant)


def plot(run_folder: Path) -> dict[str, Path]:
    """``armrl plot``: redraw a run's figures with its family's plotter."""
    config = run_config(run_folder, default="paper-force")
    plotter = family(config.family).plotter
    if plotter is None:
        raise ConfigError(
            "RUN", str(run_folder), f"a {config.family} run draws its figures when it runs"
        )
    try:
        return resolve(plotter)(Path(run_folder))
    except ConfigError:  # a file the plotter read is damaged: its own one line
        raise
    except (KeyError, TypeError, IndexError, AttributeError, ValueError) as exc:
        # The figures are drawn from the run's files alone: a shape they do not have is the
        # files' damage (an edited or truncated summary.json), not a failure of the plotter.
        what = f"it has no {exc.args[0]!r}" if isinstance(exc, KeyError) and exc.args else exc
        raise ConfigError(
            "RUN", str(run_folder), f"summary.json is not a {config.family} run's summary: {what}"
        ) from None


def simulate(out: Path, config) -> dict[str, Path]:
    """The simulate family's runner (``armrl.experiments.contact.simulate``)."""
    from armrl.experiments import contact

    return contact.simulate(config, Path(out))


def plot_force(run_folder: Path) -> dict[str, Path]:
    """The force family's plotter: its figures from summary.json."""
    from armrl.experiments.force import draw_force_figures
    from armrl.runs import read_summary

    return draw_force_figures(run_folder, read_summary(run_folder))
