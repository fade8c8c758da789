"""Summarise `armrl force-tracking` runs: mean ± 95% CI over seeds (paper-section4.md)."""

import json
import sys

import numpy as np


def ci(values):
    v = np.asarray(values, dtype=float)
    return v.mean(), 1.96 * v.std(ddof=1) / np.sqrt(v.size)


for run in sys.argv[1:]:
    summary = json.load(open(f"{run}/summary.json"))
    seeds = list(summary["seeds"].values())
    last = {
        key: [np.mean(s[key][-500:]) for s in seeds]
        for key in (
            "survival_s",
            "mean_abs_force_error_N",
            "mean_abs_velocity_error_cm_s",
            "contact_fraction",
        )
    }
    best = [max(s["survival_s"]) for s in seeds]
    firsts = [s["first_success_trial"] for s in seeds]
    full = [
        (f, c)
        for s in seeds
        for t, f, c in zip(
            s["survival_s"], s["mean_abs_force_error_N"], s["contact_fraction"], strict=True
        )
        if t >= 10.0 - 1e-6
    ]
    print(f"{run} ({summary['wall_clock_s']:.0f} s wall, {summary['trials']} trials)")
    for key, values in last.items():
        m, h = ci(values)
        print(f"  last 500 trials, {key}: {m:.3f} ± {h:.3f}")
    print(f"  best trial per seed: {min(best):.2f} - {max(best):.2f} s")
    print(f"  seeds with a 10 s trial: {sum(f is not None for f in firsts)}/{len(seeds)} {firsts}")
    if full:
        f, c = np.mean(full, axis=0)
        print(f"  {len(full)} trials of 10 s: mean |F - Fd| {f:.3f} N, contact fraction {c:.2f}")
