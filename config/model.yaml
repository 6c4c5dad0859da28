# Parameters of cdpr_model/model_node (ros2 run cdpr_model model_node --ros-args --params-file config/model.yaml)
model_node:
  ros__parameters:
    robot_file: ""          # "" = config/robot/icra2021_8cable.yaml (the paper's robot, reconstructed); or a name of config/robot/, a YAML path, caspr:<robot>_bodies.xml
    scenario: "icra2021"    # config/scenarios/<name>.yaml: obstacles shown in /cdpr/scene and checked by evaluate_pose; "" = none; unknown name = exit with an error
    frame_id: "cdpr_base"   # frame of the published headers and markers
    wrench_space: "full"    # γC of /cdpr/margins and evaluate_pose: "full" (6-D) | "task" (fx, fy, fz, mz)
    publish_rate: 10.0      # [Hz] max rate of /cdpr/scene republishing after the pose changed; 0 = once at start
