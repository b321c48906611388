"""The robot executor's robot I/O (ROS): the robot's joint states and description in, trajectories out
to its controller (its topic, or goals of its FollowJointTrajectory action), its reset service, and
the ``executed_trajectories`` and ``robot_time`` it reports.  What comes in goes to the robot back end
(:class:`~.robot_backend.RobotBackend`, through ``feed``); :meth:`RobotIO.act` carries out the back
end's robot actions.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from pi2_msgs_py import topics as t
from pi2_msgs_py import trajectory_action as ta
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.report_msgs import encode_robot_time
from pi2_msgs_py.ros_io import StartupError, message_class, publisher
from pi2_msgs_py.trajectories import encode_trajectory

from .executor_io import TICK
from .robot_backend import DropActionClient, Finish, PublishExecuted, RobotBackend, RobotNames, SendTrajectory
from .robot_execution import CallReset
from .robot_share import Executed, Log

__all__ = ["RobotIO", "robot_names"]


def robot_names(node: Node, params) -> RobotNames:
    """The resolved names of the robot executor's parameters (``params``, a RobotExecutorParams)."""
    resolve = node.resolve_topic_name
    return RobotNames(
        states=resolve(params.joint_states_topic),
        action=resolve(ta.action_name(params.controller)),
        trajectory=resolve(t.CONTROLLER_TRAJECTORY.under(params.controller)),
        reset=params.reset_service and resolve(params.reset_service),
        description=params.robot_description_topic and resolve(params.robot_description_topic),
    )


class RobotIO:
    """The robot's endpoints of ``node``; ``command_path`` is the parameter's, or "topic" when it was
    auto and the action's type is not there (refused when it was action); the back end's start-up
    settles auto.  ``tolerances``: the goals'.  :meth:`serve` before the node spins; ``finished`` and
    ``exit_code`` are the node's."""

    def __init__(self, node: Node, params, names: RobotNames, executor: str, tolerances: dict) -> None:
        self.node, self.names, self.executor, self.tolerances = node, names, executor, tolerances
        self.backend: RobotBackend | None = None
        self.feed: Callable = lambda actions: None
        self.finished, self.exit_code = False, 0
        self.command_path, self._action_client = params.command_path, None
        if self.command_path != "topic":
            action = ta.action_type()
            if action is None:
                if self.command_path == "action":
                    raise StartupError(f"parameter 'command_path' is 'action', but {ta.UNAVAILABLE}")
                self.command_path = "topic"
            else:
                from rclpy.action import ActionClient

                self._action_client = ActionClient(node, action, names.action)
        if names.description:
            description = message_class(t.ROBOT_DESCRIPTION.type_name)
            qos = qos_for(t.ROBOT_DESCRIPTION)
            node.create_subscription(description, names.description, self._on_description, qos, raw=True)
        self._executed = publisher(node, t.EXECUTED_TRAJECTORIES)
        self._robot_time = publisher(node, t.ROBOT_TIME)
        command = message_class(t.CONTROLLER_TRAJECTORY.type_name)
        self._command = node.create_publisher(command, names.trajectory, qos_for(t.CONTROLLER_TRAJECTORY))
        reliable = params.joint_states_reliability == "reliable"
        state_qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        )
        state = message_class(t.JOINT_STATES.type_name)
        node.create_subscription(state, names.states, self._on_state, state_qos, raw=True)
        self._reset = node.create_client(Trigger, params.reset_service) if params.reset_service else None

    # -- the node's answers to the start-up's and the back end's questions ------------------------------
    def server_ready(self) -> bool:
        return self._action_client.server_is_ready()

    def subscribers(self) -> int:
        return self._command.get_subscription_count()

    def reset_ready(self) -> bool:
        return self._reset.service_is_ready()

    def serve(self, backend: RobotBackend, feed: Callable) -> None:
        """From now on what the robot says goes to ``backend``, its actions to ``feed``."""
        self.backend, self.feed = backend, feed
        self.node.create_timer(TICK, self._tick)

    def describe(self) -> str:
        """The start-up's line: where joint states come from, trajectories go and resets are made."""
        n = self.names
        path = {
            "topic": f"to {n.trajectory}",
            "action": f"as goals of {n.action}",
            "auto": f"as goals of {n.action} if its server is found, else to {n.trajectory}",
        }[self.command_path]
        reset = f"by {n.reset}" if n.reset else "trajectory"
        return f"joint states on {n.states}, trajectories {path}, reset {reset}"

    # -- inputs ----------------------------------------------------------------------------------------
    def _on_description(self, data: bytes) -> None:
        self.feed(self.backend.on_description(data, time.monotonic()))

    def _on_state(self, data: bytes) -> None:
        self.feed(self.backend.on_state(data, time.monotonic()))

    def _tick(self) -> None:
        self.feed(self.backend.tick(time.monotonic()))

    def _on_reset_reply(self, future) -> None:
        try:
            res = future.result()
            ok, text = bool(res.success), str(res.message)
        except Exception as exc:  # the service went away
            ok, text = False, str(exc)
        self.feed(self.backend.on_reset_reply(ok, text, time.monotonic()))

    def _on_goal_response(self, goal: int, future) -> None:
        now = time.monotonic()
        try:
            handle = future.result()
        except Exception as exc:  # the server went away
            return self.feed(self.backend.on_goal_refused(goal, str(exc), now))
        if not handle.accepted:
            return self.feed(self.backend.on_goal_refused(goal, None, now))
        handle.get_result_async().add_done_callback(lambda f, n=goal: self._on_goal_result(n, f))

    def _on_goal_result(self, goal: int, future) -> None:
        try:
            res = future.result()
            status, code, text = res.status, res.result.error_code, res.result.error_string
        except Exception as exc:  # the server went away
            status, code, text = 0, ta.ERROR_CODES["INVALID_GOAL"], str(exc)
        self.feed(self.backend.on_goal_done(goal, status, code, text, time.monotonic()))

    # -- outputs ---------------------------------------------------------------------------------------
    def act(self, a) -> None:
        if isinstance(a, CallReset):
            self._reset.call_async(Trigger.Request()).add_done_callback(self._on_reset_reply)
        elif isinstance(a, SendTrajectory):
            if self.backend.command_path == "topic":
                return self._command.publish(a.data)
            future = self._action_client.send_goal_async(ta.make_goal(a.data, **self.tolerances))
            future.add_done_callback(lambda f, n=a.goal: self._on_goal_response(n, f))
        elif isinstance(a, Executed):
            msg = a.key.msg
            self._robot_time.publish(
                encode_robot_time(
                    run=msg.run,
                    iteration=msg.iteration,
                    rollout=a.key.k,
                    executor=self.executor,
                    reset=a.time.reset,
                    movement=a.time.movement,
                    measured=a.measured,
                )
            )
        elif isinstance(a, PublishExecuted):
            self._executed.publish(
                encode_trajectory(
                    run=a.run,
                    iteration=a.iteration,
                    rollout=a.rollout,
                    stamp_ns=time.time_ns(),
                    joint_names=self.backend.task.joint_names,
                    times=a.times,
                    positions=a.motion.positions[0],
                    velocities=a.motion.velocities[0],
                    accelerations=a.motion.accelerations[0],
                )
            )
        elif isinstance(a, Log):  # one call site per severity (rclpy's logger insists)
            if a.level == "error":
                self.node.get_logger().error(a.text)
            elif a.level == "warning":
                self.node.get_logger().warning(a.text)
            else:
                self.node.get_logger().info(a.text)
        elif isinstance(a, DropActionClient):
            self._action_client.destroy()
            self._action_client = None
        elif isinstance(a, Finish):
            self.exit_code, self.finished = a.exit_code, True
