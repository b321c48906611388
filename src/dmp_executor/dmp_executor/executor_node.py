"""executor: integrates the DMP of every rollout it is given and publishes its per-step costs
and trajectory.

Executors pull their work: on every new iteration (``rollouts``, the latched θ samples) an
executor says on ``executor_ready`` that it is free, the coordinator answers on
``rollout_requests`` with the rollouts this executor is to compute, and when they are done it
says it is free again.  A faster executor asks more often and so does more; none is waited for.
It publishes ``rollout_costs`` (per-step costs of the rollouts it computed),
``rollout_trajectories`` (a JointTrajectory per rollout, unless ``publish_trajectories:=none``)
and ``noiseless_trajectory`` (rollout 0's, for the coordinator's learned trajectory).  An idle
executor repeats its ready message every second, so that a lost message or a restarted
coordinator costs a second, not the run.

The protocol lives in :mod:`.executor_protocol` (pure, tested without DDS), the computing in
:mod:`.kinematic_backend`; this node wires them to the topics (:mod:`.executor_io`).

    ros2 run dmp_executor executor --ros-args --params-file config/discrete_3d.yaml
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("executor", __name__)  # first: a stop while this node imports prints one line, no traceback

from rclpy.node import Node

from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.ros_io import run_node

from .executor_io import ExecutorIO, executor_id
from .executor_params import ExecutorParams
from .executor_protocol import READY_REPEAT, ExecutorProtocol
from .kinematic_backend import CostGuard, KinematicBackend
from .task_params import declare_task

__all__ = ["ExecutorNode", "READY_REPEAT", "main"]


class ExecutorNode(Node):
    """The work-pulling protocol with the in-process back end."""

    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("executor")
        given = (command_line or CommandLine()).given(self.get_name())
        self.task = declare_task(self, given)
        self.params = p = ExecutorParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (dmp_executor/executor)")
        self.executor_id = executor_id(p, self.get_name())
        self.io = ExecutorIO(self, p, lambda: self.task)
        self.drops = self.io.drops
        self.guard = CostGuard(self.task.cost_name, self.io.cost_error)
        self.backend = KinematicBackend(self.task, self.guard, p.latency)
        self.protocol = self.io.serve(ExecutorProtocol.of_params(self.executor_id, self.backend, p, self.io.connected))
        self.get_logger().info(
            f"executor {self.executor_id} ready: task {self.task.name} ({self.task.kind}, "
            f"J={self.task.dmp.n_dofs}, D={self.task.dmp.n_kernels}, N={self.task.n_steps})"
        )


def main(args=None) -> int:
    return run_node(ExecutorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
