"""The executor node's parameters as data (no rclpy): declared by the node
(its struct, ``param_struct``: ``declare``) and checked by the launcher before anything starts.  The ``task.*``
parameters are the task's (``task_params``)."""

from __future__ import annotations

from pi2_msgs_py import topics as t
from pi2_msgs_py.param_struct import param_struct
from pi2_msgs_py.params import RUN_ID_PATTERN, RUN_ID_TEXT, ParamSpec

from .robot_execution import RobotSettings

__all__ = [
    "EXECUTOR_PARAMS",
    "ROBOT_EXECUTOR_PARAMS",
    "ExecutorParams",
    "RobotExecutorParams",
    "robot_settings",
    "TRAJECTORY_POLICIES",
    "RELIABILITIES",
    "COMMAND_PATHS",
]

TRAJECTORY_POLICIES = ("all", "none")

EXECUTOR_PARAMS = {
    s.name: s
    for s in (
        ParamSpec(
            "publish_trajectories",
            "string",
            "all",
            "publish every rollout's trajectory on rollout_trajectories "
            "(all) or not (none); the noiseless one always goes to noiseless_trajectory",
            choices=TRAJECTORY_POLICIES,
        ),
        ParamSpec(
            "latency", "double", 0.0, "added seconds per rollout, standing in for a robot or simulator", 0.0, 3600.0
        ),
        ParamSpec(
            "expected_subscribers",
            "integer",
            1,
            "start computing when this many nodes subscribe to rollout_costs (coordinator + recorder + monitors)",
            1,
            10**6,
        ),
        ParamSpec(
            "batch",
            "integer",
            0,
            "rollouts asked for at a time (0: the coordinator's share, which shrinks as the iteration fills up)",
            0,
            10**6,
        ),
        ParamSpec(
            "executor_id",
            "string",
            "",
            "this executor's name towards the coordinator, 1-64 characters of "
            "[A-Za-z0-9_-] (default: the node name and a random suffix)",
            pattern=RUN_ID_PATTERN,
            pattern_text=RUN_ID_TEXT,
        ),
        ParamSpec(
            "run_id",
            "string",
            "",
            "serve only this run (default: the first run heard of)",
            pattern=RUN_ID_PATTERN,
            pattern_text=RUN_ID_TEXT,
        ),
    )
}

RELIABILITIES = ("reliable", "best_effort")
COMMAND_PATHS = ("auto", "action", "topic")
_ROBOT = RobotSettings()  # the robot session's defaults, the only ones

ROBOT_EXECUTOR_PARAMS = {
    **{n: s for n, s in EXECUTOR_PARAMS.items() if n != "latency"},
    **{
        s.name: s
        for s in (
            ParamSpec(
                "controller",
                "string",
                t.DEFAULT_CONTROLLER,
                "the robot's joint_trajectory_controller: trajectories go to <controller>/joint_trajectory",
            ),
            ParamSpec(
                "joint_states_topic", "string", _ROBOT.joint_states_topic, "the robot's sensor_msgs/JointState topic"
            ),
            ParamSpec(
                "joint_states_reliability",
                "string",
                "reliable",
                "QoS of the joint_states reader (best_effort for a robot that publishes so)",
                choices=RELIABILITIES,
            ),
            ParamSpec(
                "reset_service",
                "string",
                "",
                "std_srvs/Trigger service that puts the robot exactly at the start "
                "at rest (a simulator's, e.g. arm0/reset_simulation); empty: a reset trajectory",
            ),
            ParamSpec(
                "reset_service_rest",
                "string",
                "exact",
                "after reset_service, the reset state is the first joint state at the start and at rest: exact "
                "(q̇ = 0, a simulator's reset) or tolerance (|q̇| within velocity_tolerance, a real robot's homing)",
                choices=("exact", "tolerance"),
            ),
            ParamSpec(
                "robot_description_topic",
                "string",
                "",
                "read the robot's URDF from this topic (std_msgs/String, transient local, as robot_state_publisher "
                "offers it; e.g. robot_description) instead of task.robot_model: no work is taken before it "
                "arrives, and its joint limits bound what is sent; empty: none",
            ),
            ParamSpec(
                "position_tolerance",
                "double",
                _ROBOT.position_tolerance,
                "at the start: |q - start| below this (rad)",
                1e-9,
                10.0,
            ),
            ParamSpec(
                "velocity_tolerance", "double", _ROBOT.velocity_tolerance, "at rest: |q̇| below this (rad/s)", 1e-9, 10.0
            ),
            ParamSpec(
                "joint_state_timeout",
                "double",
                _ROBOT.joint_state_timeout,
                "s of wall time without a joint state = a fault",
                0.01,
                3600.0,
            ),
            ParamSpec(
                "reset_timeout", "double", _ROBOT.reset_timeout, "s of wall time to reach the start", 0.01, 3600.0
            ),
            ParamSpec(
                "start_delay",
                "double",
                _ROBOT.start_delay,
                "s on the robot's clock between the state at the start and the "
                "trajectory's header.stamp (a real robot: enough for the message to arrive)",
                0.0,
                60.0,
            ),
            ParamSpec(
                "reset_velocity",
                "double",
                _ROBOT.reset_velocity,
                "peak joint speed of a reset trajectory (rad/s)",
                1e-6,
                100.0,
            ),
            ParamSpec(
                "settle_time",
                "double",
                _ROBOT.settle_time,
                "discrete tasks: after the movement's end T keep measuring until every task joint is at rest "
                "(|q̇| within velocity_tolerance) or this many s of the robot's clock have passed; the terminal "
                "terms are costed at that state and the motion after T is costed (not at rest by then: costed "
                "where the arm was, logged)",
                0.0,
                600.0,
            ),
            ParamSpec("startup_timeout", "double", 30.0, "s to wait for the robot's first joint state", 0.1, 3600.0),
            ParamSpec(
                "max_attempts", "integer", _ROBOT.max_attempts, "executions of a rollout before it is given up", 1, 100
            ),
            ParamSpec(
                "command_path",
                "string",
                "auto",
                "how trajectories go to the controller: action (<controller>/follow_joint_trajectory, "
                "control_msgs/FollowJointTrajectory goals with tolerances and results), topic "
                "(<controller>/joint_trajectory), auto (the action when its server is found at start)",
                choices=COMMAND_PATHS,
            ),
            ParamSpec(
                "action_timeout",
                "double",
                2.0,
                "auto: s after the robot's first joint state to wait for the action's server",
                0.0,
                3600.0,
            ),
            ParamSpec(
                "path_tolerance",
                "double",
                0.0,
                "action: |desired - actual| position bound while moving, every joint (rad; 0: the "
                "controller's default, -1: none); beyond it the controller aborts the goal",
                -1.0,
                100.0,
            ),
            ParamSpec(
                "goal_tolerance",
                "double",
                0.0,
                "action: |final - actual| position bound at the end, every joint (rad; 0: the "
                "controller's default, -1: none)",
                -1.0,
                100.0,
            ),
            ParamSpec(
                "goal_time_tolerance",
                "double",
                _ROBOT.goal_time,
                "action: s after the trajectory's end to be within goal_tolerance, else the controller aborts "
                "with GOAL_TOLERANCE_VIOLATED (measured, costed where the arm is; the executor waits this long "
                "plus joint_state_timeout for the result); 0: the controller's default, which may be no limit",
                0.0,
                3600.0,
            ),
        )
    },
}
"""The robot executor's: the executor's without ``latency`` (a robot has its own), and the robot's."""

#: the executor's parameters as one typed value; the robot executor's
ExecutorParams = param_struct("ExecutorParams", EXECUTOR_PARAMS, node="executor (dmp_executor/executor)")
RobotExecutorParams = param_struct(
    "RobotExecutorParams", ROBOT_EXECUTOR_PARAMS, node="robot_executor (dmp_executor/robot_executor)"
)
#: RobotSettings' fields that are not a parameter of the same name: the parameter they are made of
_SETTING_FROM = {"goal_time": "goal_time_tolerance"}


def robot_settings(params, **known) -> RobotSettings:
    """The robot session's settings of the robot executor's parameters (``params``, a
    :data:`RobotExecutorParams`): every field of ``RobotSettings`` that is a parameter (or made of one,
    ``goal_time`` of ``goal_time_tolerance``) from it, the others from ``known`` (what the node found:
    the resolved joint_states topic, whether it resets exactly)."""
    from dataclasses import fields

    values = {}
    for f in fields(RobotSettings):
        source = _SETTING_FROM.get(f.name, f.name)
        if f.name not in known and source in params.SPECS:
            values[f.name] = getattr(params, source)
    return RobotSettings(**values, **known)
