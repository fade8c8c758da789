#!/bin/sh
# Every number of docs/results/learners.md: the presets at their full settings, then the
# SB3 baselines on the same env. Run from the repository root; results land in runs/learners/.
set -e
A=${ARMRL:-.venv/bin/armrl}
$A train --config tracking-exp1 --set stability_iterations=5000 --out runs/learners/tracking-exp1
$A train --config tracking-exp2 --set stability_iterations=5000 --out runs/learners/tracking-exp2
$A train --config examples/tasks/tracking-min-jerk.toml --out runs/learners/tracking-min-jerk
$A train --config examples/tasks/tracking-recorded.toml --out runs/learners/tracking-recorded
$A train --config force-td --out runs/learners/force-td
$A train --config force-td --set 'task.stiffness=[50.0, 300.0]' --set null_control=false --set 'unseen_stiffness=[]' --out runs/learners/force-td-at-50-300
$A train --config force-td --set 'task.stiffness=[1000.0]' --set null_control=false --set 'unseen_stiffness=[]' --out runs/learners/force-td-at-1000
$A train --config force-td-randomized --out runs/learners/force-td-randomized
$A train --config force-td-profile --out runs/learners/force-td-profile
$A evaluate runs/learners/force-td-profile
$A evaluate runs/learners/force-td-profile --set 'task.desired_force={kind="sine", offset=1.0, amplitude=0.3, frequency=0.5}'
$A evaluate runs/learners/force-td-profile --set task.desired_force=1.0
$A evaluate runs/learners/force-td-profile --set task.stiffness=100
$A train --config force-hybrid-pi --out runs/learners/force-hybrid-pi
$A train --config force-hybrid-pid --out runs/learners/force-hybrid-pid
$A baseline sac --seeds 5 --minutes 8 --steps 1000000 --out runs/baseline-sac
$A baseline ppo --seeds 5 --minutes 5 --steps 1000000 --out runs/baseline-ppo
# The 10-seed rows (docs/results/rl.md): wall-clock budgets, so run them on a quiet machine.
$A baseline sac --seeds 10 --minutes 8 --steps 1000000 --out runs/baseline-sac-10
$A baseline ppo --seeds 10 --minutes 5 --steps 1000000 --out runs/baseline-ppo-10
