# Four fingers: a box held by four KDH-like fingers, one per side face (rule-based planner, ndim = 6).
#
# The hand is inline: four copies of the KDH finger (links 20/55/54 mm, tip radius 10 mm, the KDH's
# assumed joint and torque limits) at 90 deg spacing on a circle of radius 50 mm, 80 mm below the hand
# frame (the KDH has three at 120 deg).  Four PF contacts give m = 12 and ndim = 6, so the planner's grid
# is coarser (8 points per axis, 8^6 = 262144 candidates within the budget) and refined locally twice.
task: four_finger_box
description: A 30 x 30 x 60 mm box in four KDH-like fingers, lifted and pushed sideways
units: {length: mm, force: mN, moment: mN*mm, angle: deg}

hand:
  name: kdh4
  fingers:
    - name: "1"
      base: {position: [0, 50, -80], rotation: [[0, -1, 0], [0, 0, 1], [-1, 0, 0]]}
      joints: &kdh_joints
        - {a: 20, alpha: 90, q_min: -90, q_max: 90, tau_min: -1.5e6, tau_max: 1.5e6}
        - {a: 55, alpha: 0, q_min: -120, q_max: 120, tau_min: -1.5e6, tau_max: 1.5e6}
        - {a: 54, alpha: 0, q_min: -150, q_max: 150, tau_min: -1.5e6, tau_max: 1.5e6}
      tip_radius: 10
    - name: "2"
      base: {position: [-50, 0, -80], rotation: [[0, 0, -1], [0, -1, 0], [-1, 0, 0]]}
      joints: *kdh_joints
      tip_radius: 10
    - name: "3"
      base: {position: [0, -50, -80], rotation: [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]}
      joints: *kdh_joints
      tip_radius: 10
    - name: "4"
      base: {position: [50, 0, -80], rotation: [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]}
      joints: *kdh_joints
      tip_radius: 10

object:
  name: box
  shape: box
  size: [30, 30, 60]
  position: [0, 0, -175]
  rotation: {rpy: [0, 0, 0]}

contacts:                   # the centres of the four side faces, fingertips of plastic on wood-like box
  - {finger: "1", model: PF, surface: "+y", point: [0, 15, 0], mu_t: 0.4, f_max: 8000}
  - {finger: "2", model: PF, surface: "-x", point: [-15, 0, 0], mu_t: 0.4, f_max: 8000}
  - {finger: "3", model: PF, surface: "-y", point: [0, -15, 0], mu_t: 0.4, f_max: 8000}
  - {finger: "4", model: PF, surface: "+x", point: [15, 0, 0], mu_t: 0.4, f_max: 8000}

force_area:                 # weight-like vertical load, a sideways push and the moment it makes
  box:
    fx: [0, 300]
    fy: [0, 0]
    fz: [-500, 500]
    mx: [0, 0]
    my: [-3000, 3000]
    mz: [0, 0]
  keep: distinct

planner:
  grid: 8
  refine: 2
  eps0: 0.01
