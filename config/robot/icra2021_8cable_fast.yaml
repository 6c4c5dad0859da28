# Fast-winch variant of icra2021_8cable.yaml: the same robot (geometry, platform, tension
# bounds) with winches as fast as common pick-and-place drives (2 m/s, 8 m/s² per cable) instead
# of the paper's slow 0.5 m/s, 1 m/s². The cable limits here are actuator limits only: at these
# speeds the platform dynamics, not the winches, decide how fast a path may be followed, and the
# timing's tension constraint (docs/planner.md, "Timing") is what keeps every cable taut.
# Select it with the planner / controller parameter robot_file (config/robot/icra2021_8cable_fast.yaml).
#
# Default robot: the 6-DoF, 8-cable suspended CDPR of Mishra, Métillon, Caro (ICRA 2021).
#
# RECONSTRUCTION. The paper publishes the frame size (4.24 m x 3.67 m x 2.76 m, l x b x h),
# the platform (0.28 x 0.28 x 0.20 m, 5.6 kg) and the tension bounds (1 N .. 86 N), but not
# the exit points a_i nor the anchor points b_i. The layout below is ours: a suspended
# configuration of the family of the LS2N 8-cable robots, with two exit points near each top
# corner (0.10 m inward along each adjacent edge) and anchors at the eight corners of the
# platform box ("windmill"): the two cables leaving along the same frame edge go to the two
# platform corners of that side, crossed (the one from the near end goes to the far corner),
# one to a bottom corner and one to a top corner, so that crossed cables are never coplanar.
# See docs/robot_model.md.
#
# Frames: base frame F_b at the floor corner, x along the 3.67 m side, y along the 4.24 m side
# (so that the paper's start [1.8, 0.4, 0.1] and goal [1.8, 3.6, 0.1] lie inside), z up.
# Platform frame F_p at the platform's geometric centre (= centre of mass), axes aligned with
# F_b at the identity orientation. Units: metres, kilograms, newtons, seconds.
name: icra2021_8cable_fast
frame:
  min: [0.0, 0.0, 0.0]
  max: [3.67, 4.24, 2.76]
exit_points:          # a_i in F_b [m]; two per top corner, 0.10 m inward along each edge
  - [0.10, 0.00, 2.76]   # corner (0, 0),       on the y = 0 edge
  - [0.00, 0.10, 2.76]   # corner (0, 0),       on the x = 0 edge
  - [3.67, 0.10, 2.76]   # corner (3.67, 0),    on the x = 3.67 edge
  - [3.57, 0.00, 2.76]   # corner (3.67, 0),    on the y = 0 edge
  - [3.57, 4.24, 2.76]   # corner (3.67, 4.24), on the y = 4.24 edge
  - [3.67, 4.14, 2.76]   # corner (3.67, 4.24), on the x = 3.67 edge
  - [0.00, 4.14, 2.76]   # corner (0, 4.24),    on the x = 0 edge
  - [0.10, 4.24, 2.76]   # corner (0, 4.24),    on the y = 4.24 edge
anchor_points:        # b_i in F_p [m]; platform box corners, alternately bottom (z = -0.10) and top (z = +0.10)
  - [0.14, -0.14, -0.10]
  - [-0.14, 0.14, 0.10]
  - [0.14, 0.14, -0.10]
  - [-0.14, -0.14, 0.10]
  - [-0.14, 0.14, -0.10]
  - [0.14, -0.14, 0.10]
  - [-0.14, -0.14, -0.10]
  - [0.14, 0.14, 0.10]
platform:
  size: [0.28, 0.28, 0.20]   # box, full lengths along x, y, z of F_p [m]
  mass: 5.6                  # [kg]
  # Inertia about the centre of mass in F_p [kg m^2]; default: solid box of the size above.
  inertia: null
  center_of_mass: [0.0, 0.0, 0.0]
tension:
  min: 1.0    # t_min [N]
  max: 86.0   # t_max [N]
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 2.0         # per cable [m/s]; scalar or list of m values (fast winches)
  max_acceleration: 8.0  # per cable [m/s^2]; scalar or list of m values (fast winches)
gravity: 9.81            # [m/s^2], along -z of F_b
# Characteristic length r [m] homogenizing moments in W. null = computed from the geometry
# (isotropy at the reference pose, see docs/robot_model.md).
characteristic_length: null
reference_pose: null     # null = frame centre at mid height, identity orientation
