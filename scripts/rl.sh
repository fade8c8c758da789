#!/bin/sh
# Every JAX PPO and SAC row of docs/results/rl.md: the force-ppo presets at their full settings,
# the profile policy's evaluations and force-sac's 10 seeds. Run from the repository root;
# results land in runs/rl/.
# The TD and SB3 rows come from scripts/learners.sh (docs/results/learners.md).
set -e
A=${ARMRL:-.venv/bin/armrl}
$A train --config force-ppo --out runs/rl/force-ppo
$A train --config force-ppo-randomized --out runs/rl/force-ppo-randomized
$A train --config force-ppo-profile --out runs/rl/force-ppo-profile
$A evaluate runs/rl/force-ppo-profile
$A evaluate runs/rl/force-ppo-profile --set 'task.desired_force={kind="sine", offset=1.0, amplitude=0.3, frequency=0.5}'
$A evaluate runs/rl/force-ppo-profile --set task.desired_force=1.0
$A evaluate runs/rl/force-ppo-profile --set task.stiffness=100
$A train --config force-sac --set seeds_per_group=5 --set null_control=false --out runs/rl/force-sac
