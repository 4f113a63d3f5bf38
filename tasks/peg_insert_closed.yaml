# The peg of tasks/peg_in_hole.yaml inserted into its hole with the force simulator in the loop: the peg
# is held upright 2 mm to the right of the hole's axis (within the paper's tolerance of 5 mm), its tip
# lands on the chamfer, slides into the hole and goes in.  Everything but the hole's position and the
# motion is tasks/peg_in_hole.yaml's (see the comments there for what is assumed).
task: peg_insert_closed
description: Peg-in-hole insertion closed through the force simulator, the peg goes in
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
tolerances:
  x: [-5, 5]
  y: [0, 0]
  z: [-3, 3]
  phi_x: [0, 0]
  phi_y: [-7, 7]
  phi_z: [0, 0]

# The force simulator of `kdh-plan forces` (docs/force-simulator.md): a quasi-static, planar (x-z) model of
# inserting the compliantly held peg; it regenerates the force area from the tolerances above
# (tasks/peg_in_hole_simulated.yaml).  The paper gives none of these values: every one is assumed.
simulator:
  model: peg_in_hole
  hole_radius: 12.6         # mm, assumed: 0.1 mm radial clearance on the 12.5 mm peg
  chamfer: {width: 6, angle: 45}   # mm and deg from the hole axis, assumed: catches a 5 mm tip error
  hole_depth: 30            # mm below the top face, assumed; the insertion is commanded to the bottom
  mu: 0.2                   # peg/hole friction, assumed (steel on steel, lubricated)
  stiffness: {x: 100, z: 100, phi: 3.0e5}   # mN/mm, mN/mm, mN*mm/rad of the hand's stiffness control, assumed
  compliance_centre: 0      # z (mm, object frame) of the compliance centre, assumed: the grasp, at the CoM
  tolerance_pivot: tip      # assumed: the tolerances locate the peg's tip; phi_y turns the peg about it
  depth: {start: -1, end: 30, step: 0.25}  # commanded tip depth below the top face (mm), assumed
  stop_force: 500           # mN, assumed: the controller stops pushing at this axial force (jam, bottom)
  sampling: {x: 2.5, z: 3, phi_y: 3.5}     # lattice steps of the tolerance sweep (mm, mm, deg)
  hole_position: [-2, 0, -236]   # the centre of the hole's mouth (hand frame, mm): the peg 2 mm to its right, the tip 1 mm above it

planner:                    # the section 5 planner (kdh-plan plan, docs/planner.md)
  eps0: 0.01                # desired accuracy of the interval search (paper: 0.01)
  omega0: 0                 # minimum security of the first stability search (paper: 0)
  grid: 41                  # points per axis of the nested alpha/beta/gamma enumeration (not in the paper)
  interval_when_unstable: true   # section 7's reading: interval search even if the most stable force fails

# The insertion closed through the force simulator (docs/motion.md, "The closed compliant loop"): the
# commanded pose moves the peg down the hole's axis from 1 mm above the mouth to 21 mm below it; at every
# step the simulator's contact model (chamfer, walls, edges, friction) gives the pose the stiffness law
# settles at and the hole's wrench on the peg, which the grasp forces must hold.  The stiffness is the
# simulator section's (100 mN/mm, 3e5 mN*mm/rad, about the compliance centre); the move stops when the tip
# is 15 mm deep (inserted) or the axial force reaches the simulator's stop force of 500 mN (stuck).
motions:
  - type: GUARDED_MOVE
    name: insert
    motion_spec: {axis_direction: [0, 0, 1], s_ges: -21, time_law: linear, duration: 8.4, steps: 1000}
    force_spec: {environment: simulator}
    stiffness_spec: {translational: 100, rotational: 3.0e5}
    sensor_spec:
      - {kind: depth, above: 15}          # the tip 15 mm below the top face: inserted
      - {kind: hole_force, above: 500}    # the axial force at the stop force: the peg does not go in
