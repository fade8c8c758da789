"""The ``armrl`` command. Bad input exits with status 2 and a one-line message, no traceback."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from armrl.errors import ConfigError

EXIT_BAD_INPUT = 2


def _add_config_options(parser: argparse.ArgumentParser, default_out: str) -> None:
    parser.add_argument("--config", type=Path, help="TOML config file (defaults: paper values)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config field, e.g. --set surface.stiffness=300 (repeatable)",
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
    return parser


def _run(args: argparse.Namespace) -> int:
    from armrl import config as cfg
    from armrl import experiments

    if args.command == "demo":
        config = cfg.SimulateConfig()
    else:
        config = cfg.load(cfg.SimulateConfig, args.config, args.overrides)
    files = experiments.simulate(config, args.out)
    for kind, path in files.items():
        print(f"{kind:>8}: {path}")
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
