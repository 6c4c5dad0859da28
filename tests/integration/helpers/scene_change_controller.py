"""controller_node with a stand-in for the scene monitor of the next wave: a message on
``/test/scene_changed`` (std_msgs/String, the reason) calls ``ControllerNode.abort_for_scene_change``.
Everything else is the real node (``cdpr_controller_sim.controller_node.main``)."""
import sys

from std_msgs.msg import String

from cdpr_controller_sim import controller_node as cn

_real_init = cn.ControllerNode.__init__


def _init(self):
    _real_init(self)
    self.create_subscription(String, "/test/scene_changed", lambda m: self.abort_for_scene_change(m.data), 10)


cn.ControllerNode.__init__ = _init
sys.exit(cn.main())
