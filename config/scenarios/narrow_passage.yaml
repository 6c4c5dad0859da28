# Scenario "narrow_passage": a harder variant (ours, not from the paper). A wall spans the
# whole frame width between start and goal (no way around it), 0.89 m high, except a notch
# 0.40 m wide and 0.445 m high. No way around: the platform must climb. Through the notch
# the platform (0.28 m wide, 6 cm each side) is free from a centre height of ~0.95 m, over
# the high parts from ~1.0 m (default robot, yaw 0); lower, the cables from its bottom
# anchors cut the wall. Posts (cylinders) and a ball (sphere)
# clutter the approach lanes and exercise the non-box shapes. Schema: see icra2021.yaml
# and docs/collision.md.
name: narrow_passage
description: "Full-width 0.89 m wall with a 0.40 m notch, one box high; stacks flank the approach lanes"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [1.8, 0.4, 0.1], yaw: 0.0}
goal:  {position: [1.8, 3.6, 0.1], yaw: 0.0}
obstacles:
  # wall at y in [1.95, 2.25]: left part x in [0, 1.60], right part x in [2.00, 3.67], notch between
  - {id: wall_left,   shape: box, dimensions: [1.60, 0.30, 0.89], position: [0.800, 2.10, 0.445]}
  - {id: wall_right,  shape: box, dimensions: [1.67, 0.30, 0.89], position: [2.835, 2.10, 0.445]}
  - {id: notch_sill,  shape: box, dimensions: [0.40, 0.30, 0.445], position: [1.800, 2.10, 0.2225]}
  # approach lanes: stacks before and after the wall, off the start/goal cable routes
  - {id: post_sw, shape: cylinder, dimensions: [0.89, 0.15], position: [0.70, 1.45, 0.445]}
  - {id: post_se, shape: cylinder, dimensions: [0.89, 0.15], position: [2.90, 1.45, 0.445]}
  - {id: post_nw, shape: cylinder, dimensions: [0.89, 0.15], position: [0.70, 2.75, 0.445]}
  - {id: post_ne, shape: cylinder, dimensions: [0.89, 0.15], position: [2.90, 2.75, 0.445]}
  - {id: ball,    shape: sphere,   dimensions: [0.20],       position: [1.80, 1.20, 0.20]}
