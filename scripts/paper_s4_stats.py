"""Summarise `armrl force-tracking` runs: mean ± 95% CI over seeds
(docs/results/paper-section4.md)."""

import json
import sys

from armrl.stats import fmt, section4_rows

for run in sys.argv[1:]:
    summary = json.load(open(f"{run}/summary.json"))
    rows = section4_rows(summary)
    print(f"{run} ({summary['wall_clock_s']:.0f} s wall, {summary['trials']} trials)")
    for key in (
        "survival_s",
        "mean_abs_force_error_N",
        "mean_abs_velocity_error_cm_s",
        "contact_fraction",
    ):
        print(f"  last {rows['last']} trials, {key}: {fmt(*rows[key])}")
    low, high = rows["best_trial_s"]
    print(f"  best trial per seed: {low:.2f} - {high:.2f} s")
    print(f"  seeds with a 10 s trial: {rows['seeds_with_success']}/{rows['n_seeds']}")
