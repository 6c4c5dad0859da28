# NIST RoboCrane: the 6-cable suspended (m = n) Stewart-platform crane of NIST, an octahedral
# frame with three exit points at 3 m, each shared by two cables, and a triangular platform whose
# three attachment points are each shared by two cables.
# Source: J. S. Albus, R. V. Bostelman, N. Dagalakis, "The NIST RoboCrane", J. Robot. Syst.
# 10(5), 709-724, 1993. The numbers are those of the CASPR model library
# (SCDM/spatial_manipulators/NIST_ROBOCRANE, cable set "original": exit points, platform
# attachments, mass 1 kg, unit inertia; force_max 1000 N for cables 1 and 3, 5000 N for the
# others: one pair for all cables, the conservative 0..1000 N), in our conventions
# (docs/robot_model.md): F_b is CASPR's base frame; P is the centre of the anchors' bounding box,
# (0, -0.2165, 0) m from CASPR's joint origin, so the centre of mass is (0, 0.2165, 0) in F_p.
# With m = n = 6 the tensions of a pose are unique (W t = w_e): the robot hangs where they are all
# in [t_min, t_max] (gravity keeps the cables taut). Its weight, 9.81 N, is small against
# t_max = 1000 N: each cable carries 2..5 N, below the planner's default tension band (0.5 N per
# 86 N of t_max, i.e. 5.8 N here), so plan with absolute margins (planner_node:
# tension_margin_reference: 0, tension_margin: 0.3); docs/robot_model.md "m = n".
# Cable speed/acceleration limits are not published there: ours (conservative defaults).
name: nist_robocrane
frame:
  min: [-3.0, -1.7321, 0.0]
  max: [3.0, 3.4642, 3.0]
exit_points:          # a_i in F_b [m]
  - [-3.0, -1.7321, 3.0]
  - [-3.0, -1.7321, 3.0]
  - [3.0, -1.7321, 3.0]
  - [3.0, -1.7321, 3.0]
  - [0.0, 3.4642, 3.0]
  - [0.0, 3.4642, 3.0]
anchor_points:        # b_i in F_p [m] (P = centre of the anchors' bounding box)
  - [0.0, -0.6495, 0.0]
  - [-0.75, 0.6495, 0.0]
  - [0.0, -0.6495, 0.0]
  - [0.75, 0.6495, 0.0]
  - [-0.75, 0.6495, 0.0]
  - [0.75, 0.6495, 0.0]
platform:
  size: [1.5, 1.299, 0.02]     # the anchors' bounding box (flat: 2 cm thick)
  mass: 1.0
  inertia:
    - [1.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0]
    - [0.0, 0.0, 1.0]
  center_of_mass: [0.0, 0.2165, 0.0]
tension:
  min: 0.0
  max: 1000.0
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 0.5         # per cable [m/s]
  max_acceleration: 1.0  # per cable [m/s^2]
gravity: 9.81
characteristic_length: null   # by isotropy at the reference pose (docs/robot_model.md)
reference_pose: null          # frame centre at mid height, identity orientation
