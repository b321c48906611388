"""robot_executor: an executor that executes each rollout on a robot and costs what it measured.

It pulls work from the coordinator exactly as ``executor`` does (it is one, see executor_node.py),
but a rollout is not costed from the DMP's integration: its planned trajectory (positions,
velocities, accelerations at the task's N step times) goes to the robot's
``<controller>/joint_trajectory``, the robot's ``joint_states`` during the movement are resampled
onto the step times (dmp_executor.measured_motion) and the task's own cost of that *measured*
motion is published on ``rollout_costs``.  One rollout at a time (dmp_executor.robot_execution):
before each, the robot is brought to the task's start (``reset_service``, a simulator's exact
reset, where it exists; else a smooth reset trajectory) and must be there at rest.

Published: ``rollout_costs``, ``rollout_trajectories`` (planned), ``noiseless_trajectory``, and
``executed_trajectories`` (measured; frame_id is the rollout id), so a recording shows planned
against executed for every rollout.

Safety: a rollout whose planned motion leaves the task's joint limits (task.position_min/max,
velocity_max, acceleration_max, within the robot model's: task.robot_model, or the URDF read from
``robot_description_topic`` before any work is taken) is never sent; its cost is the planned cost plus task.penalty at
every step, counted (``limit_violations``) and logged.

Faults give a log line and no cost: the rollout is re-executed (up to ``max_attempts``), and a
robot that stops answering gives up its share, so the coordinator hands it to another executor.
With no joint state within ``startup_timeout`` the executor says which topics it waited on and
exits with code 1.

    ros2 run dmp_executor robot_executor --ros-args --params-file config/discrete_2d.yaml \\
        -p controller:=arm0/joint_trajectory_controller -p joint_states_topic:=arm0/joint_states \\
        -p reset_service:=arm0/reset_simulation
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from pi2_msgs_py import cdr
from pi2_msgs_py import contract as c
from pi2_msgs_py import topics as t
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.ros_io import declare_table, message_class, publisher, run_node

from .cost_terms import PAPER_WEIGHTS
from .executor_node import ExecutorNode
from .executor_params import EXECUTOR_PARAMS, ROBOT_EXECUTOR_PARAMS
from .measured_motion import JointSelection, MeasurementError
from .robot_execution import CallReset, Fault, JointSample, Measured, RobotSession, RobotSettings, Send
from .task import Task, TaskError
from .transformation_system import Rollouts


class RobotExecutorNode(ExecutorNode):
    PARAMS = {n: spec for n, spec in EXECUTOR_PARAMS.items() if n in ROBOT_EXECUTOR_PARAMS}

    def __init__(self) -> None:
        super().__init__("robot_executor")
        p = declare_table(self, {n: spec for n, spec in ROBOT_EXECUTOR_PARAMS.items() if n not in EXECUTOR_PARAMS})
        self.controller, self.states_topic = p["controller"], p["joint_states_topic"]
        reliability, self.reset_name = p["joint_states_reliability"], p["reset_service"]
        settings = {
            k: p[k]
            for k in (
                "position_tolerance",
                "velocity_tolerance",
                "joint_state_timeout",
                "reset_timeout",
                "start_delay",
                "reset_velocity",
            )
        }
        self.startup_timeout, self.max_attempts = p["startup_timeout"], p["max_attempts"]
        self.states_name = self.resolve_topic_name(self.states_topic)
        self.traj_name = self.resolve_topic_name(f"{self.controller}/joint_trajectory")
        self._settings = RobotSettings(
            joint_states_topic=self.states_name, exact_reset=bool(self.reset_name), **settings
        )
        self._new_session()
        self.description_name = p["robot_description_topic"] and self.resolve_topic_name(p["robot_description_topic"])
        self._described = not self.description_name  # no work before the robot's description, if it is read
        if self.description_name:
            self.create_subscription(
                message_class(t.ROBOT_DESCRIPTION.type_name),
                self.description_name,
                self._on_description,
                qos_for(t.ROBOT_DESCRIPTION),
                raw=True,
            )
        self.joints = JointSelection(self.task.joint_names)
        self._read_state = c.JointStateReader()
        self._executed = publisher(self, t.EXECUTED_TRAJECTORIES)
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
        self._pending: list[tuple[c.IterationSamples, int]] = []  # this share's rollouts still to execute
        self._active: tuple[c.IterationSamples, int, Rollouts, int] | None = None  # msg, k, planned, attempt
        self.limit_violations = 0
        self._in_execute = False
        self.faults = 0
        self.executed = 0
        self._born = time.monotonic()
        self._robot_seen = False
        self.finished = False
        self.exit_code = 0
        self.create_timer(0.05, self._robot_tick)
        self.get_logger().info(
            f"robot executor {self.executor_id}: joint states on {self.states_name}, trajectories "
            f"to {self.traj_name}, reset "
            f"{'by ' + self.resolve_topic_name(self.reset_name) if self.reset_name else 'trajectory'}"
        )

    def _new_session(self) -> None:
        limits = self.task.limits
        self.session = RobotSession(
            self.task.dmp.start,
            self.task.dmp.times,
            self._settings,
            velocity_max=None if limits is None else limits.velocity_max,
            acceleration_max=None if limits is None else limits.acceleration_max,
        )

    def _on_description(self, data: bytes) -> None:
        """The robot's URDF (robot_description_topic): the task rebuilt with its limits, once."""
        if self._described:
            return
        try:
            text = c.decode_robot_description(data)
        except c.MessageError as exc:
            return self.drops.drop(self.description_name, "malformed", str(exc))
        try:
            self.task = Task.from_params(self.task.to_params(), robot_text=text)
        except TaskError as exc:
            self.get_logger().error(f"robot description on {self.description_name}: {exc}")
            self.exit_code, self.finished = 2, True
            return
        self._new_session()
        self._described = True
        lim = self.task.limits
        self.get_logger().info(
            f"robot description on {self.description_name}: joints {', '.join(self.task.joint_names)}, "
            f"positions within {lim.position_min.tolist() if lim.position_min is not None else 'no lower'} .. "
            f"{lim.position_max.tolist() if lim.position_max is not None else 'no upper'}"
        )
        self._tick()

    # -- pulling work (ExecutorNode) -------------------------------------------------------------
    def _connected(self) -> bool:
        return self._described and self._robot_seen and super()._connected()

    def _busy(self) -> bool:
        return bool(self._pending) or self._active is not None

    def _execute(self, msg: c.IterationSamples, indices: list[int]) -> None:
        self._pending += [(msg, k) for k in indices]
        self._in_execute = True  # _tick says ready itself if the share is done at once (all beyond limits)
        try:
            self._next()
        finally:
            self._in_execute = False

    # -- one rollout at a time --------------------------------------------------------------------
    def _next(self) -> None:
        while self._active is None and self._pending:
            msg, k = self._pending.pop(0)
            cur = self._current
            if cur is None or (cur.run, cur.iteration) != (msg.run, msg.iteration):
                continue  # the iteration closed without us
            theta = msg.samples[k : k + 1]
            with np.errstate(over="ignore", invalid="ignore"):
                out = self._costing(lambda theta=theta: self.task.evaluate(theta), msg, [k])
            if out is None:
                continue
            planned, planned_cost = out
            if not np.all(np.isfinite(planned_cost)):
                self.drops.drop(t.ROLLOUTS.name, "non-finite costs", f"{msg.run}/{msg.iteration}/{k}")
                continue
            limits = self.task.limits
            if (
                limits is not None
                and limits.bounded
                and limits.violations(planned.positions, planned.velocities, planned.accelerations)[0]
            ):
                self.limit_violations += 1
                self.get_logger().warning(
                    f"rollout {msg.run}/{msg.iteration}/{k} leaves the task's joint limits: "
                    f"not sent, penalty cost ({self.limit_violations} so far)"
                )
                cost = planned_cost + self.task.params.get("penalty", PAPER_WEIGHTS.penalty)
                self._publish_results(msg, [k], planned, cost)
                continue
            self._active = (msg, k, planned, 1)
            self._act(
                self.session.start(
                    planned.positions[0], planned.velocities[0], planned.accelerations[0], time.monotonic()
                )
            )
        if self._active is None and not self._pending and not self._in_execute:
            self._share_done()

    def _act(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, CallReset):
                if not self._reset.service_is_ready():
                    self.session.phase = "idle"
                    self._fault(f"reset service {self.resolve_topic_name(self.reset_name)} is not there")
                    continue
                self._reset.call_async(Trigger.Request()).add_done_callback(self._on_reset_reply)
            elif isinstance(a, Send):
                self._command.publish(
                    cdr.encode_joint_trajectory(
                        stamp_ns=a.stamp_ns,
                        frame_id="",
                        joint_names=self.task.joint_names,
                        times=a.times,
                        positions=a.positions,
                        velocities=a.velocities,
                        accelerations=a.accelerations,
                    )
                )
            elif isinstance(a, Measured):
                self._measured(a.rollouts)
            elif isinstance(a, Fault):
                self._fault(a.reason)

    def _on_reset_reply(self, future) -> None:
        try:
            res = future.result()
            ok, text = bool(res.success), str(res.message)
        except Exception as exc:  # the service went away
            ok, text = False, str(exc)
        self._act(self.session.on_reset_reply(ok, text, time.monotonic()))

    def _measured(self, measured: Rollouts) -> None:
        msg, k, planned, _ = self._active
        self._active = None
        theta = msg.samples[k : k + 1]
        with np.errstate(over="ignore", invalid="ignore"):
            cost = self._costing(lambda: self.task.cost(measured, theta), msg, [k])
        cur = self._current
        if (
            cost is not None
            and cur is not None
            and (cur.run, cur.iteration) == (msg.run, msg.iteration)
            and np.all(np.isfinite(cost))
        ):
            self.executed += 1
            self._executed.publish(
                c.encode_trajectory(
                    run=msg.run,
                    iteration=msg.iteration,
                    rollout=k,
                    stamp_ns=time.time_ns(),
                    joint_names=self.task.joint_names,
                    times=self.task.dmp.times,
                    positions=measured.positions[0],
                    velocities=measured.velocities[0],
                    accelerations=measured.accelerations[0],
                )
            )
            self._publish_results(msg, [k], planned, cost)
        self._next()

    def _fault(self, reason: str) -> None:
        self.faults += 1
        if self._active is None:
            self.get_logger().error(reason)
            return
        msg, k, planned, attempt = self._active
        self._active = None
        robot_there = (
            self.session.latest is not None
            and time.monotonic() - (self.session._latest_wall or 0) < self.session.settings.joint_state_timeout
        )
        if attempt < self.max_attempts and robot_there:
            self.get_logger().warning(
                f"rollout {msg.run}/{msg.iteration}/{k}: {reason}; no cost, executing it again "
                f"(attempt {attempt + 1} of {self.max_attempts})"
            )
            self._active = (msg, k, planned, attempt + 1)
            self._act(
                self.session.start(
                    planned.positions[0], planned.velocities[0], planned.accelerations[0], time.monotonic()
                )
            )
            return
        given_up = [k] + [kk for _, kk in self._pending]
        self._pending = []
        self._robot_seen = robot_there
        self.get_logger().error(
            f"rollout {msg.run}/{msg.iteration}/{k}: {reason}; no cost; giving up rollouts "
            f"{given_up} (the coordinator hands them to another executor)"
        )
        self._next()

    # -- the robot's joint states -----------------------------------------------------------------
    def _on_state(self, data: bytes) -> None:
        try:
            js = self._read_state(data)
            cols = self.joints.columns(js.names)
        except (c.MessageError, MeasurementError) as exc:
            return self.drops.drop(self.states_name, "malformed", str(exc))
        if not self._robot_seen:
            self._robot_seen = True
            self.get_logger().info(f"robot answers on {self.states_name}")
            self._tick()
        sample = JointSample(js.stamp_ns, js.positions[cols], js.velocities[cols] if js.velocities.size else None)
        self._act(self.session.on_joint_state(sample, time.monotonic()))

    def _robot_tick(self) -> None:
        now = time.monotonic()
        if not self._described and now - self._born > self.startup_timeout:
            self.get_logger().error(
                f"no robot description on {self.description_name} within {self.startup_timeout:g} s: is "
                f"robot_state_publisher running?"
            )
            self.exit_code, self.finished = 1, True
            return
        if self.session.latest is None and now - self._born > self.startup_timeout:
            waited = [self.states_name, self.traj_name] + (
                [self.resolve_topic_name(self.reset_name)] if self.reset_name else []
            )
            self.get_logger().error(
                f"no JointState on {self.states_name} within {self.startup_timeout:g} s: is the "
                f"robot running? (waited on {', '.join(waited)})"
            )
            self.exit_code, self.finished = 1, True
            return
        self._act(self.session.tick(now))


def main(args=None) -> int:
    return run_node(RobotExecutorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
