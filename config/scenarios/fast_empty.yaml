# Scenario "fast_empty": the FAST feed-cabin robot (config/robot/fast.yaml) without obstacles. Use
# with robot_file: fast (poses in that robot's base frame: origin at the dish centre, z up). Start
# and goal: ours, a short move in the hanging region 230 m up (wrench feasible, γC ≈ 60 kN),
# collision-free at yaw 0.
name: fast_empty
robot: fast                   # poses are in this robot's frame: load with robot_file: fast
description: "FAST feed cabin, no obstacles (robot_file: fast)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-1.0, 0.0, 230.0], yaw: 0.0}
goal:  {position: [1.0, 1.0, 231.0], yaw: 0.0}
obstacles: []
