# CAROCA: the reconfigurable 8-cable CDPR of IRT Jules Verne and LS2N (Nantes), suspended
# configuration, frame 3.318 x 6.318 x 3.221 m.
# Source: L. Gagliardini, S. Caro, M. Gouttefarde, A. Girin, "Discrete reconfiguration planning
# for cable-driven parallel robots", Mechanism and Machine Theory 100, 2016, and the CASPR model
# library (SCDM/spatial_manipulators/CAROCA, cable set "original": exit points at z = 3.221 m,
# platform attachments on a 0.32 x 0.42 x 0.21 m box, force_max 1000 N). CASPR's active body is
# a 150 kg "Large Platform (Gazebo sim)" that does not match these attachments; we use its
# commented "Small Platform" (30 kg, inertia diag(1.078, 0.82, 1.341) kg m^2), whose centre of
# mass (0, 0, -0.0738) m is given relative to the joint frame = our P.
# tension.min: CASPR gives 0 N; we keep 1 % of t_max (10 N) so that a "feasible" cable is taut.
# CASPR also has a "with_rotating_pulleys" set: swivelling exit pulleys of radius 45 mm about
# the vertical (the `pulleys:` section below; off by default, see docs/robot_model.md).
# Cable speed/acceleration limits: ours (conservative defaults).
name: caroca
frame:
  min: [-1.659, -3.159, 0.0]
  max: [1.659, 3.159, 3.221]
exit_points:          # a_i in F_b [m]
  - [1.659, -2.85, 3.221]
  - [1.35, -3.159, 3.221]
  - [-1.35, -3.159, 3.221]
  - [-1.659, -2.85, 3.221]
  - [-1.659, 2.85, 3.221]
  - [-1.35, 3.159, 3.221]
  - [1.359, 3.159, 3.221]
  - [1.659, 2.85, 3.221]
anchor_points:        # b_i in F_p [m] (P = centre of the anchors' bounding box)
  - [0.16, 0.14, 0.105]
  - [-0.13, -0.21, -0.105]
  - [0.13, -0.21, 0.105]
  - [-0.16, 0.14, -0.105]
  - [-0.16, -0.14, 0.105]
  - [0.13, 0.21, -0.105]
  - [-0.13, 0.21, 0.105]
  - [0.16, -0.14, -0.105]
platform:
  size: [0.32, 0.42, 0.21]
  mass: 30.0
  inertia:
    - [1.078, 0.0, 0.0]
    - [0.0, 0.82, 0.0]
    - [0.0, 0.0, 1.341]
  center_of_mass: [0.0, 0.0, -0.0738]
tension:
  min: 10.0
  max: 1000.0
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 0.5         # per cable [m/s]
  max_acceleration: 1.0  # per cable [m/s^2]
pulleys:                # swivelling exit pulleys (cdpr_model.pulleys); entry points = exit_points
  radius: 0.045          # [m]
  axis: [0.0, 0.0, 1.0]  # direction of travel of the cable into the pulley (CASPR cable_entry_vector)
  enabled: false         # plan on point exits by default (as CASPR's default cable set); true plans, checks and
                         # simulates with the pulleys (docs/robot_model.md, docs/collision.md)
gravity: 9.81
characteristic_length: null   # by isotropy at the reference pose (docs/robot_model.md)
reference_pose: null          # frame centre at mid height, identity orientation
