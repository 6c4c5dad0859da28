# A rigid obstacle in the base frame "cdpr_base" (z up, metres).
# shape: any shape_msgs/SolidPrimitive the collision library supports: BOX (dimensions = full
# lengths x, y, z), SPHERE (radius), CYLINDER (height, radius; axis = local z).
# mesh: a triangle mesh in the obstacle's local frame [m]; when it has triangles it is the
# obstacle and `shape` is ignored (docs/collision.md: convex parts for the swept checks).
# pose: the shape's (or mesh frame's) origin and orientation in the base frame (quaternion
# normalized; all-zero = identity).
string id
shape_msgs/SolidPrimitive shape
shape_msgs/Mesh mesh
geometry_msgs/Pose pose
