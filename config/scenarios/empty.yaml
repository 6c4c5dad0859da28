# Scenario "empty": the bare frame, no obstacles (only the floor and the frame walls).
# Same start and goal as icra2021. Schema: see icra2021.yaml and docs/collision.md.
name: empty
description: "Empty frame: floor and frame walls only"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [1.8, 0.4, 0.1], yaw: 0.0}
goal:  {position: [1.8, 3.6, 0.1], yaw: 0.0}
obstacles: []
