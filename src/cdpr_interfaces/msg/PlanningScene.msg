# The planning scene owned by model_node, complete: a node can rebuild the scene from this message
# alone (/cdpr/planning_scene, transient-local: a late subscriber gets the latest one).
std_msgs/Header header            # frame_id "cdpr_base"; stamp = time of the change
uint32 version                    # 1 = the scenario as loaded; +1 for every applied ApplyScene request
string scenario                   # the scenario file the scene started from
string robot                      # the robot the scene belongs to (name or file)
cdpr_interfaces/Obstacle[] obstacles   # every obstacle of the current scene (the scenario's and the added ones)
