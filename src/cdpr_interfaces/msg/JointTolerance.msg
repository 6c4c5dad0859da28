# Tolerance of one joint (cable) of a trajectory goal, with control_msgs/JointTolerance's meaning
# (control_msgs has no PyPI wheel; this is the same message under our package).
#   0  = the controller's default for that joint (parameter),
#   >0 = the tolerance [m, m/s, m/s^2 for a cable's length, speed, acceleration],
#   <0 = no tolerance: that quantity is never checked.
string name            # cable_1..cable_m; must be one of the trajectory's joint names
float64 position
float64 velocity
float64 acceleration
