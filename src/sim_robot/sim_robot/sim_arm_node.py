"""sim_arm: a MuJoCo arm with the interfaces of a ros2_control robot (joint_trajectory_controller
plus joint_state_broadcaster), for learning on a robot without one.

* subscribes ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory; header.stamp 0 =
  start now, else the start time on the arm's clock; joint names any subset, any order);
* publishes ``joint_states`` (sensor_msgs/JointState: every joint, in ``joint_state_order``) every
  1/``rate`` s of simulated time, and ``/clock`` with it;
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

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger

from pi2_msgs_py import cdr, cdr_robot
from pi2_msgs_py import topics as t
from pi2_msgs_py import trajectory_action as ta
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.ros_io import DropCounter, StartupError, message_class, publisher, run_node

from .sim_params import SimArmParams, simulator_options
from .simulator import ArmSimulator, SimulatorError, TrajectoryCommand
from .trajectory_goal import PREEMPTED, GoalRejected, GoalTracker, Outcome, check_goal, goal_tolerances

IDLE_REPEAT = 0.1  # s of wall time between repeated joint states of an idle as-fast-as-possible arm
FAST_BUDGET = 0.02  # s of wall time one callback may simulate before it lets messages in


class SimArmNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("sim_arm")
        given = (command_line or CommandLine()).given(self.get_name())
        p = SimArmParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (sim_robot/sim_arm)")
        model, self.controller, rate, self.rtf = p.model, p.controller, p.rate, p.real_time_factor
        order = p.joint_state_order
        try:
            self.sim = ArmSimulator(**simulator_options(p))
        except SimulatorError as exc:
            raise StartupError(f"parameter 'model'/'joints'/'initial_positions': {exc}") from None
        every = 1.0 / (rate * self.sim.h)
        if abs(every - round(every)) > 1e-9:
            raise StartupError(f"parameter 'rate' must divide the model's {1 / self.sim.h:g} steps/s; got {rate}")
        self.every = int(round(every))
        names = list(order) if order else list(self.sim.joint_names)
        missing = [n for n in self.sim.joint_names if n not in names]
        if missing or len(set(names)) != len(names):
            raise StartupError(
                f"parameter 'joint_state_order' must name every joint of the model "
                f"({', '.join(self.sim.joint_names)}) once, plus any extra names; got {names}"
            )
        self.state_names = names
        self._encoder = cdr_robot.JointStateEncoder(names)
        self._cols = np.array([names.index(n) for n in self.sim.joint_names])
        self.drops = DropCounter(self)
        self._states = publisher(self, t.JOINT_STATES)
        self._clock_pub = publisher(self, t.CLOCK)
        self._traj_topic = t.CONTROLLER_TRAJECTORY.under(self.controller)
        self.create_subscription(
            message_class(t.CONTROLLER_TRAJECTORY.type_name),
            self._traj_topic,
            self._on_trajectory,
            qos_for(t.CONTROLLER_TRAJECTORY),
            raw=True,
        )
        self.create_service(Trigger, t.RESET_SIMULATION, self._on_reset)
        self._tolerance_defaults = {
            "default_path": p.path_tolerance,
            "default_goal": p.goal_tolerance,
            "stopped_velocity": p.stopped_velocity_tolerance,
            "default_goal_time": p.goal_time,
        }
        self._feedback_every = max(1, int(round(1.0 / (p.action_monitor_rate * self.sim.h))))
        self._goal = None  # (handle, tracker, reference columns, state columns, next feedback step)
        self._finished: list[tuple] = []  # (handle, outcome): executed (result set) by the next _run
        self.goals = 0
        action = ta.action_type()
        self._action_name = ta.action_name(self.controller)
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
        self._wall0 = time.monotonic()
        self._step0 = 0
        self._last_publish = 0.0
        self.trajectories = 0
        self._repeat = False
        self._publish()
        period = 0.002 if self.rtf == 0 else min(0.01, self.every * self.sim.h / self.rtf)
        self.create_timer(period, self._run)
        mode = "as fast as it can" if self.rtf == 0 else f"at {self.rtf:g}x real time"
        served = f" and {self.resolve_topic_name(self._action_name)}" if action is not None else f" ({ta.UNAVAILABLE})"
        self.get_logger().info(
            f"sim_arm {model}: joints {', '.join(self.sim.joint_names)} ({self.sim.command_interface} interface "
            f"on {', '.join(self.sim.driven_names)}), {rate:g} Hz, {mode}; "
            f"trajectories on {self.resolve_topic_name(self._traj_topic)}{served}"
        )

    def _publish(self) -> None:
        n = len(self.state_names)
        q, v, e = np.zeros(n), np.zeros(n), np.zeros(n)
        q[self._cols], v[self._cols], e[self._cols] = self.sim.positions, self.sim.velocities, self.sim.efforts
        stamp = self.sim.time_ns
        self._states.publish(self._encoder.encode(stamp, q, v, e))
        if self._clock_pub.get_subscription_count():  # nobody uses sim time: spare the messages
            self._clock_pub.publish(cdr_robot.encode_clock(stamp))
        self._last_publish = time.monotonic()

    def _advance_publishing(self, n_periods: int) -> None:
        for _ in range(n_periods):
            self.sim.advance(self.every)
            self._publish()
            if self._goal is not None:
                self._follow_goal()

    @property
    def _busy(self) -> bool:
        return self.sim.busy or self._goal is not None

    def _run(self) -> None:
        if self.rtf > 0:  # paced: as many periods as the wall clock allows (a late callback catches up)
            target = self._step0 + int((time.monotonic() - self._wall0) * self.rtf / self.sim.h)
            self._advance_publishing(max(0, (target - self.sim.step) // self.every))
            self._execute_finished()
            return
        end = time.monotonic() + FAST_BUDGET
        while self._busy and time.monotonic() < end:
            self._advance_publishing(1)
        if not self._busy and (self._repeat or time.monotonic() - self._last_publish > IDLE_REPEAT):
            self._repeat = False
            self._publish()  # alive, time standing still
        self._execute_finished()

    def _on_trajectory(self, data: bytes) -> None:
        try:
            self._command(cdr.decode_joint_trajectory(data))
        except (cdr.CdrError, SimulatorError, ValueError) as exc:
            return self.drops.drop(self._traj_topic, "rejected", str(exc))
        self._end_goal("INVALID_GOAL", "Current goal cancelled: a trajectory came on the topic.")
        self.trajectories += 1
        if self.rtf == 0:
            self._run()

    def _command(self, d: cdr.JointTrajectoryData) -> tuple[int, int]:
        cmd = TrajectoryCommand(
            tuple(d.joint_names),
            d.times,
            d.positions,
            d.velocities if d.velocities.size else None,
            d.accelerations if d.accelerations.size else None,
        )
        start = None if d.stamp_ns == 0 else int(round(d.stamp_ns / self.sim.h_ns))
        return self.sim.command(cmd, start)

    def _on_reset(self, request, response):
        self._end_goal("INVALID_GOAL", "Current goal cancelled: the simulation was reset.")
        self.sim.reset()  # the step count stays on the publishing grid (whole periods only)
        self._publish()
        self._repeat = True  # and once more right after the reply: a client may wait for a state after it
        response.success = True
        response.message = f"at rest at {self.sim.positions.tolist()} on the arm's clock at {self.sim.time_ns} ns"
        return response

    # -- the action (joint_trajectory_controller's goal handling: trajectory_goal) -------------------
    def _on_goal(self, goal):
        try:
            g = ta.read_goal(goal)
            tr = g.trajectory
            check_goal(
                self.sim.controlled_names,
                tr.joint_names,
                tr.times,
                tr.stamp_ns,
                self.sim.time_ns,
                g.path_tolerance + g.goal_tolerance,
            )
        except (cdr.CdrError, GoalRejected) as exc:
            code = getattr(exc, "code", "INVALID_GOAL")
            self.get_logger().error(f"goal on {self._action_name} rejected ({code}): {exc}")
            return self._GoalResponse.REJECT
        return self._GoalResponse.ACCEPT

    def _on_accepted(self, handle) -> None:
        g = ta.read_goal(handle.request)
        names = list(g.trajectory.joint_names)
        self._end_goal("INVALID_GOAL", PREEMPTED)
        try:
            start, end = self._command(g.trajectory)
        except (SimulatorError, ValueError) as exc:
            self._finished.append((handle, Outcome("INVALID_GOAL", str(exc))))
            return self._execute_finished()
        tol = goal_tolerances(
            names, g.path_tolerance, g.goal_tolerance, g.goal_time_tolerance, **self._tolerance_defaults
        )
        ref_cols = np.array([self.sim.controlled_names.index(n) for n in names])  # the reference's columns
        state_cols = np.array([self.sim.joint_names.index(n) for n in names])  # the joint states' columns
        final = self.sim.reference(end)[0][ref_cols]
        tracker = GoalTracker(names, tol, start, end, self.sim.h, final)
        self._goal = (handle, tracker, ref_cols, state_cols, self.sim.step)
        self.goals += 1
        if self.rtf == 0:
            self._run()

    def _on_cancel(self, handle):
        from rclpy.action import CancelResponse

        if self._goal is not None and self._goal[0] is handle:
            self.sim.hold()
            self._end_goal("SUCCESSFUL", "Goal cancelled by the client.")
        return CancelResponse.ACCEPT

    def _follow_goal(self) -> None:
        handle, tracker, rc, sc, next_feedback = self._goal
        step = self.sim.step
        q_r, v_r = self.sim.reference(step)
        q, v = self.sim.positions, self.sim.velocities
        desired, actual = (q_r[rc], v_r[rc]), (q[sc], v[sc])
        outcome = tracker.check(step, desired, actual)
        if step >= next_feedback or outcome is not None:
            self._goal = (handle, tracker, rc, sc, step + self._feedback_every)
            self._feedback(handle, tracker.joint_names, desired, actual)
        if outcome is not None:
            if not outcome.succeeded:
                self.sim.hold()
            self._end_goal(outcome.code, outcome.text)

    def _feedback(self, handle, names, desired, actual) -> None:
        """Feedback of the goal's joints: ``desired`` and ``actual`` are (q, q̇) over ``names``."""
        from trajectory_msgs.msg import JointTrajectoryPoint

        fb = self._Action.Feedback()
        stamp = self.sim.time_ns
        fb.header.stamp.sec, fb.header.stamp.nanosec = stamp // 10**9, stamp % 10**9
        fb.joint_names = names
        points = []
        for q, v in (desired, actual, (desired[0] - actual[0], desired[1] - actual[1])):
            points.append(JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist()))
        fb.desired, fb.actual, fb.error = points
        handle.publish_feedback(fb)

    def _end_goal(self, code: str, text: str) -> None:
        """End the active goal (if any) with ``code``; its result is set by the next _run."""
        if self._goal is None:
            return
        handle, tracker = self._goal[:2]
        self._goal = None
        self._finished.append((handle, tracker.end(code, text)))

    def _execute_finished(self) -> None:
        while self._finished:
            handle, outcome = self._finished.pop(0)
            handle.execute(lambda h, o=outcome: self._execute_goal(h, o))

    def _execute_goal(self, handle, outcome: Outcome | None = None):
        result = self._Action.Result()
        if outcome is None:  # not ours: every goal is executed with its outcome
            outcome = Outcome("INVALID_GOAL", "goal executed before its outcome was known")
        result.error_code, result.error_string = ta.ERROR_CODES[outcome.code], outcome.text
        if handle.is_cancel_requested:
            handle.canceled()
        elif outcome.succeeded:
            handle.succeed()
        else:
            handle.abort()
            self.get_logger().warning(
                f"goal on {self._action_name} aborted: {ta.result_text(result.error_code, outcome.text)}"
            )
        return result


def main(args=None) -> int:
    return run_node(SimArmNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
