#!/usr/bin/env python3
"""A test tool: subscribes to topics of a run and writes what it saw as JSON.

    ros_spy.py OUT.json [--latched-first]   # counts per iteration until run_status says done

--late: only subscribe to the latched learned_trajectory / learned_cost, print the first of each
as JSON on stdout and exit (a late joiner's view).
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict

import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import decode_costs, decode_iteration_costs
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.ros_io import subscription
from pi2_msgs_py.run_status import decode_status


def count(out_path: str, timeout: float) -> int:
    rclpy.init()
    node = Node("spy")
    seen = {"iteration_rows": defaultdict(list), "cost_rows": defaultdict(list), "done": False, "status": []}

    def on_iteration(b):
        m = decode_iteration_costs(b)
        seen["iteration_rows"][m.iteration].append(int(m.costs.shape[0]))

    def on_costs(b):
        m = decode_costs(b)
        seen["cost_rows"][m.iteration].extend(range(m.first, m.first + m.costs.shape[0]))

    def on_status(b):
        s = decode_status(b)
        seen["status"].append(s["state"])
        seen["done"] = seen["done"] or s["state"] == "done"

    counted = [subscription(node, t.ITERATION_COSTS, on_iteration), subscription(node, t.ROLLOUT_COSTS, on_costs)]
    subscription(node, t.RUN_STATUS, on_status)
    end = time.monotonic() + timeout
    # The learner starts once this spy subscribes to rollouts; the coordinator's iteration_costs and the
    # executors' rollout_costs are volatile, so subscribe to rollouts only once their publishers are
    # matched here (DDS discovers endpoints pair by pair: under load a reader of the learner's topic can
    # be matched seconds before this reader of the coordinator's).
    while rclpy.ok() and time.monotonic() < end and not all(s.get_publisher_count() for s in counted):
        rclpy.spin_once(node, timeout_sec=0.05)
    for tp in (t.ROLLOUTS, t.LEARNED_TRAJECTORY, t.LEARNED_COST, t.PROGRESS):  # a watcher sees everything
        subscription(node, tp, lambda b: None)
    while rclpy.ok() and not seen["done"] and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    for _ in range(10):  # collect what is still in flight
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out_path, "w") as f:
        json.dump({k: (dict(v) if isinstance(v, defaultdict) else v) for k, v in seen.items()}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if seen["done"] else 1


def late(timeout: float) -> int:
    """Subscribe with rclpy message objects, as any ROS 2 tool would, and print the first messages."""
    rclpy.init()
    node = Node("late_subscriber")
    got: dict = {}

    def on_traj(msg: JointTrajectory):
        got.setdefault(
            "trajectory",
            {
                "frame_id": msg.header.frame_id,
                "joint_names": list(msg.joint_names),
                "points": len(msg.points),
                "first_positions": list(msg.points[0].positions),
                "last_time": msg.points[-1].time_from_start.sec + msg.points[-1].time_from_start.nanosec * 1e-9,
                "received": time.time(),
            },
        )

    def on_cost(msg: Float64MultiArray):
        got.setdefault("cost", {"label": msg.layout.dim[0].label, "data": list(msg.data)})

    node.create_subscription(JointTrajectory, t.LEARNED_TRAJECTORY.name, on_traj, qos_for(t.LEARNED_TRAJECTORY))
    node.create_subscription(Float64MultiArray, t.LEARNED_COST.name, on_cost, qos_for(t.LEARNED_COST))
    end = time.monotonic() + timeout
    while rclpy.ok() and len(got) < 2 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if len(got) == 2 else 1


if __name__ == "__main__":
    if sys.argv[1] == "--late":
        sys.exit(late(float(sys.argv[2]) if len(sys.argv) > 2 else 30.0))
    sys.exit(count(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 120.0))
