"""The ``armrl`` command. Bad input exits with status 2 and a one-line message, no traceback:
a config field, a command-line option, a file's contents, or an OS error on a path the user
named (missing, not a folder, read-only, no space left). Ctrl-C exits with status 130 and one
line saying how to go on."""

from __future__ import annotations

import argparse
import errno
import sys
from collections.abc import Sequence
from pathlib import Path

from armrl import jobs
from armrl.errors import ConfigError

EXIT_BAD_INPUT = 2
MAX_ANIMATION_S = 3600.0  #: [s] the longest animation asked for (a trial is seconds long)
EXIT_INTERRUPTED = 130  #: 128 + SIGINT, as a shell reports a command stopped by Ctrl-C

#: OS errors that are the user's file system, wherever they are raised (a write's ENOSPC carries
#: no file name); any other OS error is reported when it names the path it is about.
USER_OS_ERRORS = (errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EPERM)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit status 2."""

    def error(self, message: str):
        command = self.prog.removeprefix("armrl").strip()
        self.exit(EXIT_BAD_INPUT, f"armrl: error: {command + ': ' if command else ''}{message}\n")


def _add_config_options(parser: argparse.ArgumentParser, default_out: str) -> None:
    parser.add_argument(
        "--config", help="preset name (e.g. force-td) or TOML file (defaults: paper values)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config field, e.g. --set task.stiffness=300 (repeatable)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(default_out),
        help=f"output folder (default: {default_out})",
    )


def _add_family(sub, job: jobs.Family) -> None:
    """The command that runs a job family: its convenience flags, then the config options."""
    cmd = sub.add_parser(job.command, help=job.help, description=job.description)
    for flag in job.flags:
        if flag.type is None:
            cmd.add_argument(flag.option, action="store_true", help=flag.help)
        else:
            cmd.add_argument(flag.option, type=flag.type, metavar=flag.metavar, help=flag.help)
    _add_config_options(cmd, job.default_out)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="armrl",
        description="Reinforcement-learning control of robot manipulators (Song & Sun).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser(
        "demo",
        help="short simulation of the arm pressing on the circle under force control",
        description="Run the arm on the circle (bore, k = 100 N/m) for 10 s (one trial) under "
        "the conventional normal-force / tangential-velocity controller; write trace.csv, "
        "contact.png, "
        "summary.json and config.toml.",
    )
    demo.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    _add_family(sub, jobs.COMMANDS["simulate"])
    _add_family(sub, jobs.COMMANDS["force-tracking"])
    train = sub.add_parser(
        "train",
        help="train any learner from a preset or config file, or --resume an interrupted run",
        description="Run the job a config names (its `family`: paper-force, paper-one-link, "
        "paper-two-link, force, tracking), e.g. `armrl train --config force-td --out RUN`. "
        "Every run writes one policy file per seed under RUN/policies/. Force runs checkpoint "
        "after every chunk; `--resume RUN` continues an interrupted run and gives exactly the "
        "numbers of an uninterrupted one.",
    )
    train.add_argument("--resume", type=Path, metavar="DIR", help="run folder to continue")
    train.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (--set seeds=N)")
    _add_config_options(train, "runs/train")
    _add_family(sub, jobs.COMMANDS["one-link"])
    _add_family(sub, jobs.COMMANDS["two-link"])
    evaluate = sub.add_parser(
        "evaluate",
        help="deterministic run of every seed's policy, on the trained task or a changed one",
        description="Load RUN/policies/ and run each seed's policy once, deterministically, on "
        "the task it was trained on, changed by --set on its [task] table (e.g. --set "
        "surface=line --set stiffness=200; task.stiffness=200 is the same); write "
        "RUN/evaluations/<name>.json: per seed pass, survival [s], mean |F - Fd| [N], mean "
        "|V - Vd| [cm/s], contact fraction, end reason. Task fields: surface, radius, "
        "stiffness, direction, desired_force, desired_speed, duration, q0_deg, "
        "contact_loss_grace, failure_cost, arm.*.",
    )
    evaluate.add_argument("run", type=Path, help="run folder with policies/")
    evaluate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change the task for the evaluation",
    )
    evaluate.add_argument("--name", help="evaluation file name (default: from the --set values)")
    evaluate.add_argument(
        "--plant",
        default="armrl",
        help="armrl (default) or mujoco: the same arm and surface in MuJoCo, an independent "
        "simulator (force policies; --set mujoco.friction=0.2 etc. change its surface model)",
    )
    evaluate.add_argument(
        "--other-arm",
        action="store_true",
        help="judge a policy trained on an arm file on another arm file (--set "
        "task.arm.model=... task.arm.tip=... task.arm.q0_deg=...): its inputs and action are "
        "in the contact frame; without it another file is refused",
    )
    evaluate.add_argument(
        "--suite",
        metavar="NAME",
        help="judge every policy and the conventional controller alone on a held-out suite "
        "of tasks (a name in armrl/suites/, or a suite file): RUN/evaluations/suite-NAME.json "
        "and .md",
    )
    plot = sub.add_parser(
        "plot",
        help="redraw a run's figures from its files",
        description="Paper force runs: Figs. 4-7 and the force error per trial from "
        "RUN/summary.json and RUN/traces.npz. Force runs (force-td, the hybrids): the force error "
        "and survival per trial from RUN/summary.json.",
    )
    plot.add_argument("run", type=Path, help="run folder")
    animate = sub.add_parser(
        "animate",
        help="GIF of the arm on the surface, with the force: a policy's run, or a paper trial",
        description="For a run with policies/: the deterministic run of one seed's policy on "
        "its trained task, changed by --set like `armrl evaluate` (RUN/seed<N>_<task>.gif; "
        "tracking policies: the arm and, dashed, its desired pose, --group picks the learner; "
        "an arm from a file: in 3D, the force arrow 10 cm at F = Fd). "
        "For a paper `force-tracking` run without them: its best or last trial (--trial). The "
        "planar arm's tip force is drawn at 5 cm per newton.",
    )
    animate.add_argument("run", type=Path, help="run folder")
    animate.add_argument("--seed", type=int, default=0, help="which seed's policy (0)")
    animate.add_argument("--group", help="policies/ subfolder, e.g. k100 (default: the first)")
    animate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change the task, as for evaluate",
    )
    animate.add_argument("--trial", help="paper runs: best (default) or last")
    animate.add_argument("--fps", type=int, default=25, help="frames per second of the GIF")
    animate.add_argument("--seconds", type=float, help="animate at most this much [s]")
    animate.add_argument("--out", type=Path, help="GIF path")
    _add_family(sub, jobs.COMMANDS["force"])
    _add_family(sub, jobs.COMMANDS["force-ppo"])
    _add_family(sub, jobs.COMMANDS["force-sac"])
    _add_family(sub, jobs.COMMANDS["tracking"])
    _add_family(sub, jobs.COMMANDS["tune-gains"])
    baseline = sub.add_parser(
        "baseline",
        help="Stable-Baselines3 SAC or PPO on an armrl env over seeds (needs armrl[baselines])",
        description="Train SB3's SAC or PPO (defaults, one torch thread) on an armrl Gymnasium "
        "env for a fixed budget per seed (env steps and wall-clock minutes, whichever ends "
        "first), then one deterministic episode; write summary.json with the same per-trial "
        "metrics as `armrl force-tracking` (survival [s], |F - Fd| [N], |V - Vd| [cm/s], "
        "contact fraction) and the success criterion (10 s, <= 0.1 N, <= 0.5 cm/s).",
    )
    baseline.add_argument("algorithm", help="sac or ppo")
    baseline.add_argument(
        "--env", default="force-tracking", help="force-tracking (default), one-link or two-link"
    )
    baseline.add_argument("--seeds", type=int, default=5, help="number of seeds 0..N-1 (5)")
    baseline.add_argument(
        "--first-seed", type=int, default=0, help="the first seed: seeds K..K+N-1 (0)"
    )
    baseline.add_argument(
        "--steps", type=int, default=100_000, help="env-step budget per seed (100000)"
    )
    baseline.add_argument(
        "--minutes", type=float, default=20.0, help="wall-clock budget per seed [min] (20)"
    )
    baseline.add_argument(
        "--env-arg",
        dest="env_args",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env keyword, e.g. --env-arg stiffness=300 or --env-arg base=pi (repeatable)",
    )
    baseline.add_argument("--out", type=Path, default=Path("runs/baseline"), help="output folder")
    sweep = sub.add_parser(
        "sweep",
        help="search a config's fields with Optuna; SQLite by default, PostgreSQL to share",
        description="Run trials of an Optuna study (TPE), each an ordinary `armrl train` run "
        "of --config with the trial's values of the fields in --space (folders "
        "DIR/trials/NNNN), until the study has --trials finished trials (complete or pruned) "
        "in all; several workers may run the same command at once. Writes DIR/best.toml "
        "(ready for `armrl train --config`) and DIR/report/ (history, importances, "
        "parallel coordinates, top trials with their commands). A worker killed mid-trial "
        "loses nothing: its trial is run again from its checkpoints by the next worker.",
    )
    sweep.add_argument("--space", required=True, type=Path, help="SPACE.toml: objective, params")
    sweep.add_argument("--trials", required=True, type=int, help="finished trials in the study")
    sweep.add_argument("--study", help="study name (default: CONFIG-SPACE)")
    sweep.add_argument(
        "--storage",
        help="SQLAlchemy URL, e.g. postgresql://user@host:5432/db (default: sqlite DIR/study.db)",
    )
    sweep.add_argument(
        "--pruner",
        default="median",
        help="median (default: stop a trial sure to end worse than the median) or none",
    )
    sweep.add_argument("--seed", type=int, default=0, help="the sampler's seed (0)")
    sweep.add_argument(
        "--heartbeat",
        type=int,
        default=10,
        metavar="SECONDS",
        help="a running trial's heartbeat; after 3 missed, its trial is run again (10)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no per-trial progress")
    _add_config_options(sweep, "runs/sweep")
    reproduce = sub.add_parser(
        "reproduce",
        help="run every paper experiment (paper mode) and write report/ (index.html, README.md)",
        description="Run Section 4 (circle and line, learner and null control) and Section 5 "
        "(experiments 1 and 2) in paper mode over seeds; write a self-contained index.html and "
        "README.md with the paper's claims, our measurements (mean ± 95% CI), the figures and "
        "the command behind each number.",
    )
    reproduce.add_argument(
        "--quick", action="store_true", help="3 seeds, 150 trials, 20/30 iterations (minutes)"
    )
    reproduce.add_argument("--out", type=Path, default=Path("report"), help="report folder")
    return parser


def _print_files(files: dict[str, Path], width: int) -> None:
    for kind, path in files.items():
        print(f"{kind:>{width}}: {path}")


def _job(args: argparse.Namespace) -> int:
    """A family's own command (``armrl force-tracking``, ``armrl one-link``, ...)."""
    job = jobs.COMMANDS[args.command]
    given = {flag.name: getattr(args, flag.name) for flag in job.flags}
    config = jobs.load(job, args.config, args.overrides, given)
    _print_files(jobs.run(config, args.out), job.label_width)
    return 0


def _demo(args: argparse.Namespace) -> int:
    from armrl import config as cfg

    _print_files(jobs.run(cfg.SimulateConfig(), args.out), jobs.FAMILIES["simulate"].label_width)
    return 0


def _train(args: argparse.Namespace) -> int:
    from armrl import config as cfg

    if args.resume is not None:
        if args.config is not None or args.overrides or args.seeds is not None:
            raise ConfigError(
                "--resume",
                str(args.resume),
                "takes no --config or --set: the run continues with its own config.toml",
            )
        files = jobs.resume(args.resume)
    else:
        overrides = [
            *args.overrides,
            *([f"seeds={args.seeds!r}"] if args.seeds is not None else []),
        ]
        files = jobs.run(cfg.load_any(args.config, overrides, default="paper-force"), args.out)
    _print_files(files, 22)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.suite is not None and args.other_arm:
        raise ConfigError("--other-arm", "set", "a suite judges the trained arm: leave it out")
    if args.suite is not None:
        result = jobs.evaluate_suite(args.run, args.suite, args.overrides, args.name, args.plant)
        for group, block in result["groups"].items():
            s = block["summary"]
            passed = ", ".join(f"{v:.0%}" for v in s["pass_fraction_per_seed"].values())
            print(
                f"{group}: {s['tasks']} tasks; tasks passed per seed {passed}; median |F - Fd| "
                f"{s['median_abs_force_error_N']:.4f} N, controller alone "
                f"{s['controller_alone_median_abs_force_error_N']:.4f} N (passes "
                f"{s['controller_alone_pass_fraction']:.0%})"
            )
        print(f"tables: {result['file']}, {result['markdown']}")
        return 0
    result = jobs.evaluate(args.run, args.overrides, args.name, args.plant, args.other_arm)
    for group, block in result["groups"].items():
        if block["kind"] == "tracking":
            ratios = [round(r, 4) for r in block["ratio_mean"]]
            print(f"{group}: RMS error / controller alone {ratios} on {block['task']['case']}")
            continue
        rows = list(block["seeds"].items())
        if "conventional_controller" in block:
            rows.append(("(conventional controller alone)", block["conventional_controller"]))
        for seed, row in rows:
            settle = ""
            if "settling_s" in row:
                for key, word in (("reach_s", "reach"), ("settling_s", "settle")):
                    times = ", ".join("-" if s is None else f"{s:.2f}" for s in row[key])
                    settle += f", {word} [{times}] s"
            label = seed if seed.startswith("(") else f"seed {seed}"
            print(
                f"{group} {label}: {'pass' if row['pass'] else 'fail'}, survived "
                f"{row['survival_s']:.2f} s ({row['end_reason']}), |F - Fd| "
                f"{row['mean_abs_force_error_N']:.3f} N, |V - Vd| "
                f"{row['mean_abs_velocity_error_cm_s']:.2f} cm/s{settle}"
            )
    print(f"evaluation: {result['file']}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    _print_files(jobs.plot(args.run), 22)
    return 0


def _animate(args: argparse.Namespace) -> int:
    from armrl.report.animate import animate_policy, animate_run

    if not 1 <= args.fps <= 100:
        raise ConfigError("--fps", args.fps, "must be between 1 and 100")
    if args.seconds is not None and not (0 < args.seconds <= MAX_ANIMATION_S):
        raise ConfigError("--seconds", args.seconds, f"must be > 0 and <= {MAX_ANIMATION_S:g} s")
    if not args.run.is_dir():
        raise ConfigError("RUN", str(args.run), "no such run folder")
    if args.out is not None:
        if args.out.is_dir():
            raise ConfigError("--out", str(args.out), "is a folder; name the GIF file to write")
        if args.out.parent.exists() and not args.out.parent.is_dir():
            raise ConfigError("--out", str(args.out), f"{args.out.parent} is not a folder")
        args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.trial is not None or not (args.run / "policies").is_dir():
        gif = animate_run(args.run, args.trial or "best", args.out, args.fps, args.seconds)
    else:
        gif = animate_policy(
            args.run, args.seed, args.overrides, args.out, args.fps, args.seconds, args.group
        )
    print(f"animation: {gif}")
    return 0


def _env_kwargs(pairs: Sequence[str]) -> dict:
    import tomllib

    kwargs = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--env-arg", pair, "must be KEY=VALUE")
        try:
            kwargs[key.strip()] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            kwargs[key.strip()] = text
    return kwargs


def _baseline(args: argparse.Namespace) -> int:
    from armrl.baselines import run_baseline

    kwargs = _env_kwargs(args.env_args)
    try:
        files = run_baseline(
            args.algorithm,
            args.out,
            args.env,
            args.seeds,
            args.steps,
            args.minutes,
            kwargs,
            first_seed=args.first_seed,
        )
    except ConfigError as exc:
        if exc.field in kwargs:  # an env keyword the env's task rejected
            raise ConfigError("--env-arg", f"{exc.field}={exc.value!r}", exc.allowed) from None
        raise
    except (TypeError, ValueError) as exc:  # the env's own check of its keywords
        raise ConfigError("--env-arg", kwargs, str(exc).splitlines()[0]) from exc
    for kind, path in files.items():
        print(f"{kind:>10}: {path}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from armrl.tune.sweep import run_sweep

    if args.config is None:
        raise ConfigError("--config", None, "a sweep needs the config it searches around")
    stats = run_sweep(
        args.config,
        args.space,
        args.trials,
        args.study,
        args.storage,
        args.out,
        args.overrides,
        args.pruner,
        args.seed,
        progress=not args.quiet,
        heartbeat=args.heartbeat,
    )
    print(
        f"study {stats['study']} ({stats['storage']}): this worker ran trials "
        f"{stats['trials_run_here']} in {stats['wall_clock_s']:.1f} s"
    )
    for kind, path in stats["files"].items():
        print(f"{kind:>14}: {path}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from armrl.report.reproduce import reproduce

    print(f"report: {reproduce(args.out, quick=args.quick)}")
    return 0


#: The handler of each command that is not a job family's own.
HANDLERS = {
    "demo": _demo,
    "train": _train,
    "evaluate": _evaluate,
    "plot": _plot,
    "animate": _animate,
    "baseline": _baseline,
    "sweep": _sweep,
    "reproduce": _reproduce,
}


def _how_to_go_on(args: argparse.Namespace) -> str:
    """What an interrupted command's user can do next."""
    run = getattr(args, "resume", None) or getattr(args, "out", None)
    if run is None or not (Path(run) / "config.toml").is_file():
        return "nothing was kept; run the command again"
    if (Path(run) / "checkpoints").is_dir():
        return f"continue it with: armrl train --resume {run}"
    return f"{run} is incomplete; run the same command again to redo it"


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return HANDLERS.get(args.command, _job)(args)
    except ConfigError as exc:
        print(f"armrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"armrl: interrupted; {_how_to_go_on(args)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        if exc.filename is None and exc.errno not in USER_OS_ERRORS:
            raise
        where = f"{exc.filename}: " if exc.filename is not None else ""
        print(f"armrl: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
