"""The robot's action: ``<controller>/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory),
the interface by which arm drivers and MoveIt drive a joint_trajectory_controller.

The type comes from the workspace's ``control_msgs`` interface package, which scripts/bootstrap.sh builds
where cmake and a C compiler exist; :func:`action_type` is None (and :data:`UNAVAILABLE` says why) where it
was not built, and the robot's topic interface (topics.CONTROLLER_TRAJECTORY) is then the only one.

The goal's trajectory travels as the topic's: :func:`make_goal` takes the CDR bytes of a
trajectory_msgs/JointTrajectory (cdr.encode_joint_trajectory) and :func:`read_goal` gives it back through
cdr.decode_joint_trajectory, so that a trajectory sent as a goal is the topic's to the last bit.
Tolerances are :class:`JointToleranceSpec` (0: the server's default, −1: no limit).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from . import cdr

__all__ = [
    "ACTION_NAME",
    "ACTION_TYPE_NAME",
    "ERROR_CODES",
    "ERROR_NAMES",
    "UNAVAILABLE",
    "JointToleranceSpec",
    "GoalData",
    "action_type",
    "action_name",
    "make_goal",
    "read_goal",
    "result_text",
]

ACTION_NAME = "follow_joint_trajectory"  # relative to the controller
ACTION_TYPE_NAME = "control_msgs/action/FollowJointTrajectory"
ERROR_CODES = {  # Result.error_code: the action's constants
    "SUCCESSFUL": 0,
    "INVALID_GOAL": -1,
    "INVALID_JOINTS": -2,
    "OLD_HEADER_TIMESTAMP": -3,
    "PATH_TOLERANCE_VIOLATED": -4,
    "GOAL_TOLERANCE_VIOLATED": -5,
}
ERROR_NAMES = {v: k for k, v in ERROR_CODES.items()}
UNAVAILABLE = (
    "control_msgs is not built here (scripts/bootstrap.sh builds it where cmake and a C compiler are found): "
    "no FollowJointTrajectory action, the joint_trajectory topic only"
)


@dataclass(frozen=True)
class JointToleranceSpec:
    """One control_msgs/JointTolerance: 0 = the server's default, −1 = no limit."""

    name: str
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True, eq=False)
class GoalData:
    trajectory: cdr.JointTrajectoryData
    path_tolerance: tuple[JointToleranceSpec, ...]
    goal_tolerance: tuple[JointToleranceSpec, ...]
    goal_time_tolerance: float  # s


def action_type():
    """control_msgs.action.FollowJointTrajectory, or None where the package was not built."""
    try:
        from control_msgs.action import FollowJointTrajectory
    except ImportError:
        return None
    return FollowJointTrajectory


def action_name(controller: str) -> str:
    return f"{controller}/{ACTION_NAME}"


def _tolerances(specs: Sequence[JointToleranceSpec]) -> list:
    from control_msgs.msg import JointTolerance

    return [
        JointTolerance(
            name=s.name, position=float(s.position), velocity=float(s.velocity), acceleration=float(s.acceleration)
        )
        for s in specs
    ]


def make_goal(
    trajectory_cdr: bytes,
    path_tolerance: Sequence[JointToleranceSpec] = (),
    goal_tolerance: Sequence[JointToleranceSpec] = (),
    goal_time_tolerance: float = 0.0,
):
    """A FollowJointTrajectory.Goal holding the encoded trajectory and the tolerances."""
    from builtin_interfaces.msg import Duration
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    goal = action_type().Goal()
    goal.trajectory = deserialize_message(bytes(trajectory_cdr), JointTrajectory)
    goal.path_tolerance = _tolerances(path_tolerance)
    goal.goal_tolerance = _tolerances(goal_tolerance)
    ns = int(round(goal_time_tolerance * 1e9))
    goal.goal_time_tolerance = Duration(sec=ns // 10**9, nanosec=ns % 10**9)
    return goal


def read_goal(goal) -> GoalData:
    """The goal's trajectory (as the topic's decoder gives it) and tolerances; raises cdr.CdrError."""
    from rclpy.serialization import serialize_message

    def specs(msgs) -> tuple[JointToleranceSpec, ...]:
        return tuple(JointToleranceSpec(m.name, m.position, m.velocity, m.acceleration) for m in msgs)

    d = goal.goal_time_tolerance
    return GoalData(
        cdr.decode_joint_trajectory(serialize_message(goal.trajectory)),
        specs(goal.path_tolerance),
        specs(goal.goal_tolerance),
        d.sec + d.nanosec * 1e-9,
    )


def result_text(error_code: int, error_string: str) -> str:
    """``PATH_TOLERANCE_VIOLATED (-4): <the controller's string>``."""
    name = ERROR_NAMES.get(int(error_code), "unknown error code")
    return f"{name} ({int(error_code)}): {error_string}"
