"""The sim-to-sim tables of docs/results/mujoco.md: every preset's policies judged by armrl's
simulator and by MuJoCo, side by side (runs evaluated first by scripts/mujoco_evaluations.sh).

    python scripts/mujoco_tables.py [runs/mujoco]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def _load(run: Path, name: str) -> dict:
    return json.loads((run / "evaluations" / f"{name}.json").read_text())["groups"]


def _cell(seeds: dict) -> tuple[str, str]:
    """Passes over seeds, and the mean (range) of mean |F - Fd| [N]."""
    errors = [s["mean_abs_force_error_N"] for s in seeds.values()]
    passed = sum(s["pass"] for s in seeds.values())
    spread = f"{np.mean(errors):.3f} ({min(errors):.3f}-{max(errors):.3f})"
    return f"{passed}/{len(seeds)}", spread


def force_rows(run: Path, label: str, names: list[tuple[str, str]]) -> list[str]:
    rows = []
    for title, name in names:
        ours, theirs = _load(run, name), _load(run, f"{name}-mujoco")
        for group, block in ours.items():
            a, b = block["seeds"], theirs[group]["seeds"]
            pa, ea = _cell(a)
            pb, eb = _cell(b)
            rows.append(f"| {label} | {group} | {title} | {pa} | {ea} | {pb} | {eb} |")
    return rows


def tracking_rows(run: Path, label: str, names: list[str]) -> list[str]:
    rows = []
    for name in names:
        ours, theirs = _load(run, name), _load(run, f"{name}-mujoco")
        for group, block in ours.items():
            a = ", ".join(f"{r:.3f}" for r in block["ratio_mean"])
            b = ", ".join(f"{r:.3f}" for r in theirs[group]["ratio_mean"])
            case = block["task"]["case"]
            rows.append(f"| {label} | {group} | {case} | {a} | {b} |")
    return rows


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/mujoco")
    print("| preset | policies | judged at | armrl: pass | armrl: mean abs(F - Fd) [N] | "
          "MuJoCo: pass | MuJoCo: mean abs(F - Fd) [N] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    stiff = [("trained", "trained")] + [(f"{k} N/m", f"stiffness-{k}") for k in (50, 300, 1000)]
    for line in force_rows(root / "force-td", "force-td", stiff):
        print(line)
    rand = [(f"{k} N/m", f"stiffness-{k}") for k in (50, 100, 300, 1000)]
    for line in force_rows(root / "force-td-randomized", "force-td-randomized", rand):
        print(line)
    for line in force_rows(root / "force-td-profile", "force-td-profile", [("trained", "trained")]):
        print(line)
    for base in ("pi", "pid"):
        for line in force_rows(root / f"force-hybrid-{base}", f"force-hybrid-{base}",
                               [("trained", "trained")]):  # fmt: skip
            print(line)
    print()
    print("| preset | compensator | case | armrl: RMS / controller alone | MuJoCo: the same |")
    print("|---|---|---|---|---|")
    for line in tracking_rows(root / "tracking-exp1", "tracking-exp1",
                              ["trained", "case-reversed_move", "case-load_0kg"]):  # fmt: skip
        print(line)
    for line in tracking_rows(root / "tracking-exp2", "tracking-exp2",
                              ["trained", "case-wave_60deg_0.75Hz"]):  # fmt: skip
        print(line)


if __name__ == "__main__":
    main()
