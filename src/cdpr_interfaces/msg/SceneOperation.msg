# One change to the planning scene owned by model_node (/cdpr/apply_scene).
#   ADD         add `obstacle` (its id must be new)
#   REMOVE      remove the obstacle with `obstacle.id` (the rest of `obstacle` is ignored)
#   MOVE        give the obstacle `obstacle.id` the new `obstacle.pose` (shape and mesh kept)
#   REPLACE_ALL remove every obstacle of the scene (the scenario's included), then add `obstacle`
#               when its id is non-empty; later operations of the same request apply on top
uint8 ADD=1
uint8 REMOVE=2
uint8 MOVE=3
uint8 REPLACE_ALL=4

uint8 operation
cdpr_interfaces/Obstacle obstacle
