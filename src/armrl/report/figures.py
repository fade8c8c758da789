"""Figures mirroring the paper's (one function per figure), written as PNG."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def per_trial_band(values: Sequence[Sequence[float]], ylabel: str, title: str, log: bool = False):
    """All seeds' per-trial curves (thin), their median (bold) and the 10-90% band."""
    plt = _plt()
    data = np.asarray(values, dtype=float)
    trials = np.arange(1, data.shape[1] + 1)
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for row in data:
        ax.plot(trials, row, color="0.6", lw=0.5, alpha=0.6)
    lo, med, hi = np.nanpercentile(data, [10, 50, 90], axis=0)
    ax.fill_between(trials, lo, hi, color="C0", alpha=0.25, label="10-90% of seeds")
    ax.plot(trials, med, color="C0", lw=2, label=f"median of {data.shape[0]} seeds")
    ax.set(xlabel="trial", ylabel=ylabel, title=title)
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig


def trial_traces(
    traces: dict[str, dict[str, np.ndarray]],
    quantity: str,
    ylabel: str,
    target: float | None,
    title: str,
):
    """Fig. 5/6 style: one quantity over time for the named trials (e.g. best and last)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for name, tr in traces.items():
        n = int(tr["steps"])
        ax.plot(tr["t"][:n], tr[quantity][:n], label=f"{name} trial ({n / 1000:.2f} s)")
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label="desired")
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig


def joint_traces(traces: dict[str, dict[str, np.ndarray]], title: str):
    """Fig. 7 style: joint angles [deg] over time for the named trials."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for i, (name, tr) in enumerate(traces.items()):
        n = int(tr["steps"])
        for j, ls in ((0, "-"), (1, "--")):
            ax.plot(
                tr["t"][:n],
                np.degrees(tr["q"][:n, j]),
                ls,
                color=f"C{i}",
                label=f"θ{j + 1}, {name} trial",
            )
    ax.set(xlabel="time [s]", ylabel="joint angle [deg]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig


def before_after(
    t: np.ndarray,
    desired: np.ndarray | None,
    curves: dict[str, np.ndarray],
    ylabel: str,
    title: str,
):
    """Figs. 10-12 style: named curves over time, with the desired trajectory when given."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    if desired is not None:
        ax.plot(t, desired, "k--", lw=1, label="desired")
    for name, y in curves.items():
        ax.plot(t, y, label=name)
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig


def learning_curves(
    curves: dict[str, np.ndarray], baseline: float | None, xlabel: str, ylabel: str, title: str
):
    """Median and 10-90% band over seeds of each method's per-iteration metric (seeds, iters)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for i, (name, data) in enumerate(curves.items()):
        data = np.asarray(data, dtype=float)
        x = np.arange(1, data.shape[1] + 1)
        lo, med, hi = np.percentile(data, [10, 50, 90], axis=0)
        ax.fill_between(x, lo, hi, color=f"C{i}", alpha=0.2)
        ax.plot(x, med, color=f"C{i}", lw=2, label=f"{name} (median, 10-90% of {data.shape[0]})")
    if baseline is not None:
        ax.axhline(baseline, color="k", ls="--", lw=1, label="controller alone")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig
