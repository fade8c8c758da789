#!/bin/sh
# Every number of docs/results/beyond-the-paper.md: the presets at their full settings, then the
# SB3 baselines on the same env. Run from the repository root; results land in runs/beyond/.
set -e
A=${ARMRL:-.venv/bin/armrl}
$A beyond-tracking --config configs/beyond-tracking-exp1.toml --set stability_iterations=5000 --out runs/beyond/tracking-exp1
$A beyond-tracking --config configs/beyond-tracking-exp2.toml --set stability_iterations=5000 --out runs/beyond/tracking-exp2
$A beyond-force --config configs/beyond-force-td.toml --out runs/beyond/force-td
$A beyond-force --config configs/beyond-force-td.toml --set 'stiffness=[50.0, 300.0]' --set null_control=false --set 'unseen_stiffness=[]' --out runs/beyond/force-td-at-50-300
$A beyond-force --config configs/beyond-force-td.toml --set 'stiffness=[1000.0]' --set null_control=false --set 'unseen_stiffness=[]' --out runs/beyond/force-td-at-1000
$A beyond-force --config configs/beyond-force-td-randomized.toml --out runs/beyond/force-td-randomized
$A beyond-force --config configs/beyond-force-hybrid-pi.toml --out runs/beyond/force-hybrid-pi
$A beyond-force --config configs/beyond-force-hybrid-pid.toml --out runs/beyond/force-hybrid-pid
