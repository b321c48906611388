"""The executor node's parameters as data (no rclpy): declared by the node
(``ros_io.declare_table``) and checked by the launcher before anything starts.  The ``task.*``
parameters are the task's (``task_params``)."""
from __future__ import annotations

from pi2_msgs_py.params import RUN_ID_PATTERN, RUN_ID_TEXT, ParamSpec

__all__ = ["EXECUTOR_PARAMS", "TRAJECTORY_POLICIES"]

TRAJECTORY_POLICIES = ("all", "none")

EXECUTOR_PARAMS = {s.name: s for s in (
    ParamSpec("publish_trajectories", "string", "all", "publish every rollout's trajectory on rollout_trajectories "
              "(all) or not (none); the noiseless one always goes to noiseless_trajectory",
              choices=TRAJECTORY_POLICIES),
    ParamSpec("latency", "double", 0.0, "added seconds per rollout, standing in for a robot or simulator",
              0.0, 3600.0),
    ParamSpec("expected_subscribers", "integer", 1, "start computing when this many nodes subscribe to "
              "rollout_costs (coordinator + recorder + monitors)", 1, 10**6),
    ParamSpec("batch", "integer", 0, "rollouts asked for at a time (0: the coordinator's share, which shrinks "
              "as the iteration fills up)", 0, 10**6),
    ParamSpec("executor_id", "string", "", "this executor's name towards the coordinator, 1-64 characters of "
              "[A-Za-z0-9_-] (default: the node name and a random suffix)",
              pattern=RUN_ID_PATTERN, pattern_text=RUN_ID_TEXT),
    ParamSpec("run_id", "string", "", "serve only this run (default: the first run heard of)",
              pattern=RUN_ID_PATTERN, pattern_text=RUN_ID_TEXT),
)}
