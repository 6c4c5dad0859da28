# Scenario "narrow_passage" (ours, not from the paper): a board wall 0.10 m thick across the
# whole frame between start and goal, from the floor to 2.40 m, pierced by one window
# x in [0.78, 2.86], z in [0.98, 1.52]. There is no way around, under or over it: the four
# cables to the far corners cross the wall plane (at ~1.1-1.5 m from the start pose), so
# the platform must keep all four in the window from the start on, climb while it
# approaches, pass the platform itself through the window and go down on the other side
# with the four near cables in the window.
# The window is only a little bigger than the platform and cables need: with yaw 0 and the
# default robot the cables and the platform fill z in [1.02, 1.49] (clearances included)
# along the best path, and x in [0.84, 2.80] from the start pose. So in front of the wall
# the free band of heights is a few centimetres. Cylinders and a sphere stand near the
# side walls, clear of the passage, to exercise the non-box shapes.
# Schema: see icra2021.yaml and docs/collision.md.
name: narrow_passage
description: "Full-width 2.4 m wall with a single window 2.08 m x 0.54 m (x 0.78..2.86, z 0.98..1.52) that the platform and all eight cables must pass"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [1.8, 0.4, 0.1], yaw: 0.0}
goal:  {position: [1.8, 3.6, 0.1], yaw: 0.0}
obstacles:
  # wall at y in [2.07, 2.17]; the window is the gap between these four boards
  - {id: wall_low,     shape: box, dimensions: [3.67, 0.10, 0.98], position: [1.835, 2.12, 0.49]}
  - {id: wall_high,    shape: box, dimensions: [3.67, 0.10, 0.88], position: [1.835, 2.12, 1.96]}
  - {id: window_left,  shape: box, dimensions: [0.78, 0.10, 0.54], position: [0.390, 2.12, 1.25]}
  - {id: window_right, shape: box, dimensions: [0.81, 0.10, 0.54], position: [3.265, 2.12, 1.25]}
  # clutter near the side walls, clear of the passage
  - {id: post_sw, shape: cylinder, dimensions: [0.80, 0.12], position: [0.45, 1.20, 0.40]}
  - {id: post_se, shape: cylinder, dimensions: [0.80, 0.12], position: [3.22, 1.20, 0.40]}
  - {id: post_nw, shape: cylinder, dimensions: [0.80, 0.12], position: [0.45, 3.05, 0.40]}
  - {id: post_ne, shape: cylinder, dimensions: [0.80, 0.12], position: [3.22, 3.05, 0.40]}
  - {id: ball,    shape: sphere,   dimensions: [0.15],       position: [2.90, 0.55, 0.15]}
