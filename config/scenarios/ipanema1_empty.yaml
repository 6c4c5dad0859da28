# Scenario "ipanema1_empty": the bare frame of the IPAnema 1 robot (config/robot/ipanema1.yaml), no
# obstacles. Use with robot_file: ipanema1 (poses are in that robot's base frame, whose origin is
# the floor centre). Start and goal: ours, wrench feasible and collision-free at yaw 0.
name: ipanema1_empty
robot: ipanema1                 # poses are in this robot's frame: load with robot_file: ipanema1
description: "IPAnema 1, empty frame: floor and frame walls only (robot_file: ipanema1)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-1.0, -0.6, 0.6], yaw: 0.0}
goal:  {position: [1.0, 0.6, 1.2], yaw: 0.0}
obstacles: []
