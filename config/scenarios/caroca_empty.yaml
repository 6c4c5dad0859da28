# Scenario "caroca_empty": the bare frame of the CAROCA robot (config/robot/caroca.yaml), no
# obstacles. Use with robot_file: caroca (poses are in that robot's base frame, whose origin is
# the floor centre). Start and goal: ours, wrench feasible and collision-free at yaw 0.
name: caroca_empty
robot: caroca                 # poses are in this robot's frame: load with robot_file: caroca
description: "CAROCA, empty frame: floor and frame walls only (robot_file: caroca)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-0.6, -1.8, 0.6], yaw: 0.0}
goal:  {position: [0.6, 1.8, 0.6], yaw: 0.0}
obstacles: []
