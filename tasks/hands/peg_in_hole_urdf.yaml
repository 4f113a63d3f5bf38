# The peg-in-hole task of tasks/peg_in_hole.yaml with the hand read from tasks/hands/kdh.urdf.
#
# Peg-in-hole insertion with the Karlsruhe Dextrous Hand (section 7 of the paper).
#
# Given by the paper: the hand (built in: bases, rotations, l1..l3 = 20/55/54 mm, tip radius 10 mm),
# the tolerances of the peg location and the ranges of the external forces and moments
# (fx in [0, 550] mN, fz in [0, 320] mN, my in [0, -33000] mN*mm), giving a task polytope of
# 2^6 = 64 vertices.  The paper's result: lambda = (5400, 6300, 5200) mN, stability interval [0, 1100].
#
# NOT given by the paper, assumed here (change them and re-plan; the README compares the results):
#   - the peg: a cylinder of radius 12.5 mm and length 120 mm, its frame at the centre of mass with
#     z along the peg axis, parallel to the hand's z axis; the hole side is its lower end, 60 mm below
#     the centre, so that a lateral force of 550 mN there gives the paper's moment of -33000 mN*mm;
#   - the peg position: 175 mm below the hand frame, centred under the hand;
#   - the contact points: on the peg's side at the height of the centre of mass, facing the fingers
#     (angles 90, 210 and 330 deg about the peg axis);
#   - point contacts with friction (PF, the paper's case), mu_t = 0.3 (steel/plastic-like), f_max = 10000 mN
#     per finger;
#   - joint torque limits |tau| <= 1.5e6 mN*mm (1.5 N m) and joint limits (see kdh_kb/models/kdh.py);
#   - no gravity on the peg (the paper's force area has none).
task: peg_in_hole_urdf
description: Peg-in-hole insertion with the Karlsruhe Dextrous Hand (paper section 7)
units: {length: mm, force: mN, moment: mN*mm, angle: deg}

hand:                       # the built-in KDH, read from the URDF that kdh-plan export wrote
  urdf: kdh.urdf            # SI units in the file, scaled to mm and mN*mm by units
  fingers:
    - {name: "1", tip: finger_1_tip, tip_radius: 10}
    - {name: "2", tip: finger_2_tip, tip_radius: 10}
    - {name: "3", tip: finger_3_tip, tip_radius: 10}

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

planner:                    # the section 5 planner (kdh-plan plan, docs/planner.md)
  eps0: 0.01                # desired accuracy of the interval search (paper: 0.01)
  omega0: 0                 # minimum security of the first stability search (paper: 0)
  grid: 41                  # points per axis of the nested alpha/beta/gamma enumeration (not in the paper)
  interval_when_unstable: true   # section 7's reading: interval search even if the most stable force fails

# Motions (sections 2 and 3): screws in the object frame at the start of each move; s in mm, phi in deg,
# wrenches in the object frame (mN, mN*mm).  Assumed (the paper shows the insertion, Fig. 9, but gives no
# numbers): the hole's entrance 250 mm below the hand frame (the peg tip starts at z = -235 mm), a 10 mm
# approach, a guarded move that stops when the peg tip reaches the entrance plane, and a 20 mm compliant
# insertion in which the task's force area acts (the nominal wrench grows to its extreme corner) on a
# hand/peg stiffness of 500 mN/mm and 1e6 mN*mm/rad (about 1.1 mm and 1.9 deg of deflection at the end).
motions:
  - type: FREE_MOVE
    name: approach
    motion_spec: {axis_direction: [0, 0, 1], axis_point: [0, 0, 0], s_ges: -10, phi_ges: 0,
                  time_law: quintic, duration: 1.0, steps: 100}
    force_spec: {wrench: [0, 0, 0, 0, 0, 0]}
  - type: GUARDED_MOVE
    name: insert-guarded
    motion_spec: {axis_direction: [0, 0, 1], s_ges: -20, time_law: linear, duration: 2.0, steps: 200}
    force_spec: {wrench: [0, 0, 0, 0, 0, 0]}
    sensor_spec:
      - {kind: plane, point: [0, 0, -60], normal: [0, 0, 1], offset: -250}   # peg tip at the entrance
      - {kind: margin, below: 0}                                             # the grip is about to slip
  - type: COMPLIANT_MOVE
    name: insert-compliant
    motion_spec: {axis_direction: [0, 0, 1], s_ges: -20, time_law: linear, duration: 8.5, steps: 850}
    force_spec: {force_area: task, wrench_start: [0, 0, 0, 0, 0, 0], wrench: [550, 0, 320, 0, -33000, 0]}
    stiffness_spec: {translational: 500, rotational: 1.0e6}
