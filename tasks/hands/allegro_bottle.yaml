# A bottle in a four-finger, 16-joint research hand (Allegro-like): a power grasp with three fingers
# on top of the bottle's body and the thumb opposing from below.
#
# The hand: tasks/hands/allegro_like.urdf (dimensions and joint limits of the Allegro Hand, source in
# that file's comment), hand frame = its palm link; fingertip spheres of radius 12 mm at the tip links.
# The object: tasks/hands/bottle.stl, written by tasks/hands/make_bottle.py (metres, scale 1000 -> mm):
# body radius 32 mm, lying with its axis along the hand's y axis (roll -90 deg), centred 70 mm in front
# of the palm (+x, the side the fingers flex towards) and 26.5 mm up.
#
# Assumed here: the contacts (fingers at 60 deg above the palm-facing direction, the thumb at -120 deg,
# opposed), PF contacts with mu_t = 0.5 (rubber fingertips), f_max = 10000 mN, the joint torque limits of
# the URDF (0.7 N m = 7e5 mN*mm), and the joint angles (one of the redundant 4-joint solutions, chosen
# near the middle of each joint's range).  Force area: the bottle's weight (about 3.4 N for 350 g) in any
# direction of a box, plus moments from a shake.
task: allegro_bottle
description: A bottle (mesh) in a 16-joint four-finger hand loaded from URDF
units: {length: mm, force: mN, moment: mN*mm, angle: deg}

hand:
  urdf: allegro_like.urdf
  fingers:
    - {name: index, tip: link_3.0_tip, tip_radius: 12}
    - {name: middle, tip: link_7.0_tip, tip_radius: 12}
    - {name: ring, tip: link_11.0_tip, tip_radius: 12}
    - {name: thumb, tip: link_15.0_tip, tip_radius: 12}

object:
  name: bottle
  mesh: bottle.stl
  scale: 1000                 # the STL is in metres
  position: [70, 0, 26.5]
  rotation: {rpy: [-90, 0, 0]}

contacts:                     # points on the body (object frame, mm), projected onto the mesh
  - {finger: index, model: PF, point: [16, -27.7128, 47.8825], mu_t: 0.5, f_max: 10000}
  - {finger: middle, model: PF, point: [16, -27.7128, 0], mu_t: 0.5, f_max: 10000}
  - {finger: ring, model: PF, point: [16, -27.7128, -47.8825], mu_t: 0.5, f_max: 10000}
  - {finger: thumb, model: PF, point: [-16, 27.7128, 0], mu_t: 0.5, f_max: 10000}

joint_angles:
  index: [-0.8714, 33.9757, 36.7105, 35.8602]
  middle: [0.0, 34.0416, 38.3083, 37.0847]
  ring: [0.8714, 33.9757, 36.7105, 35.8602]
  thumb: [57.0963, 39.8108, 70.9971, 65.8245]

force_area:                   # object frame: z is the bottle's axis
  box:
    fx: [-2000, 2000]
    fy: [-2000, 2000]
    fz: [-2000, 2000]
    mx: [-20000, 20000]
    my: [-20000, 20000]
    mz: [0, 0]
  keep: all

planner:                      # ndim = 6: a coarse grid with local refinement keeps Rule 1 within its budget
  grid: 8
  refine: 2
  eps0: 0.01
