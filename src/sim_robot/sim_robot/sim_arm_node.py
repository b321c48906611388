"""sim_arm: a MuJoCo arm with the interfaces of a ros2_control robot (joint_trajectory_controller
plus joint_state_broadcaster), for learning on a robot without one.

* subscribes ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory; header.stamp 0 =
  start now, else the start time on the arm's clock; joint names any subset, any order);
* publishes ``joint_states`` (sensor_msgs/JointState: every joint, in ``joint_state_order``) every
  1/``rate`` s of simulated time, and ``/clock`` with it;
* serves ``reset_simulation`` (std_srvs/Trigger): the arm at rest at ``initial_positions``, the
  controller holding them, on its step grid -- the exact start state that makes runs reproducible;
  the reply's message ends with ``stamp_ns=<the reset state's stamp>``.

``real_time_factor`` 1 runs in real time (a demonstration), r > 0 at r times real time, 0 as fast
as it can: then simulated time advances only while a trajectory is pending or running or the arm
still moves after it, and stands still while the arm waits (it then repeats its last joint state
every 0.1 s of wall time, with the same stamp).  The simulation itself is sim_robot.simulator.

    ros2 run sim_robot sim_arm --ros-args -r __ns:=/arm0 -p model:=arm_3dof -p real_time_factor:=0.0
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger

from pi2_msgs_py import cdr
from pi2_msgs_py import topics as t
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.ros_io import DropCounter, StartupError, declare_table, message_class, publisher, run_node

from .sim_params import SIM_ARM_PARAMS, simulator_options
from .simulator import ArmSimulator, SimulatorError, TrajectoryCommand

IDLE_REPEAT = 0.1  # s of wall time between repeated joint states of an idle as-fast-as-possible arm
FAST_BUDGET = 0.02  # s of wall time one callback may simulate before it lets messages in


class SimArmNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_arm")
        p = declare_table(self, SIM_ARM_PARAMS)
        model, self.controller, rate, self.rtf, order = (
            p[k] for k in ("model", "controller", "rate", "real_time_factor", "joint_state_order")
        )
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
        self._encoder = cdr.JointStateEncoder(names)
        self._cols = np.array([names.index(n) for n in self.sim.joint_names])
        self.drops = DropCounter(self)
        self._states = publisher(self, t.JOINT_STATES)
        self._clock_pub = publisher(self, t.CLOCK)
        self._traj_topic = f"{self.controller}/joint_trajectory"
        self.create_subscription(
            message_class(t.CONTROLLER_TRAJECTORY.type_name),
            self._traj_topic,
            self._on_trajectory,
            qos_for(t.CONTROLLER_TRAJECTORY),
            raw=True,
        )
        self.create_service(Trigger, "reset_simulation", self._on_reset)
        self._wall0 = time.monotonic()
        self._step0 = 0
        self._last_publish = 0.0
        self.trajectories = 0
        self._repeat = False
        self._publish()
        period = 0.002 if self.rtf == 0 else min(0.01, self.every * self.sim.h / self.rtf)
        self.create_timer(period, self._run)
        mode = "as fast as it can" if self.rtf == 0 else f"at {self.rtf:g}x real time"
        self.get_logger().info(
            f"sim_arm {model}: joints {', '.join(self.sim.joint_names)} ({self.sim.command_interface} interface "
            f"on {', '.join(self.sim.driven_names)}), {rate:g} Hz, {mode}; "
            f"trajectories on {self.resolve_topic_name(self._traj_topic)}"
        )

    def _publish(self) -> None:
        n = len(self.state_names)
        q, v, e = np.zeros(n), np.zeros(n), np.zeros(n)
        q[self._cols], v[self._cols], e[self._cols] = self.sim.positions, self.sim.velocities, self.sim.efforts
        stamp = self.sim.time_ns
        self._states.publish(self._encoder.encode(stamp, q, v, e))
        if self._clock_pub.get_subscription_count():  # nobody uses sim time: spare the messages
            self._clock_pub.publish(cdr.encode_clock(stamp))
        self._last_publish = time.monotonic()

    def _advance_publishing(self, n_periods: int) -> None:
        for _ in range(n_periods):
            self.sim.advance(self.every)
            self._publish()

    def _run(self) -> None:
        if self.rtf > 0:  # paced: as many periods as the wall clock allows (a late callback catches up)
            target = self._step0 + int((time.monotonic() - self._wall0) * self.rtf / self.sim.h)
            self._advance_publishing(max(0, (target - self.sim.step) // self.every))
            return
        end = time.monotonic() + FAST_BUDGET
        while self.sim.busy and time.monotonic() < end:
            self._advance_publishing(1)
        if not self.sim.busy and (self._repeat or time.monotonic() - self._last_publish > IDLE_REPEAT):
            self._repeat = False
            self._publish()  # alive, time standing still

    def _on_trajectory(self, data: bytes) -> None:
        try:
            d = cdr.decode_joint_trajectory(data)
            cmd = TrajectoryCommand(
                tuple(d.joint_names),
                d.times,
                d.positions,
                d.velocities if d.velocities.size else None,
                d.accelerations if d.accelerations.size else None,
            )
            start = None if d.stamp_ns == 0 else int(round(d.stamp_ns / self.sim.h_ns))
            self.sim.command(cmd, start)
        except (cdr.CdrError, SimulatorError, ValueError) as exc:
            return self.drops.drop(self._traj_topic, "rejected", str(exc))
        self.trajectories += 1
        if self.rtf == 0:
            self._run()

    def _on_reset(self, request, response):
        self.sim.reset()  # the step count stays on the publishing grid (whole periods only)
        self._publish()
        self._repeat = True  # and once more right after the reply: a client may wait for a state after it
        response.success = True
        # the stamp of the reset state, so that a client can start its trajectory on it at once
        response.message = f"at rest at {self.sim.positions.tolist()}; stamp_ns={self.sim.time_ns}"
        return response


def main(args=None) -> int:
    return run_node(SimArmNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
