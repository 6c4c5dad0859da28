# Parameters of cdpr_bringup viz_node: the live 3-D view over the Foxglove WebSocket protocol
# (ros2 run cdpr_bringup viz_node --ros-args --params-file config/viz.yaml). See docs/visualization.md.
viz_node:
  ros__parameters:
    host: "127.0.0.1"        # bind address; loopback by default (use 0.0.0.0 only on a trusted network)
    port: 8765               # Foxglove's default connection string ws://localhost:8765; 0 = any free port
    robot_file: ""           # robot as for the other nodes (config/robot name, YAML file, caspr:...); "" = icra2021_8cable (must match the running suite)
    frame_id: "cdpr_base"    # frame of the scene entities
    scene_rate: 60.0         # max scene updates per wall second (a display shows ~60); 0 = one per /cdpr/platform_pose message
    static_period: 2.0       # frame, exit points, obstacles, planned path resent this often [s]
    trail_max_points: 5000   # executed trail: most recent positions kept
    trail_min_step: 0.002    # executed trail: spacing of its points [m]
    workspace_mesh: ""       # an STL/PLY workspace boundary (workspace_map --3d --out DIR: DIR/workspace.stl) shown translucent as entity "workspace"; "" = none
