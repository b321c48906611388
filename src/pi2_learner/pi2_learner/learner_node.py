"""learner: the ask/tell learner of one variant, driven over topics.

Publishes ``rollouts`` (latched θ samples of the current iteration), ``progress`` (per update:
noiseless cost, exploration λ = trace(Σ)/P, best rollout cost), ``reused_rollouts`` (with reuse: the
earlier rollouts each update reused) and ``run_status`` (latched JSON);
subscribes ``iteration_costs`` (the K × N costs the coordinator closed) and ``robot_time`` (robot
executors' timed executions, summed into the result's robot time; a run without robots has none).  Iteration u = 0 … U−1
samples K rollouts around θ_u and updates; iteration U evaluates the final mean alone.  It
starts once ``expected_subscribers`` nodes subscribe to ``rollouts`` and a coordinator
publishes ``iteration_costs`` (after ``start_timeout`` s it starts with the coordinator and the
watchers alone: executors pull their work, so one that comes late, or never, only makes the run
slower), then exits 0 after the last update.  It logs its progress after update 0, every
``progress_every`` updates and, on a robot run, at least every ``progress_seconds`` of wall time
(mid-iteration too: the executions the robots reported so far).

    ros2 run pi2_learner learner --ros-args -p variant:=pi2-cma
    ros2 run pi2_learner learner --ros-args --params-file config/rhythmic_2d.yaml -p updates:=200
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("learner", __name__)  # first: a stop while this node imports prints one line, no traceback

import time

from rclpy.node import Node

from dmp_executor.task_params import declare_task
from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import decode_iteration_costs
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.report_msgs import decode_robot_time
from pi2_msgs_py.ros_io import DropCounter, LatchedPublisher, StartupError, flush, publisher, run_node, subscription
from pi2_msgs_py.run_status import decode_status
from pi2_msgs_py.trajectories import decode_trajectory

from .coordination import Drop
from .learner_protocol import LINGER, Action, LearnerProtocol, Linger, Log, Publish, Started, StartRefused, open_run
from .node_params import LearnerParams


class LearnerNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("learner")
        given = (command_line or CommandLine()).given(self.get_name())
        p = LearnerParams.declare(self, given)
        task = declare_task(self, given)
        given.refuse_unknown(f"{self.get_name()} (pi2_learner/learner)")
        try:
            run, result = open_run(p, task, given.assigned, log=self.get_logger().info)
        except StartRefused as exc:
            raise StartupError(str(exc)) from None
        self.drops = DropCounter(self)
        self.protocol = LearnerProtocol.from_params(run, p, result, self.drops.as_dict, time.monotonic())
        self.run, self._result = run, result
        self._rollouts = LatchedPublisher(self, t.ROLLOUTS)
        self._progress = publisher(self, t.PROGRESS)
        self._reused = publisher(self, t.REUSED_ROLLOUTS)
        self._status = LatchedPublisher(self, t.RUN_STATUS)
        self._pubs = {t.ROLLOUTS: self._rollouts, t.PROGRESS: self._progress}
        self._pubs.update({t.REUSED_ROLLOUTS: self._reused, t.RUN_STATUS: self._status})
        # before iteration_costs: an executor sends a rollout's robot time before its cost, and a
        # robot_time ready together with the costs it preceded is taken first
        subscription(self, t.ROBOT_TIME, self._on_robot_time)
        subscription(self, t.ITERATION_COSTS, self._on_costs)
        subscription(self, t.RUN_STATUS, self._on_status)  # a coordinator that fails the run
        subscription(self, t.EXECUTED_TRAJECTORIES, self._on_executed)  # the measured figures of the result
        self._do([self.protocol.status("waiting")])
        self._gate_timer = self.create_timer(0.2, self._try_start)
        self._stall_timer = self._end_timer = None
        lr = run.learner
        self.get_logger().info(
            f"run {run.run_id}: {p.variant} on {task.name}, K={lr.n_rollouts}, U={p.updates}, "
            f"λ_init={lr.lambda_init:g}, seed={p.seed}; waiting for {p.expected_subscribers} subscriber(s) of "
            f"'{t.ROLLOUTS.name}' and a coordinator"
        )

    # run_node's hooks: the node is done (finished), the run failed (exit 1, "error: …")
    finished = property(lambda self: self.protocol.finished)
    failure = property(lambda self: self.protocol.failure)
    exit_code = property(lambda self: self.protocol.exit_code)

    # -- inputs: counts and decoded messages to the protocol ----------------------------------------
    def _try_start(self) -> None:
        watched = min(
            [self.count_subscribers(tp.name) for tp in (t.LEARNED_TRAJECTORY, t.LEARNED_COST)]
            + [
                self._progress.get_subscription_count(),
                self._status.get_subscription_count(),
                self.count_subscribers(t.ITERATION_COSTS.name) - 1,
            ]
        )
        self._do(
            self.protocol.on_gate(
                subscribers=self._rollouts.get_subscription_count(),
                coordinators=self.count_publishers(t.ITERATION_COSTS.name),
                watchers=watched,
                now=time.monotonic(),
            )
        )

    def _warn_if_stalled(self) -> None:
        self._do(self.protocol.on_timer(subscribers=self._rollouts.get_subscription_count(), now=time.monotonic()))

    def _on_costs(self, data: bytes) -> None:
        if self.protocol.failure is not None:
            return
        msg = self.drops.decode(t.ITERATION_COSTS, decode_iteration_costs, data, n_steps=self.run.task.n_steps)
        if msg is not None:
            self._do(self.protocol.on_costs(msg, now=time.monotonic()))

    def _on_robot_time(self, data: bytes) -> None:
        msg = self.drops.decode(t.ROBOT_TIME, decode_robot_time, data)
        if msg is not None:
            self._do(self.protocol.on_robot_time(msg, now=time.monotonic()))

    def _on_executed(self, data: bytes) -> None:
        tr = self.drops.decode(t.EXECUTED_TRAJECTORIES, decode_trajectory, data)
        if tr is not None:
            self._do(self.protocol.on_executed(tr))

    def _on_status(self, data: bytes) -> None:
        try:
            status = decode_status(data)
        except MessageError:
            return
        self._do(self.protocol.on_status(status))

    # -- outputs ------------------------------------------------------------------------------------
    def _do(self, actions: list[Action]) -> None:
        for a in actions:
            if isinstance(a, Publish):
                self._pubs[a.topic].publish(a.data)
            elif isinstance(a, Drop):
                self.drops.drop(a.topic, a.reason, a.detail)
            elif isinstance(a, Log) and a.level == "warning":  # rclpy: one severity per call site
                self.get_logger().warning(a.text)
            elif isinstance(a, Log):
                self.get_logger().info(a.text)
            elif isinstance(a, Started):
                self._gate_timer.cancel()
                self._stall_timer = self.create_timer(1.0, self._warn_if_stalled)
            elif isinstance(a, Linger):
                for timer in (self._stall_timer, self._gate_timer):
                    if timer is not None:
                        timer.cancel()
                self._end_timer = self.create_timer(LINGER, self._end)

    def _end(self) -> None:
        self._end_timer.cancel()
        flush(self._rollouts, self._status, self._progress, self._reused)
        self.protocol.end()

    def on_shutdown(self) -> None:
        """A run that ends without its result leaves no empty result file behind."""
        if self._result is not None:
            self._result.remove_if_unwritten()


def main(args=None) -> int:
    return run_node(LearnerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
