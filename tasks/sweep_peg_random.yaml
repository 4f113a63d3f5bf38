# A seeded random sample around the peg grasp: friction, finger force limits, the height of the
# contacts on the peg and the size of the force area.  The same seed draws the same jobs anywhere
# (numpy.random.default_rng(seed)), so a resumed or distributed run finds the same hashes.
#
#   kdh-plan batch tasks/sweep_peg_random.yaml --out peg_random.jsonl --summary peg_random.csv
sweep: peg_random
description: random perturbations of the peg grasp (friction, f_max, contact heights, force-area scale)
base: peg_in_hole.yaml
kind: optimize
sample: random
samples: 200
seed: 2026
timeout: 120
parameters:
  - key: contacts[*].mu_t
    uniform: [0.1, 0.6]
  - key: contacts[*].f_max
    uniform: [2000, 12000]     # mN
  - key: contacts[0].u
    values: [[90, -20], [90, 0], [90, 20]]   # [angle deg, height mm] on the peg's side
  - key: force_area.scale
    uniform: [0.5, 1.5]
summary:
  figures: [value]            # the optimised margin (mN); >= 0 where the grasp holds
  threshold: contacts[*].mu_t
