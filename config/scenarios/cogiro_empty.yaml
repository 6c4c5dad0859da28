# Scenario "cogiro_empty": the bare frame of the CoGiRo robot (config/robot/cogiro.yaml), no
# obstacles. Use with robot_file: cogiro (poses are in that robot's base frame, whose origin is
# the floor centre). Start and goal: ours, wrench feasible and collision-free at yaw 0.
name: cogiro_empty
robot: cogiro                 # poses are in this robot's frame: load with robot_file: cogiro
description: "CoGiRo, empty frame: floor and frame walls only (robot_file: cogiro)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-4.0, -2.5, 1.0], yaw: 0.0}
goal:  {position: [4.0, 2.5, 1.0], yaw: 0.0}
obstacles: []
