# CoGiRo: the 8-cable suspended CDPR of LIRMM and Tecnalia (Montpellier), ~15 x 11 x 6 m.
# Source: M. Gouttefarde, J.-F. Collard, N. Riehl, C. Baradat, "Geometry Selection of a
# Redundantly Actuated Cable-Suspended Parallel Robot", IEEE Trans. Robotics 31(2), 2015, and
# J. Lamaury, M. Gouttefarde, "Control of a large redundantly actuated cable-suspended parallel
# robot", ICRA 2013. The numbers are those of the CASPR model library (SCDM/spatial_manipulators/
# CoGiRo, cable set "original": exit points, platform attachments, mass, inertia, centre of mass,
# force bounds 100..5000 N), written in our conventions (docs/robot_model.md):
# - F_b is CASPR's base frame (origin at the floor centre, z up);
# - F_p has CASPR's axes with its origin P at the centre of the anchors' bounding box, which is
#   (-0.00325, 0, 0.49945) m from CASPR's joint origin (cdpr_model.io.caspr reports it as
#   joint_offset); the platform box is that bounding box;
# - values rounded to 1e-6 m (the CASPR import agrees to 1e-12 in lengths and W).
# Cable speed/acceleration limits are not published there: ours (conservative defaults).
name: cogiro
frame:
  min: [-7.4594, -5.5342, 0.0]
  max: [7.5208, 5.4753, 5.42]
exit_points:          # a_i in F_b [m]
  - [-7.1775, -5.4361, 5.3911]
  - [-7.4594, -5.1504, 5.3999]
  - [-7.3911, 5.194, 5.3976]
  - [-7.1026, 5.4753, 5.4094]
  - [7.2398, 5.3759, 5.4093]
  - [7.5208, 5.0851, 5.42]
  - [7.4461, -5.2539, 5.3874]
  - [7.1608, -5.5342, 5.3973]
anchor_points:        # b_i in F_p [m] (P = centre of the anchors' bounding box)
  - [0.50645, -0.4928, -0.49945]
  - [-0.50645, 0.3508, 0.49815]
  - [-0.49995, -0.27, -0.49945]
  - [0.49925, 0.3561, 0.50015]
  - [-0.49995, 0.4928, -0.49945]
  - [0.50305, -0.3404, 0.49965]
  - [0.50535, 0.275, -0.50015]
  - [-0.50125, -0.3463, 0.49815]
platform:
  size: [1.0129, 0.9856, 1.0003]
  mass: 91.058
  inertia:
    - [36.598, -0.453, 3.012]
    - [-0.453, 35.982, -1.539]
    - [3.012, -1.539, 25.439]
  center_of_mass: [-0.03075, -0.013, -0.23545]
tension:
  min: 100.0
  max: 5000.0
cable:
  radius: 0.002          # for collision checks [m]
  max_speed: 0.5         # per cable [m/s]
  max_acceleration: 1.0  # per cable [m/s^2]
gravity: 9.81
characteristic_length: null   # by isotropy at the reference pose (docs/robot_model.md)
reference_pose: null          # frame centre at mid height, identity orientation
