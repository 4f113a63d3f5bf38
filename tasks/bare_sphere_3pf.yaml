# Planner scaling: a 30 mm sphere held at 3 bare point contacts with friction (no hand), so
# m = 9, rank G = 6 and ndim = 3 (SVD null basis).  Used by `kdh-plan bench --case plan-scaling`
# to measure how Rule 1 grows with ndim; the numbers are illustrative (mm, mN): mu_t = 0.5, f_max = 10 N,
# contacts spread around the equator; the
# force area is a weight of 1 to 2 N with a sideways push of up to 0.5 N.
task: bare_sphere_3pf
description: A sphere at 3 bare PF contacts (ndim 3), for the planner's scaling measurements
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
hand: none

object:
  name: ball
  shape: sphere
  radius: 30
  position: [0, 0, 0]

contacts:
  - {name: c1, model: PF, point: [30.0000, 0.0000, 0.0000], mu_t: 0.5, f_max: 10000}
  - {name: c2, model: PF, point: [-15.0000, 25.9808, 0.0000], mu_t: 0.5, f_max: 10000}
  - {name: c3, model: PF, point: [-15.0000, -25.9808, 0.0000], mu_t: 0.5, f_max: 10000}

force_area:
  box:
    fx: [-500, 500]
    fy: [0, 0]
    fz: [-2000, -1000]
    mx: [0, 0]
    my: [0, 0]
    mz: [0, 0]
  keep: distinct

planner:
  grid: 8
  budget: 2000000
