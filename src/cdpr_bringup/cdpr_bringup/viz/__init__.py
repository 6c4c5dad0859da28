"""Live 3-D view of the suite (docs/visualization.md).

``scene``   ROS-free: robot state -> Foxglove ``SceneUpdate`` content and plottable payloads,
            as plain dicts in the layout of Foxglove's JSON schemas.
``convert`` ROS-free: those dicts -> ``foxglove.messages`` objects (the SDK's typed channels).
The ROS adapter is :mod:`cdpr_bringup.viz_node`.
"""
