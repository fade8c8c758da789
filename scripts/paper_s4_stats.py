"""Summarise `armrl force-tracking` runs: mean ± 95% CI over seeds (docs/results/paper-section4.md)."""

import json, sys, numpy as np

for run in sys.argv[1:]:
    s = json.load(open(f"{run}/summary.json"))
    rows = []
    for k, v in s["seeds"].items():
        surv = np.array(v["survival_s"])
        fe = np.array(v["mean_abs_force_error_N"])
        ve = np.array(v["mean_abs_velocity_error_cm_s"])
        cf = np.array(v["contact_fraction"])
        succ = surv >= 10.0 - 1e-6
        rows.append(
            (
                surv[-500:].mean(),
                surv.max(),
                succ.sum(),
                fe[-500:].mean(),
                ve[-500:].mean(),
                cf[-500:].mean(),
                fe[succ].mean() if succ.any() else np.nan,
                cf[succ].mean() if succ.any() else np.nan,
                v["first_success_trial"],
            )
        )
    r = np.array([x[:8] for x in rows], dtype=float)
    firsts = [x[8] for x in rows]
    m = r.mean(0)
    ci = 1.96 * r.std(0, ddof=1) / np.sqrt(len(r))
    print(
        f"{run} ({s['wall_clock_s']:.0f} s wall): last-500 survival {m[0]:.3f} ± {ci[0]:.3f} s; best {r[:, 1].min():.2f}-{r[:, 1].max():.2f} s; "
        f"seeds with a 10 s trial {sum(f is not None for f in firsts)}/10 (first: {firsts}); 10 s trials total {int(r[:, 2].sum())}; "
        f"last-500 |eF| {m[3]:.3f} ± {ci[3]:.3f} N, |eV| {m[4]:.2f} ± {ci[4]:.2f} cm/s, contact {m[5]:.2f} ± {ci[5]:.2f}; "
        f"in 10 s trials: |eF| {np.nanmean(r[:, 6]):.3f} N, contact {np.nanmean(r[:, 7]):.2f}"
    )
