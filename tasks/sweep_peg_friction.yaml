# The smallest friction coefficient at which the peg grasp still holds.
#
# Every job is the peg-in-hole task with all three contacts' mu_t set to one value, optimised
# (margin objective, robust over the 64 force-area vertices, inscribed pyramid, torque limits):
# a job succeeds when one lambda keeps every contact force inside its friction pyramid, under f_max and
# within the joint torque limits for every vertex.  The summary prints the smallest mu_t whose job succeeds.
#
#   kdh-plan batch tasks/sweep_peg_friction.yaml --out peg_friction.jsonl --summary peg_friction.csv
sweep: peg_friction
description: smallest friction coefficient at which the peg grasp holds the whole force area
base: peg_in_hole.yaml
kind: optimize
timeout: 120                  # s per job
parameters:
  - key: contacts[*].mu_t
    linspace: [0.02, 0.60, 30]
summary:
  figures: [value]
  threshold: contacts[*].mu_t
