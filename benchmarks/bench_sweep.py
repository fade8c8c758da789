"""What ``armrl sweep`` costs beyond its trials, and how two workers share one study.

    python benchmarks/bench_sweep.py [--trials 8] [--seconds 300]

Runs the same small sweep (``force-td`` at 100 N/m, 2 seeds, ``--seconds`` simulated s per
trial, the actor step searched) three times, each a fresh SQLite study: one worker pinned to
core 0, then two workers pinned to cores 0 and 1 at once. Prints the one worker's time outside
its training runs (Optuna, the storage, the report) as a share of its runs' time, and the two
workers' wall clock as a ratio of the one's. Goals (docs/benchmarks.md): overhead <= 5% of a
trial's wall clock; two workers finish the trials in <= 0.6x the wall clock of one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPACE = """
[objective]
metric = "final_force_error_N"
direction = "minimize"
[params]
"learner.alpha" = { low = 1e-3, high = 4e-3, log = true }
"""


def workers(cores: list[int], trials: int, seconds: float, folder: Path) -> tuple[float, list]:
    """Wall clock [s] until every worker (one per core, pinned) is done, and their reports."""
    folder.mkdir(parents=True, exist_ok=True)
    space = folder / "space.toml"
    space.write_text(SPACE)
    out = folder / "sweep"
    command = [
        sys.executable, "-m", "armrl.cli", "sweep", "--config", "force-td", "--space", str(space),
        "--trials", str(trials), "--out", str(out), "--quiet", "--pruner", "none",
        "--set", f"simulated_seconds={seconds}", "--set", "seeds=2",
        "--set", "null_control=false", "--set", "unseen_stiffness=[]",
    ]  # fmt: skip
    env = {**os.environ, "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false"}
    started = time.perf_counter()
    procs = [
        subprocess.Popen(["taskset", "-c", str(c), *command], env=env, stdout=subprocess.DEVNULL)
        for c in cores
    ]
    for p in procs:
        if p.wait() != 0:
            raise SystemExit(f"a worker failed (exit {p.returncode})")
    wall = time.perf_counter() - started
    return wall, [json.loads(p.read_text()) for p in sorted((out / "workers").glob("*.json"))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=300.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one_wall, (one,) = workers([0], args.trials, args.seconds, Path(tmp) / "one")
        two_wall, two = workers([0, 1], args.trials, args.seconds, Path(tmp) / "two")
    per_trial = one["runs_s"] / args.trials
    overhead = one["overhead_s"] / args.trials
    print(f"{args.trials} trials of force-td at 100 N/m, 2 seeds x {args.seconds:g} s each")
    print(
        f"one worker:  {one_wall:7.1f} s wall, runs {one['runs_s']:.1f} s "
        f"({per_trial:.2f} s a trial), outside them {one['overhead_s']:.2f} s "
        f"({overhead:.2f} s a trial, {100 * overhead / per_trial:.1f}% of a trial; goal <= 5%)"
    )
    split = [len(w["trials_run_here"]) for w in two]
    print(
        f"two workers: {two_wall:7.1f} s wall, trials {split}; "
        f"{two_wall / one_wall:.2f}x one worker's wall clock (goal <= 0.6x)"
    )


if __name__ == "__main__":
    main()
