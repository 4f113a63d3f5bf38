# A grasp that cannot be held: the peg of peg_in_hole.yaml with slippery fingertips (mu_t = 0.1).
# The moment my = -33000 mN*mm needs about 33000 / (2 * 10.8 mm) = 1524 mN of axial friction at fingers 2
# and 3, i.e. |f_z| >= 15240 mN at mu_t = 0.1, beyond f_max = 10000 mN: Rule 2 finds no single compensating
# grasp force for those vertices, and the planner says which vertex, contact and constraint.
task: peg_slippery
description: The peg with mu_t = 0.1, which the hand cannot hold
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
  - {finger: 1, model: PF, surface: side, u: [90, 0], mu_t: 0.1, f_max: 10000}
  - {finger: 2, model: PF, surface: side, u: [210, 0], mu_t: 0.1, f_max: 10000}
  - {finger: 3, model: PF, surface: side, u: [330, 0], mu_t: 0.1, f_max: 10000}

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

planner:
  eps0: 0.01
