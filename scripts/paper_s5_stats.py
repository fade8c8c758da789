"""Summarise `armrl one-link` / `armrl two-link` runs: mean ± 95% CI over seeds."""

import json
import sys

from armrl.stats import fmt, section5_rows

for run in sys.argv[1:]:
    summary = json.load(open(f"{run}/summary.json"))
    print(
        f"{run} ({summary['wall_clock_s']:.0f} s wall, {summary['iterations']} iterations, "
        f"{len(summary['seeds'])} seeds)"
    )
    for key, value in section5_rows(summary).items():
        print(f"  {key}: {fmt(*value)} deg")
