# KNTU planar: a 4-cable planar CDPR (3 DoF: x, y and the rotation about z), fully constrained
# in the horizontal x-y plane (gravity is normal to the plane: no in-plane weight).
# Source: the CASPR model library (SCDM/planar_manipulators/KNTU_planar, cable set "original":
# exit points at (+-1.12, +-1.05) m, two attachment points at (+-0.15, 0) m each shared by two
# cables, mass 5 kg, Izz 0.1 kg m^2, force bounds 0.001..60 N), after the planar robot of K. N.
# Toosi University of Technology (H. D. Taghirad's group), in our conventions
# (docs/robot_model.md "Planar robots"): motion planar_xy, P = the attachments' centre, in the
# plane z = 0; the frame box spans the exit points, 2 cm thick about the plane.
# Margins and workspace maps work on the planar rows (fx, fy, mz/r) of W; the planner and the
# controller are for spatial robots (docs/robot_model.md).
name: kntu_planar
motion: planar_xy
plane_offset: 0.0
frame:
  min: [-1.12, -1.05, -0.01]
  max: [1.12, 1.05, 0.01]
exit_points:          # a_i in F_b [m]
  - [-1.12, -1.05, 0.0]
  - [-1.12, 1.05, 0.0]
  - [1.12, -1.05, 0.0]
  - [1.12, 1.05, 0.0]
anchor_points:        # b_i in F_p [m]
  - [-0.15, 0.0, 0.0]
  - [-0.15, 0.0, 0.0]
  - [0.15, 0.0, 0.0]
  - [0.15, 0.0, 0.0]
platform:
  size: [0.3, 0.02, 0.02]
  mass: 5.0
  inertia:
    - [0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.1]
tension:
  min: 0.001
  max: 60.0
gravity: 9.81
