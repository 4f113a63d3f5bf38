# Mixed contact models: the peg of peg_in_hole.yaml held by a soft finger (SF, finger 1: a rubber tip,
# mu_n = 3 mm, i.e. |m_r| <= 3 mm * |f_z|) and two point contacts with friction (PF, fingers 2 and 3).
# (A frictionless P contact cannot take part: the peg's moment my needs tangential forces at fingers 2
# and 3.)  m = 4 + 3 + 3 = 10, ndim = 4 (SVD null basis), 21 points per axis, one local refinement.
# Everything else as peg_in_hole.yaml (see its assumptions).
task: peg_mixed_contacts
description: The peg-in-hole force area with an SF and two PF contacts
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
  - {finger: 1, model: SF, surface: side, u: [90, 0], mu_t: 0.3, mu_n: 3, f_max: 10000}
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

planner:
  grid: 21
  refine: 1
  eps0: 0.01
