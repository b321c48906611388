"""sim_arm: a MuJoCo arm with the interfaces of a ros2_control robot (joint_trajectory_controller
plus joint_state_broadcaster), for learning on a robot without one.

* subscribes ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory; header.stamp 0 =
  start now, else the start time on the arm's clock; joint names any subset, any order);
* publishes ``joint_states`` (sensor_msgs/JointState: every joint, in ``joint_state_order``) every
  1/``rate`` s of simulated time, and ``/clock`` with it; with ``joint_state_noise`` and
  ``joint_state_noise_velocity`` (standard deviations, ``noise_seed``) their positions and velocities
  carry Gaussian measurement noise (sim_robot.arm_protocol.JointStateNoise; the simulation stays exact);
* serves ``reset_simulation`` (std_srvs/Trigger): the arm at rest at ``initial_positions``, the
  controller holding them, on its step grid -- the exact start state that makes runs reproducible;
  it publishes that state at once and once more right after the reply, so that a client can start
  from the first joint state after the reply (at rest, q̇ = 0 exactly);
* serves ``<controller>/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory, where
  the workspace's control_msgs was built) as joint_trajectory_controller does: goals accepted or
  rejected, feedback (desired, actual, error) at ``action_monitor_rate`` Hz of simulated time, the
  goal aborted on a path or goal tolerance violation with the action's error codes (the arm then
  holds where it is), a goal preempted by a new goal or a topic trajectory.  The judging is
  sim_robot.trajectory_goal; tolerances the goal leaves at 0 take ``path_tolerance``,
  ``goal_tolerance``, ``stopped_velocity_tolerance`` and ``goal_time`` (0: no time limit).  A goal
  stays ACCEPTED while it moves and is executed (its result set) once its outcome is known: rclpy's
  single-threaded executor would otherwise spin on a waiting execute callback.

``real_time_factor`` 1 runs in real time (a demonstration), r > 0 at r times real time, 0 as fast
as it can: then simulated time advances only while a trajectory is pending or running or the arm
still moves after it, and stands still while the arm waits (it then repeats its last joint state
every 0.1 s of wall time, with the same stamp).  The simulation itself is sim_robot.simulator.

    ros2 run sim_robot sim_arm --ros-args -r __ns:=/arm0 -p model:=arm_3dof -p real_time_factor:=0.0
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("sim_arm", __name__)  # first: a stop while this node imports prints one line, no traceback

import time

from rclpy.node import Node
from std_srvs.srv import Trigger

from pi2_msgs_py import cdr, cdr_robot
from pi2_msgs_py import topics as t
from pi2_msgs_py import trajectory_action as ta
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.ros_io import DropCounter, StartupError, message_class, publisher, run_node

from .arm_protocol import ArmProtocol, ArmRefused, Feedback, JointState, goal_end
from .sim_params import SimArmParams
from .simulator import SimulatorError
from .trajectory_goal import GoalRejected, Outcome

FAST_BUDGET = 0.02  # s of wall time one callback may simulate before it lets messages in


class SimArmNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("sim_arm")
        given = (command_line or CommandLine()).given(self.get_name())
        p = SimArmParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (sim_robot/sim_arm)")
        try:
            self.arm = ArmProtocol.from_params(p, now=time.monotonic())
        except ArmRefused as exc:
            raise StartupError(str(exc)) from None
        self.sim, self.rtf = self.arm.sim, p.real_time_factor
        self.drops = DropCounter(self)
        self._states = publisher(self, t.JOINT_STATES)
        self._clock_pub = publisher(self, t.CLOCK)
        self._traj_topic = t.CONTROLLER_TRAJECTORY.under(p.controller)
        msg_type, qos = message_class(t.CONTROLLER_TRAJECTORY.type_name), qos_for(t.CONTROLLER_TRAJECTORY)
        self.create_subscription(msg_type, self._traj_topic, self._on_trajectory, qos, raw=True)
        self.create_service(Trigger, t.RESET_SIMULATION, self._on_reset)
        action = ta.action_type()
        self._action_name = ta.action_name(p.controller)
        if action is not None:
            from rclpy.action import ActionServer, GoalResponse

            self._Action, self._GoalResponse = action, GoalResponse
            self._server = ActionServer(
                self,
                action,
                self._action_name,
                execute_callback=self._execute_goal,
                goal_callback=self._on_goal,
                handle_accepted_callback=self._on_accepted,
                cancel_callback=self._on_cancel,
            )
        self._do([self.arm.state(time.monotonic())])
        self.create_timer(self.arm.timer_period, self._run)
        served = f" and {self.resolve_topic_name(self._action_name)}" if action is not None else f" ({ta.UNAVAILABLE})"
        self.get_logger().info(self.arm.summary(p.model, p.rate, self.resolve_topic_name(self._traj_topic), served))

    def _do(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, JointState):
                self._states.publish(a.data)
                if self._clock_pub.get_subscription_count():  # nobody uses sim time: spare the messages
                    self._clock_pub.publish(cdr_robot.encode_clock(a.stamp_ns))
            elif isinstance(a, Feedback):
                self._feedback(a)

    def _run(self) -> None:
        arm = self.arm
        if self.rtf > 0:  # paced: as many periods as the wall clock allows (a late callback catches up)
            self._do(arm.advance(arm.periods_due(time.monotonic()), time.monotonic()))
        else:
            end = time.monotonic() + FAST_BUDGET
            while arm.busy and time.monotonic() < end:
                self._do(arm.advance(1, time.monotonic()))
            self._do(arm.idle(time.monotonic()))
        self._execute_finished()

    def _on_trajectory(self, data: bytes) -> None:
        try:
            self.arm.on_trajectory(cdr.decode_joint_trajectory(data))
        except (cdr.CdrError, SimulatorError, ValueError) as exc:
            return self.drops.drop(self._traj_topic, "rejected", str(exc))
        if self.rtf == 0:
            self._run()

    def _on_reset(self, request, response):
        state, response.message = self.arm.reset(time.monotonic())
        self._do([state])
        response.success = True
        return response

    # -- the action (joint_trajectory_controller's goal handling: arm_protocol, trajectory_goal) -----
    def _on_goal(self, goal):
        try:
            self.arm.check_goal(ta.read_goal(goal))
        except (cdr.CdrError, GoalRejected) as exc:
            code = getattr(exc, "code", "INVALID_GOAL")
            self.get_logger().error(f"goal on {self._action_name} rejected ({code}): {exc}")
            return self._GoalResponse.REJECT
        return self._GoalResponse.ACCEPT

    def _on_accepted(self, handle) -> None:
        if not self.arm.accept(handle, ta.read_goal(handle.request)):
            return self._execute_finished()
        if self.rtf == 0:
            self._run()

    def _on_cancel(self, handle):
        from rclpy.action import CancelResponse

        self.arm.cancel(handle)
        return CancelResponse.ACCEPT

    def _feedback(self, a: Feedback) -> None:
        from trajectory_msgs.msg import JointTrajectoryPoint

        fb = self._Action.Feedback()
        fb.header.stamp.sec, fb.header.stamp.nanosec = a.stamp_ns // 10**9, a.stamp_ns % 10**9
        fb.joint_names = a.joint_names
        points = [JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist()) for q, v in a.points]
        fb.desired, fb.actual, fb.error = points
        a.handle.publish_feedback(fb)

    def _execute_finished(self) -> None:
        for handle, outcome in self.arm.take_finished():
            handle.execute(lambda h, o=outcome: self._execute_goal(h, o))

    def _execute_goal(self, handle, outcome: Outcome | None = None):
        end, outcome = goal_end(outcome, handle.is_cancel_requested)
        result = self._Action.Result()
        result.error_code, result.error_string = ta.ERROR_CODES[outcome.code], outcome.text
        {"canceled": handle.canceled, "succeeded": handle.succeed, "aborted": handle.abort}[end]()
        if end == "aborted":
            self.get_logger().warning(
                f"goal on {self._action_name} aborted: {ta.result_text(result.error_code, outcome.text)}"
            )
        return result


def main(args=None) -> int:
    return run_node(SimArmNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
