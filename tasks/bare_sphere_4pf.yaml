# Planner scaling: a 30 mm sphere held at 4 bare point contacts with friction (no hand), so
# m = 12, rank G = 6 and ndim = 6 (SVD null basis).  Used by `kdh-plan bench --case plan-scaling`
# to measure how Rule 1 grows with ndim; the numbers are illustrative (mm, mN): mu_t = 0.5, f_max = 10 N,
# contacts spread around the equator and alternately 20 deg above and below it; the
# force area is a weight of 1 to 2 N with a sideways push of up to 0.5 N.
task: bare_sphere_4pf
description: A sphere at 4 bare PF contacts (ndim 6), for the planner's scaling measurements
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
hand: none

object:
  name: ball
  shape: sphere
  radius: 30
  position: [0, 0, 0]

contacts:
  - {name: c1, model: PF, point: [28.1908, 0.0000, -10.2606], mu_t: 0.5, f_max: 10000}
  - {name: c2, model: PF, point: [0.0000, 28.1908, 10.2606], mu_t: 0.5, f_max: 10000}
  - {name: c3, model: PF, point: [-28.1908, 0.0000, -10.2606], mu_t: 0.5, f_max: 10000}
  - {name: c4, model: PF, point: [-0.0000, -28.1908, 10.2606], mu_t: 0.5, f_max: 10000}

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
