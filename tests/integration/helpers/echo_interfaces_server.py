#!/usr/bin/env python3
"""Echo server for the interface round-trip tests: serves PlanPath and EvaluatePose.

Not a planner: every response field is a fixed, documented function of the request, so a
client in another process can check that each nested field crossed DDS intact.

PlanPath (K = 5):
  error_code   UNKNOWN_OBJECTIVE if objective not in {"", combined, capacity, dexterity, length},
               else SUCCESS; message = "echo <scenario> <id1,id2,...>"
  raw_path     frame "cdpr_base"; poses = [start, pose of each extra obstacle..., goal]
  smoothed_path K poses, position start + (goal - start) * k/(K-1), orientation = goal's
  trajectory   joints cable_1..cable_8; point k: positions[j] = 1 + 0.1 k + 0.01 j,
               velocities[j] = 0.1 j, time_from_start = k s + 250 ms
  margins      K entries: capacity 0.1 k, capacity_raw 10 k, dexterity 0.05 k,
               global_index 0.15 k, wrench_feasible = (k even)
  stats        seed = request seed, objective = request objective or "combined",
               iterations = 1000 + number of obstacles, tree_size = 2**20 + 1,
               state_checks = 2**40 + 3, planning_time = time_limit, raw_path_nodes,
               smoothed_path_nodes = K, path_length = |goal - start|,
               min_cable_obstacle_clearance = sum of all obstacle shape dimensions
EvaluatePose:
  error_code   MALFORMED_REQUEST if the quaternion is neither all-zero nor unit, else SUCCESS
  cable_names  cable_1..cable_8; cable_lengths[j] = |position| + j
  margins      capacity = x, capacity_raw = z, dexterity = y, global_index = x + y,
               wrench_feasible = x > 0
  in_collision = (scenario == "collide"), collisions = ["cable_3/box_07"] then, else []
  clearances   -1.0 when colliding, else 0.25, 0.5, 0.75, 1.0 (cable-obstacle, platform-obstacle,
               cable-cable, cable-platform)
Prints READY once both services exist; exits cleanly on SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import math

import rclpy
from builtin_interfaces.msg import Duration
from cdpr_interfaces.msg import Margins
from cdpr_interfaces.srv import EvaluatePose, PlanPath
from geometry_msgs.msg import Pose, PoseStamped
from rclpy.executors import ExternalShutdownException
from trajectory_msgs.msg import JointTrajectoryPoint

K = 5
NUM_CABLES = 8
OBJECTIVES = {"", "combined", "capacity", "dexterity", "length"}


def _stamped(pose: Pose) -> PoseStamped:
    out = PoseStamped()
    out.header.frame_id = "cdpr_base"
    out.pose = pose
    return out


def plan(request: PlanPath.Request, response: PlanPath.Response) -> PlanPath.Response:
    ids = [o.id for o in request.extra_obstacles]
    if request.objective not in OBJECTIVES:
        response.error_code = PlanPath.Response.UNKNOWN_OBJECTIVE
        response.message = f"unknown objective {request.objective!r}"
        return response
    response.error_code = PlanPath.Response.SUCCESS
    response.message = f"echo {request.scenario} {','.join(ids)}"

    response.raw_path.header.frame_id = "cdpr_base"
    response.raw_path.poses = [_stamped(request.start)] + [_stamped(o.pose) for o in request.extra_obstacles] \
        + [_stamped(request.goal)]

    s, g = request.start.position, request.goal.position
    response.smoothed_path.header.frame_id = "cdpr_base"
    for k in range(K):
        f = k / (K - 1)
        p = Pose()
        p.position.x, p.position.y, p.position.z = s.x + (g.x - s.x) * f, s.y + (g.y - s.y) * f, s.z + (g.z - s.z) * f
        p.orientation = request.goal.orientation
        response.smoothed_path.poses.append(_stamped(p))

    response.trajectory.joint_names = [f"cable_{j + 1}" for j in range(NUM_CABLES)]
    for k in range(K):
        pt = JointTrajectoryPoint()
        pt.positions = [1.0 + 0.1 * k + 0.01 * j for j in range(NUM_CABLES)]
        pt.velocities = [0.1 * j for j in range(NUM_CABLES)]
        pt.time_from_start = Duration(sec=k, nanosec=250_000_000)
        response.trajectory.points.append(pt)

    response.margins = [Margins(capacity=0.1 * k, capacity_raw=10.0 * k, dexterity=0.05 * k,
                                global_index=0.15 * k, wrench_feasible=(k % 2 == 0)) for k in range(K)]

    st = response.stats
    st.seed = request.seed
    st.objective = request.objective or "combined"
    st.iterations = 1000 + len(ids)
    st.tree_size = 2**20 + 1
    st.state_checks = 2**40 + 3
    st.planning_time = request.time_limit
    st.raw_path_nodes = len(response.raw_path.poses)
    st.smoothed_path_nodes = K
    st.path_length = math.dist((s.x, s.y, s.z), (g.x, g.y, g.z))
    st.min_cable_obstacle_clearance = float(sum(sum(o.shape.dimensions) for o in request.extra_obstacles))
    return response


def evaluate(request: EvaluatePose.Request, response: EvaluatePose.Response) -> EvaluatePose.Response:
    q = request.pose.orientation
    norm = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
    if norm != 0.0 and abs(norm - 1.0) > 1e-6:
        response.error_code = EvaluatePose.Response.MALFORMED_REQUEST
        response.message = f"quaternion norm {norm:.6f} is not 1"
        return response
    p = request.pose.position
    radius = math.sqrt(p.x**2 + p.y**2 + p.z**2)
    response.error_code = EvaluatePose.Response.SUCCESS
    response.message = "echo"
    response.cable_names = [f"cable_{j + 1}" for j in range(NUM_CABLES)]
    response.cable_lengths = [radius + j for j in range(NUM_CABLES)]
    response.margins = Margins(capacity=p.x, capacity_raw=p.z, dexterity=p.y, global_index=p.x + p.y,
                               wrench_feasible=p.x > 0)
    response.inside_frame = True
    colliding = request.scenario == "collide"
    response.in_collision = colliding
    response.collisions = ["cable_3/box_07"] if colliding else []
    values = (-1.0,) * 4 if colliding else (0.25, 0.5, 0.75, 1.0)
    (response.min_cable_obstacle_clearance, response.min_platform_obstacle_clearance,
     response.min_cable_cable_clearance, response.min_cable_platform_clearance) = values
    return response


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--plan-service", default="/cdpr/plan_path")
    parser.add_argument("--evaluate-service", default="/cdpr/evaluate_pose")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("echo_interfaces_server")
    node.create_service(PlanPath, args.plan_service, plan)
    node.create_service(EvaluatePose, args.evaluate_service, evaluate)
    print("READY", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print("STOPPED", flush=True)


if __name__ == "__main__":
    main()
