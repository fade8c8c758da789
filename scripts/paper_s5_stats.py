"""Summarise `armrl one-link` / `armrl two-link` runs: mean ± 95% CI over seeds."""

import json
import sys

import numpy as np

for run in sys.argv[1:]:
    s = json.load(open(f"{run}/summary.json"))
    seeds = list(s["seeds"].values())

    def stat(key, seeds=seeds):
        v = np.array([x[key] for x in seeds], dtype=float)
        m, h = v.mean(0), 1.96 * v.std(0, ddof=1) / np.sqrt(len(v))
        return ", ".join(
            f"{a:.3f} ± {b:.3f}" for a, b in zip(np.atleast_1d(m), np.atleast_1d(h), strict=True)
        )

    online_last = [{"v": np.array(x["rms_error_deg"])[-10:].mean(0).tolist()} for x in seeds]
    print(
        f"{run} ({s['wall_clock_s']:.0f} s wall, {s['iterations']} iterations, {len(seeds)} seeds)"
    )
    ctrl = s["controller"].upper()
    print(f"  {ctrl} alone, no disturbance: {stat('baseline_no_disturbance_rms_error_deg')} deg")
    print(f"  {ctrl} alone, disturbed:      {stat('baseline_rms_error_deg')} deg")
    print(f"  compensator before learning (deterministic): {stat('initial_rms_error_deg')} deg")
    print(f"  compensator after learning (deterministic): {stat('final_rms_error_deg')} deg")
    print(
        f"  null control after learning (deterministic): {stat('null_control_rms_error_deg')} deg"
    )
    print(f"  compensator online, last 10 iterations: {stat('v', online_last)} deg")
