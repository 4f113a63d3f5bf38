# An open knowledge base: the peg task with one extra rule file, peg_extra_rule.clp, loaded after the
# built-in rules and only with `kdh-plan plan tasks/peg_extra_rule.yaml --allow-rules`.  The extra rule
# is a task criterion: the planned grip must keep a stability margin Psi of at least 500 mN at every
# vertex (a reserve for the insertion), else the plan fails naming that rule.
task: peg_extra_rule
description: The peg-in-hole plan with a task-specific stability criterion written in CLIPS
units: {length: mm, force: mN, moment: mN*mm, angle: deg}

hand:
  builtin: kdh
  tau_limit: 1.5e6          # mN*mm, assumed (the paper gives none)

object:
  name: peg
  shape: cylinder
  radius: 12.5              # mm, assumed
  length: 120               # mm, assumed (tip 60 mm below the centre of mass)
  position: [0, 0, -175]    # r_o_h in mm, assumed
  rotation: {rpy: [0, 0, 0]}

contacts:                   # PF contacts on the peg's side, u = [angle about the axis (deg), height (mm)]
  - {finger: 1, model: PF, surface: side, u: [90, 0], mu_t: 0.3, f_max: 10000}
  - {finger: 2, model: PF, surface: side, u: [210, 0], mu_t: 0.3, f_max: 10000}
  - {finger: 3, model: PF, surface: side, u: [330, 0], mu_t: 0.3, f_max: 10000}

# Task force area EA: the external wrench on the peg (object frame) as a box per component,
# expanded to the paper's 2^6 = 64 vertices (keep: distinct leaves the 8 different ones).
force_area:
  box:
    fx: [0, 550]
    fy: [0, 0]
    fz: [0, 320]
    mx: [0, 0]
    my: [0, -33000]
    mz: [0, 0]
  keep: all

# Tolerances of the peg location (paper, section 7): positions in mm, angles in deg.

rules: [peg_extra_rule.clp]

planner:
  eps0: 0.01
