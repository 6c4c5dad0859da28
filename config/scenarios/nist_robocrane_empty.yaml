# Scenario "nist_robocrane_empty": the bare frame of the NIST RoboCrane (config/robot/nist_robocrane.yaml),
# no obstacles. Use with robot_file: nist_robocrane (poses are in that robot's base frame, origin on
# the floor under the exit points' centre). Start and goal: ours, wrench feasible (γC 2.0 and 1.6 N
# of at most ~3 N: a 1 kg platform) and collision-free at yaw 0. The planner's default tension band
# is too wide for this light platform: use absolute margins (config/robot/nist_robocrane.yaml).
name: nist_robocrane_empty
robot: nist_robocrane         # poses are in this robot's frame: load with robot_file: nist_robocrane
description: "NIST RoboCrane, empty frame: floor and frame walls only (robot_file: nist_robocrane)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-0.5, 0.0, 1.0], yaw: 0.0}
goal:  {position: [0.5, 0.5, 1.5], yaw: 0.0}
obstacles: []
