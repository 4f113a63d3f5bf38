# Object-only analysis: a 40 mm cube held at four bare contacts (no hand, so no joint-torque rows),
# with all three contact models of section 4.1 at once: two soft fingers (SF) on the side faces,
# a point contact with friction (PF) on the front and a frictionless point contact (P) on the top.
# m = 4 + 4 + 3 + 1 = 12, rank G = 6, ndim = 6 (SVD null basis).
# The numbers are illustrative (mm, mN), not from the paper: rubber-like pads (mu_t = 0.5,
# mu_n = 2 mm), f_max 20 N for the pads, 15 N and 10 N for the others; the force area is the cube's
# weight (3 to 5 N) with a sideways push of up to 1 N either way.
task: bare_box_mixed
description: A cube held at bare SF, SF, PF and P contacts (object-only force optimisation)
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
hand: none

object:
  name: cube
  shape: box
  size: [40, 40, 40]
  position: [0, 0, 0]

contacts:
  - {name: left, model: SF, point: [-20, 0, 0], mu_t: 0.5, mu_n: 2, f_max: 20000}
  - {name: right, model: SF, point: [20, 0, 0], mu_t: 0.5, mu_n: 2, f_max: 20000}
  - {name: front, model: PF, point: [0, -20, 5], mu_t: 0.4, f_max: 15000}
  - {name: top, model: P, point: [0, 0, 20], f_max: 10000}

force_area:
  box:
    fx: [-1000, 1000]
    fy: [0, 0]
    fz: [-5000, -3000]
    mx: [0, 0]
    my: [0, 0]
    mz: [0, 0]
  keep: distinct

optimizer:
  solver: lp
  objective: margin
  distance: geometric

planner:
  grid: 8                   # ndim = 6: 8^6 = 262144 candidates for the section 5 planner in `compare`
  budget: 300000
