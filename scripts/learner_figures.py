"""Figures of docs/results/learners.md: force tracking, every learner against simulated
time (the TD learner, its null control, SB3 SAC and PPO), and the Section 5 learning curves.

    python scripts/learner_figures.py [runs/learners] [docs/results/figures]
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def _on_grid(rows: list[dict], key: str, grid: np.ndarray) -> np.ndarray:
    """Each seed's per-trial ``key`` as a step function of the simulated time so far."""
    out = []
    for r in rows:
        t = np.cumsum(r["survival_s"])
        v = np.asarray(r[key], float)
        if t.size == 0:
            continue
        idx = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
        curve = np.where(grid <= t[-1], v[idx], np.nan)
        out.append(curve)
    return np.asarray(out)


def force_figure(runs: Path, baselines: dict[str, Path], path: Path) -> None:
    curves: dict[str, list[dict]] = {}
    td = json.loads((runs / "force-td" / "summary.json").read_text())["stiffness"]["100"]
    curves["TD actor-critic (armrl)"] = list(td["learner"]["seeds"].values())
    if "null_control" in td:
        curves["null control"] = list(td["null_control"]["seeds"].values())
    for name, folder in baselines.items():
        f = folder / "summary.json"
        if f.is_file():
            curves[name] = list(json.loads(f.read_text())["seeds"].values())
    horizon = max(np.sum(r["survival_s"]) for rows in curves.values() for r in rows)
    grid = np.linspace(1.0, horizon, 600)
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    for i, (name, rows) in enumerate(curves.items()):
        for ax, key in zip(axes, ("mean_abs_force_error_N", "survival_s"), strict=True):
            data = _on_grid(rows, key, grid)
            with np.errstate(all="ignore"):
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    med = np.nanmedian(data, axis=0)
                    lo, hi = np.nanpercentile(data, [10, 90], axis=0)
            ax.plot(grid, med, color=f"C{i}", lw=2, label=f"{name} ({len(rows)} seeds)")
            ax.fill_between(grid, lo, hi, color=f"C{i}", alpha=0.15)
    axes[0].axhline(0.1, color="k", ls="--", lw=1, label="success: 0.1 N")
    axes[0].set(ylabel="mean abs(F - Fd) of a trial [N]", yscale="log")
    axes[1].set(ylabel="time before failure [s]", xlabel="simulated time of learning [s]")
    axes[1].set_xscale("log")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Force tracking (circle, k = 100 N/m, contact loss on): median, 10-90%")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    runs = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/learners")
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "docs/results/figures")
    out.mkdir(parents=True, exist_ok=True)
    baselines = {"SB3 SAC": Path("runs/baseline-sac"), "SB3 PPO": Path("runs/baseline-ppo")}
    force_figure(runs, baselines, out / "learners-force-learning.png")
    for name in ("force-hybrid-pi", "force-hybrid-pid", "force-td"):
        src = runs / name / "force_error_per_trial.png"
        if src.is_file():
            shutil.copy(src, out / f"learners-{name}-force-error.png")
    for exp, joints in (("exp1", 1), ("exp2", 2)):
        for j in range(1, joints + 1):
            src = runs / f"tracking-{exp}" / f"learning_curves_joint{j}.png"
            if src.is_file():
                shutil.copy(src, out / f"learners-tracking-{exp}-joint{j}.png")


if __name__ == "__main__":
    main()
