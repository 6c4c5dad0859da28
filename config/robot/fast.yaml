# FAST: the feed-cabin support of the five-hundred-meter aperture spherical radio telescope
# (Guizhou): a 6-cable suspended (m = n) robot, six towers on a 300 m circle with exit points at
# 270 m, a 30 t cabin whose three attachment points are each shared by two cables.
# Source: R. Nan, D. Li, C. Jin, Q. Wang et al., "The five-hundred-meter aperture spherical radio
# telescope (FAST) project", Int. J. Modern Physics D 20(6), 989-1024, 2011. The numbers are
# those of the CASPR model library (SCDM/spatial_manipulators/FAST, cable set "original": exit
# points, attachments, mass 30091.8 kg, inertia 1e4 kg m^2, force bounds 120..1200 kN), in our
# conventions (docs/robot_model.md): F_b is CASPR's base frame (origin at the dish centre, z up);
# P is the centre of the attachments' bounding box, (-1.625, 0, 0) m from CASPR's joint origin,
# so the centre of mass is (1.625, 0, 0) in F_p. The frame box spans the towers' exit points,
# from the ground (z = 0). With m = n = 6 the tensions of a pose are unique (W t = w_e): the
# cabin hangs where they are all in [t_min, t_max] (at the identity orientation: a region of
# about 140 x 130 x 105 m from z = 150 m up, docs/robot_model.md "m = n").
# Cable speed/acceleration limits are not published there: ours (conservative defaults).
name: fast
frame:
  min: [-259.8076, -300.0, 0.0]
  max: [259.8076, 300.0, 270.0]
exit_points:          # a_i in F_b [m]
  - [259.8076, 150.0, 270.0]
  - [0.0, 300.0, 270.0]
  - [-259.8076, 150.0, 270.0]
  - [-259.8076, -150.0, 270.0]
  - [0.0, -300.0, 270.0]
  - [259.8076, -150.0, 270.0]
anchor_points:        # b_i in F_p [m] (P = centre of the anchors' bounding box)
  - [4.875, 5.6292, 0.0]
  - [4.875, 5.6292, 0.0]
  - [-4.875, 0.0, 0.0]
  - [-4.875, 0.0, 0.0]
  - [4.875, -5.6292, 0.0]
  - [4.875, -5.6292, 0.0]
platform:
  size: [9.75, 11.2584, 0.02]  # the anchors' bounding box (flat: 2 cm thick)
  mass: 30091.8
  inertia:
    - [10000.0, 0.0, 0.0]
    - [0.0, 10000.0, 0.0]
    - [0.0, 0.0, 10000.0]
  center_of_mass: [1.625, 0.0, 0.0]
tension:
  min: 120000.0
  max: 1200000.0
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 0.5         # per cable [m/s]
  max_acceleration: 1.0  # per cable [m/s^2]
gravity: 9.81
characteristic_length: null   # by isotropy at the reference pose (docs/robot_model.md)
reference_pose: [0.0, 0.0, 230.0, 0.0, 0.0, 0.0, 1.0]   # in the hanging region (the frame centre is not)
