"""Markdown tables of docs/results/learners.md from the run folders of
scripts/learners.sh and `armrl baseline` (prints to stdout).

    python scripts/learner_tables.py [runs/learners] [runs/baseline-sac runs/baseline-ppo]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from armrl.report.reproduce import _mean_ci_text, method_cells
from armrl.stats import mean_ci


def _ci(values) -> str:
    v = np.asarray([x for x in values if x is not None], float)
    if v.size == 0:
        return "n/a"
    m, h = mean_ci(v)
    return f"{m:.3f}" + (f" ± {h:.3f}" if np.isfinite(h) else "")


def tracking_table(summary: dict) -> str:
    lines = [
        "| method | after learning (per joint) | unseen cases (per joint) | learning time [s] |",
        "|---|---|---|---|",
    ]
    for key, entry in summary["methods"].items():
        label, ratio, unseen = method_cells(key, entry)
        seconds = entry.get("wall_clock_s", 0.0)
        wall = f"{seconds:.1f}" if seconds > 0 else "- (no learning)"
        lines.append(f"| {label} | {ratio} | {unseen} | {wall} |")
    return "\n".join(lines)


def force_table(summary: dict) -> str:
    lines = [
        "| stiffness [N/m] | learner | seeds with a success | median trials to first success | "
        "final pass | final mean abs(F - Fd) [N] | relapse check pass rate | base alone [N] | "
        "cut | wall clock [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, block in summary["stiffness"].items():
        for learner, entry in block.items():
            c = entry["criteria"]
            rate = c.get("relapse_pass_rate")
            cut = c.get("force_error_cut")
            lines.append(
                f"| {k} | {learner} | {c.get('seeds_with_success', '-')}/{c['seeds']} | "
                f"{c.get('median_trials_to_first_success', '-')} | "
                f"{c['final_pass']}/{c['seeds']} | "
                f"{_mean_ci_text(c['final_force_error_N'])} | "
                f"{_mean_ci_text(rate) if rate else '-'} | "
                f"{entry['base_alone']['mean_abs_force_error_N']:.4f} | "
                f"{_mean_ci_text(cut) if cut else '-'} | {entry['wall_clock_s']:.0f} |"
            )
        unseen = next(iter(block.values())).get("unseen_stiffness") or {}
        for other, rows in unseen.items():
            passed = sum(r["success"] for r in rows)
            lines.append(
                f"| {other} (unseen) | learner | | | {passed}/{len(rows)} | "
                f"{_ci([r['mean_abs_force_error_N'] for r in rows])} | | | | |"
            )
    return "\n".join(lines)


def baseline_table(summaries: dict[str, dict]) -> str:
    lines = [
        "| agent | seeds | env steps per seed | simulated s per seed | wall clock per seed [s] | "
        "env steps/s | seeds with a success | final pass | final mean abs(F - Fd) [N] | "
        "final mean abs(V - Vd) [cm/s] | final survival [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        rows = list(s["seeds"].values())
        lines.append(
            f"| {name} | {len(rows)} | {_ci([r['env_steps'] for r in rows])} | "
            f"{_ci([r['simulated_s'] for r in rows])} | {_ci([r['wall_clock_s'] for r in rows])} | "
            f"{_ci([r['env_steps_per_s'] for r in rows])} | "
            f"{sum(r['first_success_trial'] is not None for r in rows)}/{len(rows)} | "
            f"{sum(r['final']['success'] for r in rows)}/{len(rows)} | "
            f"{_ci([r['final']['mean_abs_force_error_N'] for r in rows])} | "
            f"{_ci([r['final']['mean_abs_velocity_error_cm_s'] for r in rows])} | "
            f"{_ci([r['final']['survival_s'] for r in rows])} |"
        )
    return "\n".join(lines)


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/learners")
    for name in ("tracking-exp1", "tracking-exp2", "tracking-min-jerk", "tracking-recorded"):
        path = root / name / "summary.json"
        if path.is_file():
            summary = json.loads(path.read_text())
            print(f"### {name}\n\n{tracking_table(summary)}\n")
            for key, entry in summary["methods"].items():
                extra = {k: v for k, v in entry.items() if k.startswith(("finite", "stability"))}
                extra.update({k: v for k, v in entry.items() if k == "ratio_after_stability_run"})
                if extra:
                    print(f"- {key}: {extra}")
            print()
    for name in (
        "force-td",
        "force-td-at-50-300",
        "force-td-at-1000",
        "force-td-randomized",
        "force-hybrid-pi",
        "force-hybrid-pid",
    ):
        path = root / name / "summary.json"
        if path.is_file():
            print(f"### {name}\n\n{force_table(json.loads(path.read_text()))}\n")
    baselines = {}
    for folder in sys.argv[2:] or ["runs/baseline-sac", "runs/baseline-ppo"]:
        path = Path(folder) / "summary.json"
        if path.is_file():
            baselines[Path(folder).name] = json.loads(path.read_text())
    if baselines:
        print(f"### baselines\n\n{baseline_table(baselines)}\n")


if __name__ == "__main__":
    main()
