# Scenario "icra2021" — the paper's cluttered pick-and-place scene (Mishra, Métillon, Caro,
# ICRA 2021, §V, Fig. 7 and Fig. 10): 18 cubic boxes of 0.445 m.
#
# RECONSTRUCTION. The paper gives the box size, their number, the start and goal poses, and
# pictures (Fig. 7 simulated, Fig. 10 prototype), but no box coordinates. This layout is ours,
# designed to reproduce what the figures show and what the planner has to cope with:
#   * a wall of boxes across the frame (along x) between start and goal, one box high, with
#     2-box stacks beside a one-box-wide gap ("door"): the straight start -> goal motion is
#     blocked, the platform must climb over the wall (or go through the gap);
#   * the door is wide enough for the platform alone (8 cm each side), but the
#     cables leaving the platform there cut through the stacks beside it: a planner that
#     checks only the platform goes through, ours must not (tests/unit/collision);
#   * a few stacks and single boxes near the cables' routes on both sides (clutter);
#   * start and goal rest on the floor and are free, and so are their cables.
# See docs/collision.md.
#
# Schema (docs/collision.md): name, description, reconstruction, safety_clearance [m],
# floor {z, contact_tolerance} [m], collision {shared_end_exclusion, anchor_exclusion,
# motion_tolerance} [m] (optional), start/goal {position [m], yaw [rad] | orientation
# [qx, qy, qz, qw]}, obstacles: list of {id, shape: box|sphere|cylinder, dimensions
# (SolidPrimitive: box [x, y, z] full lengths; sphere [radius]; cylinder [height, radius]),
# position [m] (shape centre), yaw [rad] | orientation}. Base frame "cdpr_base", z up.
name: icra2021
description: "Paper's 18-box cluttered scene (reconstruction): a wall with a door between start and goal, stacks along the cable routes"
reconstruction: true
safety_clearance: 0.005      # [m] surface distance below which a pair collides
floor:
  z: 0.0                     # [m]
  contact_tolerance: 0.001   # [m] resting contact allowed, penetration beyond this is not
start: {position: [1.8, 0.4, 0.1], yaw: 0.0}   # platform centre; the platform rests on the floor
goal:  {position: [1.8, 3.6, 0.1], yaw: 0.0}
obstacles:
  # --- wall across x at y in [1.900, 2.345]; door (no box) at x in [2.280, 2.725]
  - {id: box_01, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.7225, 2.1225, 0.2225]}
  - {id: box_02, shape: box, dimensions: [0.445, 0.445, 0.445], position: [1.1675, 2.1225, 0.2225]}
  - {id: box_03, shape: box, dimensions: [0.445, 0.445, 0.445], position: [1.6125, 2.1225, 0.2225]}
  - {id: box_04, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.0575, 2.1225, 0.2225]}
  - {id: box_05, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.0575, 2.1225, 0.6675]}
  - {id: box_06, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.9475, 2.1225, 0.2225]}
  - {id: box_07, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.9475, 2.1225, 0.6675]}
  # --- start side
  - {id: box_08, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.5500, 0.9000, 0.2225]}
  - {id: box_09, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.5500, 0.9000, 0.6675]}
  - {id: box_10, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.9000, 0.9000, 0.2225]}
  - {id: box_11, shape: box, dimensions: [0.445, 0.445, 0.445], position: [1.8000, 1.4500, 0.2225]}
  - {id: box_12, shape: box, dimensions: [0.445, 0.445, 0.445], position: [3.2000, 1.4000, 0.2225]}
  # --- goal side
  - {id: box_13, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.6000, 3.2000, 0.2225]}
  - {id: box_14, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.6000, 3.2000, 0.6675]}
  - {id: box_15, shape: box, dimensions: [0.445, 0.445, 0.445], position: [0.6000, 3.2000, 1.1125]}
  - {id: box_16, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.9000, 3.3000, 0.2225]}
  - {id: box_17, shape: box, dimensions: [0.445, 0.445, 0.445], position: [2.9000, 3.3000, 0.6675]}
  - {id: box_18, shape: box, dimensions: [0.445, 0.445, 0.445], position: [1.2000, 2.8000, 0.2225]}
