"""robot_executor: an executor that executes each rollout on a robot and costs what it measured.

It pulls work from the coordinator exactly as ``executor`` does (the same protocol,
dmp_executor.executor_protocol, with a robot back end instead of the in-process one),
but a rollout is not costed from the DMP's integration: its planned trajectory (positions,
velocities, accelerations at the task's N step times) goes to the robot's controller, the robot's
``joint_states`` during the movement are resampled onto the step times
(dmp_executor.measured_motion) and the task's own cost of that *measured* motion is published on
``rollout_costs``; for a discrete task the measurement goes on after T until the arm is at rest or
``settle_time`` has passed, and the cost's terminal terms are those of the settled state
(docs/explanation/measured_costs.md).  One rollout at a time: before each, the robot is brought to the task's start
(``reset_service``, a simulator's exact reset, where it exists; else a smooth reset trajectory)
and must be there at rest.  The protocol and the policy (limits, re-execution, giving up) are
dmp_executor.robot_execution's and robot_share's, the start-up dmp_executor.robot_backend's
(``RobotStartup``); this node wires the work-pulling protocol to that back end
(dmp_executor.robot_backend.RobotBackend) and carries out their actions.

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

from rclpy.node import Node

from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.ros_io import run_node

from .executor_io import ExecutorIO, executor_id
from .executor_params import RobotExecutorParams, robot_settings
from .executor_protocol import ExecutorProtocol
from .kinematic_backend import CostGuard
from .robot_backend import RobotBackend, RobotStartup, goal_tolerances
from .robot_io import RobotIO, robot_names
from .task_params import declare_task

__all__ = ["RobotExecutorNode", "main"]


class RobotExecutorNode(Node):
    """The work-pulling protocol (:class:`~.executor_protocol.ExecutorProtocol`) with the robot back end
    (:class:`~.robot_backend.RobotBackend`), wired to the executor's topics and the robot's."""

    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("robot_executor")
        given = (command_line or CommandLine()).given(self.get_name())
        task = declare_task(self, given)
        self.params = p = RobotExecutorParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (dmp_executor/robot_executor)")
        self.executor_id = executor_id(p, self.get_name())
        self.io = ExecutorIO(self, p, lambda: self.backend.task, other=lambda a: self.robot.act(a))
        self.drops = self.io.drops
        self.get_logger().info(
            f"executor {self.executor_id} ready: task {task.name} ({task.kind}, "
            f"J={task.dmp.n_dofs}, D={task.dmp.n_kernels}, N={task.n_steps})"
        )
        names = robot_names(self, p)
        self.robot = RobotIO(self, p, names, self.executor_id, goal_tolerances(task.joint_names, p))
        startup = RobotStartup(
            names,
            self.robot.command_path,
            action_timeout=p.action_timeout,
            startup_timeout=p.startup_timeout,
            born=time.monotonic(),
            server_ready=self.robot.server_ready,
            subscribers=self.robot.subscribers,
        )
        exact = {"exact_reset": bool(names.reset), "exact_rest": p.reset_service_rest == "exact"}
        settings = robot_settings(p, joint_states_topic=names.states, **exact)
        self.backend = RobotBackend(
            task,
            settings,
            startup,
            wanted=lambda msg: self.protocol.is_current(msg),
            guard=CostGuard(task.cost_name, self.io.cost_error),
            reset_ready=self.robot.reset_ready,
        )
        self.protocol = self.io.serve(ExecutorProtocol.of_params(self.executor_id, self.backend, p, self.io.connected))
        self.robot.serve(self.backend, feed=lambda actions: self.io.do(self.protocol.absorb(actions)))
        self.get_logger().info(f"robot executor {self.executor_id}: {self.robot.describe()}")

    @property
    def finished(self) -> bool:
        return self.robot.finished

    @property
    def exit_code(self) -> int:
        return self.robot.exit_code


def main(args=None) -> int:
    return run_node(RobotExecutorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
