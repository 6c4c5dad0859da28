"""cdpr_bringup — start the suite, record runs as rosbag2/MCAP bags, replay and review them.

ROS-free modules (importable without rclpy): :mod:`.msgdefs`, :mod:`.bagdir`, :mod:`.bagread`
(checked reading: what was lost), :mod:`.review` (reading), :mod:`.bringup` (process management). ROS nodes/tools: :mod:`.recorder_node`,
:mod:`.replay`, :mod:`.demo`.
"""
from .bagdir import BagError, BagWriter, qos_profile, read_metadata, reindex
from .msgdefs import MessageDefinition, MessageDefinitionError, MessageDefinitionSource, message_definition

__all__ = [
    "BagError", "BagWriter", "MessageDefinition", "MessageDefinitionError", "MessageDefinitionSource",
    "message_definition", "qos_profile", "read_metadata", "reindex",
]
