# Scenario "cogiro_empty": the bare frame of the CoGiRo robot (config/robot/cogiro.yaml), no
# obstacles. Use with robot_file: cogiro (poses are in that robot's base frame, whose origin is
# the floor centre). Start and goal: ours, wrench feasible and collision-free at yaw 0, chosen
# central enough for the planned tensions' margin band: a suspended 91 kg platform on 100 N
# minimum tensions leaves little tension headroom low and near the sides (the best distribution's
# smallest distance to [t_min, t_max], by LP: 0.85 % of t_max at (-4, -2.5, 1), the old start, so a
# band of 1 % t_max had no distribution there); at (+-3, +-2, 2) it is 2.3 % of t_max (115 N),
# beyond the planner's margin (0.58 % t_max + the speed term, docs/planner.md "Margins").
name: cogiro_empty
robot: cogiro                 # poses are in this robot's frame: load with robot_file: cogiro
description: "CoGiRo, empty frame: floor and frame walls only (robot_file: cogiro)"
reconstruction: false
safety_clearance: 0.005
floor: {z: 0.0, contact_tolerance: 0.001}
start: {position: [-3.0, -2.0, 2.0], yaw: 0.0}
goal:  {position: [3.0, 2.0, 2.0], yaw: 0.0}
obstacles: []
