# IPAnema 1: the 8-cable fully constrained CDPR of Fraunhofer IPA (Stuttgart), 4 x 3 x 2 m.
# Source: A. Pott, C. Meyer, A. Verl, "Large-scale assembly of solar power plants with parallel
# cable robots", ISR/ROBOTIK 2010, and A. Pott, "Cable-Driven Parallel Robots: Theory and
# Application", Springer 2018. The numbers are those of the CASPR model library
# (SCDM/spatial_manipulators/IPAnema_1, cable set "original": exit points at the corners of the
# 4 x 3 x 2 m frame, top and bottom; four platform attachment points, each shared by an upper and
# a lower cable; mass 25 kg, inertia 14 kg m^2; force_max 720 N), in our conventions
# (docs/robot_model.md). P is the platform centre (the anchors' bounding box centre).
# tension.min: CASPR gives 0 N; we keep 1 % of t_max (7.2 N) so that a "feasible" cable is taut.
# Cable speed/acceleration limits: ours (conservative defaults).
name: ipanema1
frame:
  min: [-2.0, -1.5, 0.0]
  max: [2.0, 1.5, 2.0]
exit_points:          # a_i in F_b [m]
  - [-2.0, 1.5, 2.0]
  - [2.0, 1.5, 2.0]
  - [2.0, -1.5, 2.0]
  - [-2.0, -1.5, 2.0]
  - [-2.0, 1.5, 0.0]
  - [2.0, 1.5, 0.0]
  - [2.0, -1.5, 0.0]
  - [-2.0, -1.5, 0.0]
anchor_points:        # b_i in F_p [m] (P = centre of the anchors' bounding box)
  - [-0.06, 0.06, 0.0]
  - [0.06, 0.06, 0.0]
  - [0.06, -0.06, 0.0]
  - [-0.06, -0.06, 0.0]
  - [-0.06, 0.06, 0.0]
  - [0.06, 0.06, 0.0]
  - [0.06, -0.06, 0.0]
  - [-0.06, -0.06, 0.0]
platform:
  size: [0.12, 0.12, 0.02]
  mass: 25.0
  inertia:
    - [14.0, 0.0, 0.0]
    - [0.0, 14.0, 0.0]
    - [0.0, 0.0, 14.0]
  center_of_mass: [0.0, 0.0, 0.0]
tension:
  min: 7.2
  max: 720.0
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 0.5         # per cable [m/s]
  max_acceleration: 1.0  # per cable [m/s^2]
gravity: 9.81
characteristic_length: null   # by isotropy at the reference pose (docs/robot_model.md)
reference_pose: null          # frame centre at mid height, identity orientation
