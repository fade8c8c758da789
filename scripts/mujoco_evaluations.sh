#!/bin/sh
# Every preset's policies judged in armrl and in MuJoCo (docs/results/mujoco.md), then the table.
# Trains the presets first into runs/mujoco/ (the null controls off: they are not judged here).
set -e
A=${ARMRL:-.venv/bin/armrl}
R=runs/mujoco
$A train --config force-td --out $R/force-td
$A train --config force-td-randomized --out $R/force-td-randomized
$A train --config force-td-profile --out $R/force-td-profile
$A train --config force-hybrid-pi --set null_control=false --out $R/force-hybrid-pi
$A train --config force-hybrid-pid --set null_control=false --out $R/force-hybrid-pid
$A train --config tracking-exp1 --out $R/tracking-exp1
$A train --config tracking-exp2 --out $R/tracking-exp2
for plant in armrl mujoco; do
  $A evaluate $R/force-td --plant $plant
  for k in 50 300 1000; do $A evaluate $R/force-td --plant $plant --set task.stiffness=$k; done
  for k in 50 100 300 1000; do $A evaluate $R/force-td-randomized --plant $plant --set task.stiffness=$k; done
  $A evaluate $R/force-td-profile --plant $plant
  $A evaluate $R/force-hybrid-pi --plant $plant
  $A evaluate $R/force-hybrid-pid --plant $plant
  $A evaluate $R/tracking-exp1 --plant $plant
  $A evaluate $R/tracking-exp1 --plant $plant --set case=reversed_move
  $A evaluate $R/tracking-exp1 --plant $plant --set case=load_0kg
  $A evaluate $R/tracking-exp2 --plant $plant
  $A evaluate $R/tracking-exp2 --plant $plant --set case=wave_60deg_0.75Hz
done
${PYTHON:-.venv/bin/python} scripts/mujoco_tables.py $R
# The surface's own dynamics, which armrl's massless spring does not have.
for m in 0.1 0.2 0.5; do
  $A evaluate $R/force-td --plant mujoco --set mujoco.mass=$m
  $A evaluate $R/force-td-randomized --plant mujoco --set mujoco.mass=$m --set task.stiffness=100
done
for c in 2.0 10.0; do
  $A evaluate $R/force-td --plant mujoco --set mujoco.damping=$c
  $A evaluate $R/force-td-randomized --plant mujoco --set mujoco.damping=$c --set task.stiffness=100
done
