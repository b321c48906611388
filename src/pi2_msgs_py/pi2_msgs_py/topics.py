"""Topic names, message types and QoS names of the project (no rclpy import).

Names are relative (no leading slash) so that node namespaces and remapping apply. Every topic uses
a standard interface only, so ``ros2 topic echo``, rosbag2 and Foxglove can read all of them; the
payload is its :class:`Codec` (the encoder and decoder of its module: ``pi2_msgs_py.iteration_msgs``,
``work_msgs``, ``trajectories``, ``report_msgs``, ``run_status`` or ``robot_msgs``; the layouts in
``pi2_msgs_py.layouts``, the ids in ``pi2_msgs_py.ids``). ``qos`` names a profile of
:mod:`pi2_msgs_py.qos` (``"LATCHED"``: reliable, transient local, keep last 1; ``"WORK"``:
reliable, volatile, keep all). Publishers send pre-serialized CDR bytes; subscribers use
``raw=True``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from . import iteration_msgs, report_msgs, robot_msgs, run_status, trajectories, work_msgs

__all__ = [
    "Codec",
    "Topic",
    "ROLLOUTS",
    "ROLLOUT_COSTS",
    "ROLLOUT_TRAJECTORIES",
    "NOISELESS_TRAJECTORY",
    "ROLLOUT_REQUESTS",
    "EXECUTOR_READY",
    "ITERATION_COSTS",
    "LEARNED_TRAJECTORY",
    "LEARNED_COST",
    "PROGRESS",
    "REUSED_ROLLOUTS",
    "RUN_STATUS",
    "EXECUTED_TRAJECTORIES",
    "ROBOT_TIME",
    "JOINT_STATES",
    "CONTROLLER_TRAJECTORY",
    "CLOCK",
    "ROBOT_DESCRIPTION",
    "ROBOT_INTERFACE_TOPICS",
    "DEFAULT_CONTROLLER",
    "RESET_SIMULATION",
    "ALL_TOPICS",
    "TOPICS_BY_NAME",
    "FLOAT64_MULTIARRAY",
    "JOINT_TRAJECTORY",
    "STRING",
    "JOINT_STATE",
    "CLOCK_TYPE",
]

FLOAT64_MULTIARRAY = "std_msgs/msg/Float64MultiArray"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
STRING = "std_msgs/msg/String"
JOINT_STATE = "sensor_msgs/msg/JointState"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

QosName = Literal["LATCHED", "WORK"]


@dataclass(frozen=True)
class Codec:
    """A topic's payload: ``encode(**fields) -> bytes`` validates the fields and serializes them
    (CDR); ``decode(bytes, **checks)`` validates the bytes and gives the typed value.  Both raise
    :class:`~pi2_msgs_py.ids.MessageError`."""

    encode: Callable[..., bytes]
    decode: Callable[..., Any]


@dataclass(frozen=True)
class Topic:
    """One topic: relative ``name``, ``type_name`` ('pkg/msg/Type'), QoS profile name, the role
    that publishes it and the roles that subscribe (``"any"`` = tools, dashboards), and its
    :class:`Codec`."""

    name: str
    type_name: str
    qos: QosName
    description: str
    publisher: str
    subscribers: tuple[str, ...]
    codec: Codec

    @property
    def latched(self) -> bool:
        return self.qos == "LATCHED"

    def under(self, prefix: str) -> str:
        """The name below ``prefix`` (a controller, a namespace): ``arm0/joint_trajectory_controller``
        → ``arm0/joint_trajectory_controller/joint_trajectory``; an empty prefix gives the name."""
        prefix = prefix.rstrip("/")
        return f"{prefix}/{self.name}" if prefix else self.name


ROLLOUTS = Topic(
    "rollouts",
    FLOAT64_MULTIARRAY,
    "LATCHED",
    "All K parameter samples of one iteration (constant (K, P) or per-step (K, N, P)).",
    "learner",
    ("executor", "coordinator", "recorder"),
    Codec(iteration_msgs.encode_rollouts, iteration_msgs.decode_rollouts),
)
ROLLOUT_COSTS = Topic(
    "rollout_costs",
    FLOAT64_MULTIARRAY,
    "WORK",
    "Per-step costs (n, N) of a contiguous chunk of rollouts first..first+n-1.",
    "executor",
    ("coordinator", "recorder"),
    Codec(iteration_msgs.encode_costs, iteration_msgs.decode_costs),
)
ROLLOUT_TRAJECTORIES = Topic(
    "rollout_trajectories",
    JOINT_TRAJECTORY,
    "WORK",
    "Every rollout's trajectory (executor parameter publish_trajectories); frame_id is the rollout id.",
    "executor",
    ("recorder", "any"),
    Codec(trajectories.encode_trajectory, trajectories.decode_trajectory),
)
NOISELESS_TRAJECTORY = Topic(
    "noiseless_trajectory",
    JOINT_TRAJECTORY,
    "WORK",
    "The noiseless rollout's (rollout 0's) trajectory of every iteration; frame_id is its id.",
    "executor",
    ("coordinator", "recorder"),
    Codec(trajectories.encode_trajectory, trajectories.decode_trajectory),
)
ROLLOUT_REQUESTS = Topic(
    "rollout_requests",
    FLOAT64_MULTIARRAY,
    "WORK",
    "Rollouts of an iteration that one executor (dim[1].label) is to compute: its next share, or a retry.",
    "coordinator",
    ("executor", "recorder"),
    Codec(work_msgs.encode_rollout_request, work_msgs.decode_rollout_request),
)
EXECUTOR_READY = Topic(
    "executor_ready",
    FLOAT64_MULTIARRAY,
    "WORK",
    "An executor (dim[1].label) is free for work in an iteration: [rollouts wanted, 0 = any number].",
    "executor",
    ("coordinator", "recorder"),
    Codec(work_msgs.encode_executor_ready, work_msgs.decode_executor_ready),
)
ITERATION_COSTS = Topic(
    "iteration_costs",
    FLOAT64_MULTIARRAY,
    "WORK",
    "The closed iteration's K x N per-step cost matrix.",
    "coordinator",
    ("learner", "recorder"),
    Codec(iteration_msgs.encode_iteration_costs, iteration_msgs.decode_iteration_costs),
)
LEARNED_TRAJECTORY = Topic(
    "learned_trajectory",
    JOINT_TRAJECTORY,
    "LATCHED",
    "Trajectory of the current mean (the noiseless rollout).",
    "coordinator",
    ("recorder", "any"),
    Codec(trajectories.encode_trajectory, trajectories.decode_trajectory),
)
LEARNED_COST = Topic(
    "learned_cost",
    FLOAT64_MULTIARRAY,
    "LATCHED",
    "Total cost of the learned trajectory.",
    "coordinator",
    ("recorder", "any"),
    Codec(report_msgs.encode_learned_cost, report_msgs.decode_learned_cost),
)
PROGRESS = Topic(
    "progress",
    FLOAT64_MULTIARRAY,
    "WORK",
    "Per update: [noiseless cost, exploration magnitude, best rollout cost].",
    "learner",
    ("recorder", "any"),
    Codec(report_msgs.encode_progress, report_msgs.decode_progress),
)
REUSED_ROLLOUTS = Topic(
    "reused_rollouts",
    FLOAT64_MULTIARRAY,
    "WORK",
    "Per update with reuse: the earlier rollouts it reused, rows [origin iteration, origin rollout, total cost].",
    "learner",
    ("recorder", "any"),
    Codec(report_msgs.encode_reused_rollouts, report_msgs.decode_reused_rollouts),
)
RUN_STATUS = Topic(
    "run_status",
    STRING,
    "LATCHED",
    'JSON object with the run state: {"run": ..., "state": waiting|running|done|failed|interrupted, ...}.',
    "learner",
    ("recorder", "any"),
    Codec(run_status.encode_status, run_status.decode_status),
)

EXECUTED_TRAJECTORIES = Topic(
    "executed_trajectories",
    JOINT_TRAJECTORY,
    "WORK",
    "What a robot did in a rollout, measured from joint_states and resampled onto the task's N step times; "
    "frame_id is the rollout id (planned: rollout_trajectories).",
    "robot_executor",
    ("recorder", "any"),
    Codec(trajectories.encode_trajectory, trajectories.decode_trajectory),
)
ROBOT_TIME = Topic(
    "robot_time",
    FLOAT64_MULTIARRAY,
    "WORK",
    "Per execution of a rollout on a robot, on the robot's clock (joint_states stamps): [reset s, movement s, "
    "measured 1 | faulted 0]; the id names the rollout, dim[1].label the executor.  Reset: from the latest "
    "joint state when the rollout began to the movement's start (reset service or trajectory, wait at rest, "
    "start_delay); movement: from its start to the joint state that completed it.  Sent before the "
    "rollout's cost; a rollout not sent (beyond the limits) has none.",
    "robot_executor",
    ("learner", "recorder", "any"),
    Codec(report_msgs.encode_robot_time, report_msgs.decode_robot_time),
)

ALL_TOPICS: tuple[Topic, ...] = (
    ROLLOUTS,
    ROLLOUT_COSTS,
    ROLLOUT_TRAJECTORIES,
    NOISELESS_TRAJECTORY,
    ROLLOUT_REQUESTS,
    EXECUTOR_READY,
    ITERATION_COSTS,
    LEARNED_TRAJECTORY,
    LEARNED_COST,
    PROGRESS,
    REUSED_ROLLOUTS,
    RUN_STATUS,
    EXECUTED_TRAJECTORIES,
    ROBOT_TIME,
)

# The robot's side: the standard interfaces of a ros2_control robot (joint_trajectory_controller,
# joint_state_broadcaster, a simulator's clock).  Not ours, not recorded; the robot executor is their
# client and sim_robot's sim_arm their server.  CONTROLLER_TRAJECTORY is relative to the controller's
# name (``<controller>/joint_trajectory``).  A robot may publish joint_states BEST_EFFORT (the robot
# executor's parameter joint_states_reliability); sim_arm publishes it WORK, so that a reader that
# falls behind an as-fast-as-possible simulation loses nothing.
JOINT_STATES = Topic(
    "joint_states",
    JOINT_STATE,
    "WORK",
    "The robot's joints (any order, any extra joints): position, velocity, effort, stamped by the robot's clock.",
    "robot",
    ("robot_executor", "any"),
    Codec(robot_msgs.encode_joint_state, robot_msgs.decode_joint_state),
)
CONTROLLER_TRAJECTORY = Topic(
    "joint_trajectory",
    JOINT_TRAJECTORY,
    "WORK",
    "The trajectory a joint_trajectory_controller is to execute (header.stamp 0: now; else its start).",
    "robot_executor",
    ("robot",),
    Codec(trajectories.encode_trajectory, trajectories.decode_trajectory),
)
CLOCK = Topic(
    "/clock",
    CLOCK_TYPE,
    "WORK",
    "A simulated robot's time (nodes follow it with use_sim_time:=true).",
    "robot",
    ("any",),
    Codec(robot_msgs.encode_clock, robot_msgs.decode_clock),
)
ROBOT_INTERFACE_TOPICS: tuple[Topic, ...] = (JOINT_STATES, CONTROLLER_TRAJECTORY, CLOCK)
# A real robot's description, as robot_state_publisher offers it (transient local, reliable, keep last 1):
# a robot executor may read its URDF here instead of a file (robot_executor's robot_description_topic).
ROBOT_DESCRIPTION = Topic(
    "robot_description",
    STRING,
    "LATCHED",
    "The robot's URDF text (robot_state_publisher's); its joint limits bound what a robot executor sends.",
    "robot",
    ("robot_executor", "any"),
    Codec(robot_msgs.encode_robot_description, robot_msgs.decode_robot_description),
)
DEFAULT_CONTROLLER = "joint_trajectory_controller"  # ros2_control's usual name of the controller
RESET_SIMULATION = "reset_simulation"  # the std_srvs/Trigger service of a simulated robot (sim_arm's)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in ALL_TOPICS}
