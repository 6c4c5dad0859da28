"""recorder_node reports, once, that every expected topic is subscribed with a matched publisher
(issue 10, item 4: `make demo` planned before the recorder had subscribed to the platform pose,
so only the tail of the run was recorded). demo and `bringup --record` wait for this line."""
from __future__ import annotations


from cdpr_bringup.bringup import ALL_SUBSCRIBED


def test_all_subscribed_only_once_every_expected_topic_has_a_matched_publisher(launch, node_cmd, ros_node,
                                                                                tmp_path):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rec = launch(node_cmd("cdpr_bringup", "recorder_node") +
                 ["--ros-args", "-p", "bag_name:=exp", "-p", f"output_dir:={tmp_path}",
                  "-p", "expected_topics:=['/cdpr/a', '/cdpr/b']"],
                 "recorder", ready_line="recorder_node ready", timeout=30)
    a = ros_node.create_publisher(String, "/cdpr/a", 10)
    ros_node.spin_until(lambda: a.get_subscription_count() >= 1, timeout=10)
    ros_node.spin_for(1.0)
    assert ALL_SUBSCRIBED not in rec.log_text()          # /cdpr/b has no publisher yet
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    b = ros_node.create_publisher(String, "/cdpr/b", latched)
    launch.wait_for_line(rec, ALL_SUBSCRIBED, timeout=60)    # raises after 60 s: a hang, not slowness
    # the report means the recorder's subscriptions are matched (its side of the match; this
    # process's publishers learn of it asynchronously, later on a loaded machine)
    assert ros_node.spin_until(lambda: a.get_subscription_count() >= 1 and b.get_subscription_count() >= 1,
                               timeout=30)
    ros_node.spin_for(1.0)
    assert rec.log_text().count(ALL_SUBSCRIBED) == 1
