"""The ``armrl`` command. Bad input exits with status 2 and a one-line message, no traceback."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from armrl.errors import ConfigError

EXIT_BAD_INPUT = 2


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    simulate = sub.add_parser(
        "simulate",
        help="contact simulation under the force controller, any config",
        description="Like demo, with every field configurable (see configs/simulate.toml); "
        "lengths in m, masses in kg, stiffness in N/m, time in s, start angles in degrees.",
    )
    _add_config_options(simulate, "runs/simulate")
    force = sub.add_parser(
        "force-tracking",
        help="paper Sec. 4: the SRV learner on force/velocity tracking (Figs 4-7)",
        description="Train the paper-mode SRV learner (eqs. 1-12) on the force-tracking task "
        "(eq. 17: Fd = 1 N, Vd = 5 cm/s, k = 100 N/m, 10 s trials, reset to 45°/-45°) over "
        "several seeds; write summary.json (per seed, per trial: survival [s], mean |F - Fd| "
        "[N], mean |V - Vd| [cm/s], contact fraction) and the figures.",
    )
    force.add_argument("--path", help="circle (default), line, bore or disc")
    force.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (default 10)")
    force.add_argument("--trials", type=int, help="trials per seed (default 1000)")
    force.add_argument(
        "--null-control", action="store_true", help="random-sign actor steps (control learner)"
    )
    force.add_argument(
        "--contact-loss-grace",
        type=float,
        metavar="SECONDS",
        help="fail a trial after F < 0.1 N for this long [s] (default: off, paper mode)",
    )
    _add_config_options(force, "runs/force-tracking")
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
    for name, number, what, iterations in (
        ("one-link", 1, "Sec. 5.1: one link, PID (eq. 22), 3 kg load (Figs 10-11)", 100),
        ("two-link", 2, "Sec. 5.2: two links, PD (eq. 25), noise torques (Fig. 12)", 180),
    ):
        cmd = sub.add_parser(
            name,
            help=f"paper {what}",
            description=f"Paper {what}: the controller plus the on-line SRV compensator "
            "(Fig. 8), a null control and the controller alone, over seeds; errors in degrees. "
            "Writes summary.json and the figures.",
        )
        cmd.set_defaults(experiment=number)
        cmd.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (default 10)")
        cmd.add_argument(
            "--iterations",
            type=int,
            help=f"learning iterations, one run of the trajectory each (default {iterations})",
        )
        _add_config_options(cmd, f"runs/{name}")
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
        "tracking policies: the arm and, dashed, its desired pose, --group picks the learner). "
        "For a paper `force-tracking` run without them: its best or last trial (--trial). The "
        "tip force is drawn at 5 cm per newton.",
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
    force_parser = sub.add_parser(
        "force",
        help="armrl mode: the TD learner on force tracking, alone or on a force controller",
        description="Train the TD actor-critic (20 ms blocks, bounded TD(lambda) critic, "
        "annealing) on force tracking with contact loss on, alone (base none) or as the "
        "compensator of a PI/PID force controller, at each configured stiffness [N/m], with its "
        "null control; judge by the success criterion (10 s, |F - Fd| <= 0.1 N, |V - Vd| <= "
        "0.5 cm/s) and write summary.json and figures. Presets: force-td, force-td-randomized, "
        "force-hybrid-pi, force-hybrid-pid.",
    )
    force_parser.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (default 10)")
    _add_config_options(force_parser, "runs/force")
    tracking_parser = sub.add_parser(
        "tracking",
        help="armrl mode, Sec. 5: ILC, FEL, FEL+ILC, TD, computed torque, PID x2/x3",
        description="Run the compensators and peers on experiment 1 (one link, PID, 3 kg) or 2 "
        "(two links, PD, noise torques) and report RMS error [deg] as a ratio to the controller "
        "alone, after learning and on unseen moves and loads. Presets: "
        "configs/tracking-exp*.toml.",
    )
    tracking_parser.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (default 10)")
    tracking_parser.add_argument("--iterations", type=int, help="learning runs (default 100)")
    _add_config_options(tracking_parser, "runs/tracking")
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


def _run(args: argparse.Namespace) -> int:
    from armrl import config as cfg
    from armrl.experiments import contact as experiments

    if args.command == "force-tracking":
        return _force_tracking(args)
    if args.command in ("one-link", "two-link"):
        return _section5(args)
    if args.command == "train":
        return _train(args)
    if args.command == "evaluate":
        from armrl.train.evaluate import evaluate_run

        result = evaluate_run(args.run, args.overrides, args.name, args.plant)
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
    if args.command == "plot":
        for kind, path in _plot(args.run).items():
            print(f"{kind:>22}: {path}")
        return 0
    if args.command == "animate":
        from armrl.report.animate import animate_policy, animate_run

        if not 1 <= args.fps <= 100:
            raise ConfigError("--fps", args.fps, "must be between 1 and 100")
        if args.trial is not None or not (args.run / "policies").is_dir():
            gif = animate_run(args.run, args.trial or "best", args.out, args.fps, args.seconds)
        else:
            gif = animate_policy(
                args.run, args.seed, args.overrides, args.out, args.fps, args.seconds, args.group
            )
        print(f"animation: {gif}")
        return 0
    if args.command in ("force", "tracking"):
        from armrl.experiments.force import run_force
        from armrl.experiments.tracking import run_tracking

        force = args.command == "force"
        model = cfg.ForceConfig if force else cfg.TrackingConfig
        flags = ("seeds",) if force else ("seeds", "iterations")
        config = cfg.load(model, args.config, _flag_overrides(args, flags))
        files = (run_force if force else run_tracking)(args.out, config)
        for kind, path in files.items():
            print(f"{kind:>14}: {path}")
        return 0
    if args.command == "baseline":
        return _baseline(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "reproduce":
        from armrl.report import reproduce

        print(f"report: {reproduce(args.out, quick=args.quick)}")
        return 0
    if args.command == "demo":
        config = cfg.SimulateConfig()
    else:
        config = cfg.load(cfg.SimulateConfig, args.config, args.overrides)
    files = experiments.simulate(config, args.out)
    for kind, path in files.items():
        print(f"{kind:>8}: {path}")
    return 0


def _plot(run: Path) -> dict[str, Path]:
    import json

    from armrl import config as cfg

    if not (run / "config.toml").is_file():
        raise ConfigError("RUN", str(run), "has no config.toml (not a run?)")
    config = cfg.load_any(run / "config.toml", default="paper-force")
    if config.family == "paper-force":
        from armrl.experiments.paper_force import plot_run

        return plot_run(run)
    if config.family != "force":
        raise ConfigError("RUN", str(run), f"a {config.family} run draws its figures when it runs")
    from armrl.experiments.force import draw_force_figures

    try:
        summary = json.loads((run / "summary.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError("RUN", str(run), f"summary.json missing or unreadable ({exc})") from None
    return draw_force_figures(run, summary)


def _flag_overrides(
    args: argparse.Namespace, flags: Sequence[str], fields: dict[str, str] | None = None
) -> list[str]:
    """``--set`` overrides for the convenience flags that were given (they win over --config);
    ``fields`` names the config field of a flag where it differs (``path``: ``task.surface``)."""
    overrides = list(args.overrides)
    for flag in flags:
        value = getattr(args, flag)
        if value is not None and value is not False:
            text = "true" if value is True else repr(value)
            overrides.append(f"{(fields or {}).get(flag, flag)}={text}")
    return overrides


def _force_tracking(args: argparse.Namespace) -> int:
    from armrl import config as cfg
    from armrl.experiments.paper_force import run_paper_section4

    flags = ("path", "seeds", "trials", "null_control", "contact_loss_grace")
    fields = {"path": "task.surface", "contact_loss_grace": "task.contact_loss_grace"}
    overrides = _flag_overrides(args, flags, fields)
    try:
        config = cfg.load(cfg.ForceTrackingConfig, args.config, overrides)
    except ConfigError as exc:
        flag = {field: flag for flag, field in fields.items()}.get(exc.field)
        if flag is None or getattr(args, flag) is None:
            raise
        raise ConfigError(f"--{flag.replace('_', '-')}", exc.value, exc.allowed) from None
    files = run_paper_section4(args.out, config)
    for kind, path in files.items():
        print(f"{kind:>22}: {path}")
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
        if not (args.resume / "config.toml").is_file():
            raise ConfigError("--resume", str(args.resume), "has no config.toml (not a run?)")
        config = cfg.load_any(args.resume / "config.toml", default="paper-force")
        if config.family not in ("paper-force", "force"):
            raise ConfigError(
                "--resume", str(args.resume), f"a {config.family} run has no checkpoints"
            )
        out = args.resume
    else:
        overrides = _flag_overrides(args, ("seeds",))
        config, out = cfg.load_any(args.config, overrides, default="paper-force"), args.out
    files = run_config(config, out)
    for kind, path in files.items():
        print(f"{kind:>22}: {path}")
    return 0


def run_config(config, out: Path, observe=None, progress: bool = True) -> dict[str, Path]:
    """Run the job a config's ``family`` names, into ``out``. ``observe(index, carry, done,
    total)`` is called after every training chunk of a force run (``armrl sweep``'s pruning)."""
    if config.family == "paper-force":
        from armrl.experiments.paper_force import run_paper_section4

        return run_paper_section4(out, config)
    if config.family in ("paper-one-link", "paper-two-link"):
        from armrl.experiments.paper_tracking import run_section5

        return run_section5(out, config)
    if config.family == "force":
        from armrl.experiments.force import run_force

        return run_force(out, config, progress=progress, observe=observe)
    if config.family == "tracking":
        from armrl.experiments.tracking import run_tracking

        return run_tracking(out, config)
    from armrl.experiments import contact

    return contact.simulate(config, Path(out))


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
            args.algorithm, args.out, args.env, args.seeds, args.steps, args.minutes, kwargs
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


def _section5(args: argparse.Namespace) -> int:
    from armrl import config as cfg
    from armrl.experiments.paper_tracking import run_section5

    model = cfg.OneLinkConfig if args.experiment == 1 else cfg.TwoLinkConfig
    config = cfg.load(model, args.config, _flag_overrides(args, ("seeds", "iterations")))
    files = run_section5(args.out, config)
    for kind, path in files.items():
        print(f"{kind:>26}: {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except ConfigError as exc:
        print(f"armrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
