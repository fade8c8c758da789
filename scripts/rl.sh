#!/bin/sh
# Every JAX PPO number of docs/results/rl.md: the force-ppo presets at their full settings and
# the profile policy's evaluations. Run from the repository root; results land in runs/rl/.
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
