"""Statistics over seeds, as every learning claim is reported: mean and a 95% interval."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np


def mean_ci(values: Sequence[float] | np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and half-width of the normal-approximation 95% confidence interval over ``axis``
    (NaN half-width with a single value)."""
    v = np.asarray(values, dtype=float)
    n = v.shape[axis]
    half = (
        1.96 * v.std(axis=axis, ddof=1) / math.sqrt(n)
        if n > 1
        else np.full_like(v.mean(axis=axis), math.nan)
    )
    return v.mean(axis=axis), half


def summary_ci(values: Sequence[float] | np.ndarray) -> dict[str, float | int | None]:
    """A summary.json entry over seeds: the mean, the 95% half-width (``mean_ci``; None with a
    single value) and the count."""
    v = np.asarray(values, float)
    m, h = mean_ci(v)
    return {"mean": float(m), "ci95": float(h) if np.isfinite(h) else None, "n": int(v.size)}


def fmt(mean: float | np.ndarray, half: float | np.ndarray, digits: int = 3) -> str:
    """'m ± h' (per element, comma-separated, for arrays)."""
    m, h = np.atleast_1d(mean), np.atleast_1d(half)
    return ", ".join(f"{a:.{digits}f} ± {b:.{digits}f}" for a, b in zip(m, h, strict=True))


def section4_rows(summary: Mapping, last: int = 500) -> dict[str, object]:
    """Per-run statistics of an `armrl force-tracking` summary (over seeds)."""
    seeds = list(summary["seeds"].values())
    window = {
        key: [float(np.mean(s[key][-last:])) for s in seeds]
        for key in (
            "survival_s",
            "mean_abs_force_error_N",
            "mean_abs_velocity_error_cm_s",
            "contact_fraction",
        )
    }
    firsts = [s["first_success_trial"] for s in seeds]
    return {
        "n_seeds": len(seeds),
        "last": min(last, summary["trials"]),
        **{key: mean_ci(v) for key, v in window.items()},
        "best_trial_s": (
            min(max(s["survival_s"]) for s in seeds),
            max(max(s["survival_s"]) for s in seeds),
        ),
        "seeds_with_success": sum(f is not None for f in firsts),
    }


def section5_rows(summary: Mapping) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per-run statistics of an `armrl one-link` / `two-link` summary (over seeds)."""
    seeds = list(summary["seeds"].values())
    keys = (
        "baseline_no_disturbance_rms_error_deg",
        "baseline_rms_error_deg",
        "initial_rms_error_deg",
        "final_rms_error_deg",
        "null_control_rms_error_deg",
    )
    return {key: mean_ci([s[key] for s in seeds]) for key in keys}
