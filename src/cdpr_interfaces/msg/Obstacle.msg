# A rigid obstacle in the base frame "cdpr_base" (z up, metres).
# shape: any shape_msgs/SolidPrimitive the collision library supports: BOX (dimensions = full
# lengths x, y, z), SPHERE (radius), CYLINDER (height, radius; axis = local z).
# pose: the shape's centre and orientation in the base frame (quaternion normalized; all-zero = identity).
string id
shape_msgs/SolidPrimitive shape
geometry_msgs/Pose pose
