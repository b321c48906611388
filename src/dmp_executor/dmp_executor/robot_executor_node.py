"""robot_executor: an executor that executes each rollout on a robot and costs what it measured.

It pulls work from the coordinator exactly as ``executor`` does (it is one, see executor_node.py),
but a rollout is not costed from the DMP's integration: its planned trajectory (positions,
velocities, accelerations at the task's N step times) goes to the robot's controller, the robot's
``joint_states`` during the movement are resampled onto the step times
(dmp_executor.measured_motion) and the task's own cost of that *measured* motion is published on
``rollout_costs``; for a discrete task the measurement goes on after T until the arm is at rest or
``settle_time`` has passed, and the cost's terminal terms are those of the settled state
(docs/explanation/measured_costs.md).  One rollout at a time: before each, the robot is brought to the task's start
(``reset_service``, a simulator's exact reset, where it exists; else a smooth reset trajectory)
and must be there at rest.  The protocol and the policy (limits, re-execution, giving up) are
dmp_executor.robot_execution's; this node decodes, calls it and carries out its actions.

Trajectories go to the controller as goals of its ``<controller>/follow_joint_trajectory`` action
(control_msgs/FollowJointTrajectory, with ``path_tolerance``, ``goal_tolerance`` and
``goal_time_tolerance``; a rejected or aborted goal is a fault naming the controller's error) or
on its ``<controller>/joint_trajectory`` topic: ``command_path`` action, topic, or auto (the action
when its server is found within ``action_timeout`` s of the robot's first joint state; the log says
which).  The reset trajectory takes the same path.

Published: ``rollout_costs``, ``rollout_trajectories`` (planned), ``noiseless_trajectory``,
``executed_trajectories`` (measured, with the settle phase, the settled state last; frame_id is the
rollout id), so a recording shows planned against executed for every rollout, and ``robot_time`` (every
execution's reset and movement seconds on the robot's clock, before its cost: the learner sums them into
the result's robot time).

Safety: a rollout whose planned motion leaves the task's joint limits (task.position_min/max,
velocity_max, acceleration_max, within the robot model's: task.robot_model, or the URDF read from
``robot_description_topic`` before any work is taken) is never sent; its cost is the planned cost plus the
graded limit penalty (dmp_executor.joint_limits), counted (``limit_violations``) and logged (rate-limited).

Faults give a log line and no cost: the rollout is re-executed (up to ``max_attempts``), and a
robot that stops answering gives up its share, so the coordinator hands it to another executor.
With no joint state within ``startup_timeout`` the executor says which topics it waited on and
exits with code 1.

    ros2 run dmp_executor robot_executor --ros-args --params-file config/discrete_2d.yaml \\
        -p controller:=arm0/joint_trajectory_controller -p joint_states_topic:=arm0/joint_states \\
        -p reset_service:=arm0/reset_simulation
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("robot_executor", __name__)  # first: a stop while this node imports prints one line, no traceback

import time

import numpy as np
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from pi2_msgs_py import cdr
from pi2_msgs_py import topics as t
from pi2_msgs_py import trajectory_action as ta
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import IterationSamples
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.report_msgs import encode_robot_time
from pi2_msgs_py.robot_msgs import JointStateReader, decode_robot_description
from pi2_msgs_py.ros_io import StartupError, message_class, publisher, run_node
from pi2_msgs_py.trajectories import encode_trajectory

from .executor_node import ExecutorNode
from .executor_params import RobotExecutorParams, robot_settings
from .measured_motion import JointSelection, MeasurementError, executed_with_settle
from .robot_execution import CallReset, JointSample, RobotSettings, Send
from .robot_share import Costed, Executed, GaveUp, Log, RobotExecution, ShareDone, Skipped
from .task import Task, TaskError

SUCCEEDED = 4  # action_msgs/GoalStatus.STATUS_SUCCEEDED


class RolloutKey:
    """Rollout ``k`` of a Rollouts message, as the pure execution names it (``run/iteration/k``)."""

    __slots__ = ("msg", "k")

    def __init__(self, msg: IterationSamples, k: int) -> None:
        self.msg, self.k = msg, k

    def __str__(self) -> str:
        return f"{self.msg.run}/{self.msg.iteration}/{self.k}"


class RobotExecutorNode(ExecutorNode):
    PARAMS = RobotExecutorParams
    EXECUTABLE = "dmp_executor/robot_executor"

    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__(command_line, "robot_executor")
        p = self.params
        self.controller, self.states_topic = p.controller, p.joint_states_topic
        reliability, self.reset_name = p.joint_states_reliability, p.reset_service
        self.startup_timeout = p.startup_timeout
        self.command_path, self.action_timeout = p.command_path, p.action_timeout
        self.states_name = self.resolve_topic_name(self.states_topic)
        self.traj_name = self.resolve_topic_name(t.CONTROLLER_TRAJECTORY.under(self.controller))
        self.action_name = self.resolve_topic_name(ta.action_name(self.controller))
        names = self.task.joint_names
        self._tolerances = {
            "path_tolerance": [ta.JointToleranceSpec(n, p.path_tolerance) for n in names] if p.path_tolerance else [],
            "goal_tolerance": [ta.JointToleranceSpec(n, p.goal_tolerance) for n in names] if p.goal_tolerance else [],
            "goal_time_tolerance": p.goal_time_tolerance,
        }
        self._settings = robot_settings(
            p,
            joint_states_topic=self.states_name,
            exact_reset=bool(self.reset_name),
            exact_rest=p.reset_service_rest == "exact",
        )
        self.execution: RobotExecution | None = None  # made once the command path is known
        self._action_client = None
        if self.command_path != "topic":
            action = ta.action_type()
            if action is None:
                if self.command_path == "action":
                    raise StartupError(f"parameter 'command_path' is 'action', but {ta.UNAVAILABLE}")
                self.command_path = "topic"
            else:
                from rclpy.action import ActionClient

                self._action_client = ActionClient(self, action, self.action_name)
        self.description_name = p.robot_description_topic and self.resolve_topic_name(p.robot_description_topic)
        self._described = not self.description_name  # no work before the robot's description, if it is read
        if self.description_name:
            self.create_subscription(
                message_class(t.ROBOT_DESCRIPTION.type_name),
                self.description_name,
                self._on_description,
                qos_for(t.ROBOT_DESCRIPTION),
                raw=True,
            )
        self.joints = JointSelection(names)
        self._read_state = JointStateReader()
        self._executed = publisher(self, t.EXECUTED_TRAJECTORIES)
        self._robot_time = publisher(self, t.ROBOT_TIME)
        self._command = self.create_publisher(
            message_class(t.CONTROLLER_TRAJECTORY.type_name), self.traj_name, qos_for(t.CONTROLLER_TRAJECTORY)
        )
        state_qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        )
        self.create_subscription(
            message_class(t.JOINT_STATES.type_name), self.states_name, self._on_state, state_qos, raw=True
        )
        self._reset = self.create_client(Trigger, self.reset_name) if self.reset_name else None
        self._in_execute = False
        self.executed = 0
        self._born = time.monotonic()
        self._first_state: float | None = None  # wall time of the robot's first joint state
        self._latest: tuple[JointSample, float] | None = None  # its latest before the path was chosen
        self._robot_seen = False
        self.finished = False
        self.exit_code = 0
        self.create_timer(0.05, self._robot_tick)
        path = {
            "topic": f"to {self.traj_name}",
            "action": f"as goals of {self.action_name}",
            "auto": f"as goals of {self.action_name} if its server is found, else to {self.traj_name}",
        }[self.command_path]
        self.get_logger().info(
            f"robot executor {self.executor_id}: joint states on {self.states_name}, trajectories "
            f"{path}, reset "
            f"{'by ' + self.resolve_topic_name(self.reset_name) if self.reset_name else 'trajectory'}"
        )

    def _on_description(self, data: bytes) -> None:
        """The robot's URDF (robot_description_topic): the task rebuilt with its limits, once."""
        if self._described:
            return
        try:
            text = decode_robot_description(data)
        except MessageError as exc:
            return self.drops.drop(self.description_name, "malformed", str(exc))
        try:
            self.task = Task.from_params(self.task.to_params(), robot_text=text)
        except TaskError as exc:
            self.get_logger().error(f"robot description on {self.description_name}: {exc}")
            self.exit_code, self.finished = 2, True
            return
        self._described = True
        lim = self.task.limits
        self.get_logger().info(
            f"robot description on {self.description_name}: joints {', '.join(self.task.joint_names)}, "
            f"positions within {lim.position_min.tolist() if lim.position_min is not None else 'no lower'} .. "
            f"{lim.position_max.tolist() if lim.position_max is not None else 'no upper'}"
        )
        if self.execution is None and self._first_state is not None:
            self._choose_path(time.monotonic())  # the robot answered before its description came

    # -- pulling work (ExecutorNode) -------------------------------------------------------------
    def _connected(self) -> bool:
        return self._described and self._robot_seen and self.execution is not None and super()._connected()

    def _busy(self) -> bool:
        return self.execution is not None and self.execution.busy

    def _wanted(self, key: RolloutKey) -> bool:
        cur = self._current
        return cur is not None and (cur.run, cur.iteration) == (key.msg.run, key.msg.iteration)

    def _execute(self, msg: IterationSamples, indices: list[int]) -> None:
        self._in_execute = True  # _tick says ready itself if the share is done at once (all beyond limits)
        try:
            rollouts = [(RolloutKey(msg, k), msg.samples[k : k + 1]) for k in indices]
            self._act(self.execution.submit(rollouts, time.monotonic()))
        finally:
            self._in_execute = False

    # -- carrying out the execution's actions -----------------------------------------------------
    def _act(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, CallReset):
                if not self._reset.service_is_ready():
                    reason = f"reset service {self.resolve_topic_name(self.reset_name)} is not there"
                    self._act(self.execution.fail(reason, time.monotonic()))
                    continue
                self._reset.call_async(Trigger.Request()).add_done_callback(self._on_reset_reply)
            elif isinstance(a, Send):
                self._send(a)
            elif isinstance(a, Executed):
                msg = a.key.msg
                self._robot_time.publish(
                    encode_robot_time(
                        run=msg.run,
                        iteration=msg.iteration,
                        rollout=a.key.k,
                        executor=self.executor_id,
                        reset=a.time.reset,
                        movement=a.time.movement,
                        measured=a.measured,
                    )
                )
            elif isinstance(a, Costed):
                self._costed(a)
            elif isinstance(a, Skipped):
                self.drops.drop(t.ROLLOUTS.name, a.reason, str(a.key))
            elif isinstance(a, Log):  # one call site per severity (rclpy's logger insists)
                if a.level == "error":
                    self.get_logger().error(a.text)
                elif a.level == "warning":
                    self.get_logger().warning(a.text)
                else:
                    self.get_logger().info(a.text)
            elif isinstance(a, GaveUp):
                self._robot_seen = a.robot_answering
            elif isinstance(a, ShareDone):
                if not self._in_execute:
                    self._share_done()

    def _send(self, a: Send) -> None:
        data = cdr.encode_joint_trajectory(
            stamp_ns=a.stamp_ns,
            frame_id="",
            joint_names=self.task.joint_names,
            times=a.times,
            positions=a.positions,
            velocities=a.velocities,
            accelerations=a.accelerations,
        )
        if self.command_path == "topic":
            self._command.publish(data)
            return
        goal = ta.make_goal(data, **self._tolerances)
        future = self._action_client.send_goal_async(goal)
        future.add_done_callback(lambda f, n=a.goal: self._on_goal_response(n, f))

    def _on_goal_response(self, goal: int, future) -> None:
        now = time.monotonic()
        try:
            handle = future.result()
        except Exception as exc:  # the server went away
            return self._act(self.execution.on_goal_result(goal, False, False, str(exc), now))
        if not handle.accepted:
            text = f"goal rejected by {self.action_name} (its log says why)"
            return self._act(self.execution.on_goal_result(goal, False, False, text, now))
        handle.get_result_async().add_done_callback(lambda f, n=goal: self._on_goal_result(n, f))

    def _on_goal_result(self, goal: int, future) -> None:
        try:
            res = future.result()
            status, code, text = res.status, res.result.error_code, res.result.error_string
        except Exception as exc:  # the server went away
            status, code, text = 0, ta.ERROR_CODES["INVALID_GOAL"], str(exc)
        ok = status == SUCCEEDED and code == ta.ERROR_CODES["SUCCESSFUL"]
        name = ta.ERROR_NAMES.get(code, "")
        self._act(
            self.execution.on_goal_result(goal, True, ok, ta.result_text(code, text), time.monotonic(), code=name)
        )

    def _on_reset_reply(self, future) -> None:
        try:
            res = future.result()
            ok, text = bool(res.success), str(res.message)
        except Exception as exc:  # the service went away
            ok, text = False, str(exc)
        self._act(self.execution.on_reset_reply(ok, text, time.monotonic()))

    def _costed(self, a: Costed) -> None:
        msg, k = a.key.msg, a.key.k
        if a.measured is None:  # beyond the limits: the planned cost plus the penalty
            self._publish_results(msg, [k], a.planned, a.cost)
            return
        if not self._wanted(a.key) or not np.all(np.isfinite(a.cost)):
            return
        self.executed += 1
        times, m = executed_with_settle(a.measured, a.settle, self.task.dmp.times)  # the settle phase too
        self._executed.publish(
            encode_trajectory(
                run=msg.run,
                iteration=msg.iteration,
                rollout=k,
                stamp_ns=time.time_ns(),
                joint_names=self.task.joint_names,
                times=times,
                positions=m.positions[0],
                velocities=m.velocities[0],
                accelerations=m.accelerations[0],
            )
        )
        self._publish_results(msg, [k], a.planned, a.cost)

    # -- the robot --------------------------------------------------------------------------------
    def _choose_path(self, now: float) -> None:
        """Once the robot answers (and its description, if read, came): the command path (auto: the action
        if its server is there)."""
        if not self._described:
            return  # the execution takes the task with the description's limits
        if self.command_path == "auto":
            if not self._action_client.server_is_ready():
                if now - self._first_state < self.action_timeout:
                    return
                self.command_path = "topic"
                self._action_client.destroy()
                self._action_client = None
            else:
                self.command_path = "action"
        if self.command_path == "action" and not self._action_client.server_is_ready():
            return  # asked for: wait for it (the startup timeout names it)
        if self.command_path == "topic" and self._command.get_subscription_count() == 0:
            return  # a trajectory sent before the controller's subscriber is matched is lost or late

        self.execution = RobotExecution(
            self.task,
            RobotSettings(**{**self._settings.__dict__, "action": self.command_path == "action"}),
            wanted=self._wanted,
            guard=lambda compute, key: self._costing(compute, key.msg, [key.k]),
        )
        self.execution.on_joint_state(*self._latest)  # where the robot is (idle: no actions)
        self._robot_seen = True
        target = self.action_name if self.command_path == "action" else self.traj_name
        self.get_logger().info(
            f"robot answers on {self.states_name}; trajectories go "
            f"{'as goals of' if self.command_path == 'action' else 'to'} {target} ({self.command_path})"
        )
        self._tick()

    def _on_state(self, data: bytes) -> None:
        try:
            js = self._read_state(data)
            cols = self.joints.columns(js.names)
        except (MessageError, MeasurementError) as exc:
            return self.drops.drop(self.states_name, "malformed", str(exc))
        now = time.monotonic()
        sample = JointSample(js.stamp_ns, js.positions[cols], js.velocities[cols] if js.velocities.size else None)
        if self._first_state is None:
            self._first_state = now
        if self.execution is None:
            self._latest = (sample, now)
            return self._choose_path(now)
        if not self._robot_seen:
            self._robot_seen = True
            self._tick()
        self._act(self.execution.on_joint_state(sample, now))

    def _robot_tick(self) -> None:
        now = time.monotonic()
        if not self._described and now - self._born > self.startup_timeout:
            self.get_logger().error(
                f"no robot description on {self.description_name} within {self.startup_timeout:g} s: is "
                f"robot_state_publisher running?"
            )
            self.exit_code, self.finished = 1, True
            return
        if self.execution is None:
            if self._first_state is not None:
                self._choose_path(now)
            if self.execution is None and now - self._born > self.startup_timeout:
                waited = [self.states_name, self.action_name if self.command_path == "action" else self.traj_name]
                waited += [self.resolve_topic_name(self.reset_name)] if self.reset_name else []
                what = (
                    f"no JointState on {self.states_name}"
                    if self._first_state is None
                    else f"no server of {self.action_name} (command_path action)"
                    if self.command_path != "topic"
                    else f"no subscriber of {self.traj_name} (command_path topic)"
                )
                self.get_logger().error(
                    f"{what} within {self.startup_timeout:g} s: is the robot running? (waited on {', '.join(waited)})"
                )
                self.exit_code, self.finished = 1, True
            return
        self._act(self.execution.tick(now))


def main(args=None) -> int:
    return run_node(RobotExecutorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
