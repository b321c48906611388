"""coordinator: hands out the rollouts of each iteration to the executors that ask for work,
collects their K costs, closes the iteration, and publishes the learned trajectory.

Subscribes ``rollouts`` (which iteration is open and how many rollouts it has),
``executor_ready`` (an executor is free), ``rollout_costs`` and ``noiseless_trajectory``;
publishes ``rollout_requests`` (the rollouts one executor is to compute), ``iteration_costs``
(the K × N matrix, once per iteration), ``learned_trajectory`` and ``learned_cost`` (latched: the
noiseless rollout of the latest iteration).

Work goes to whoever is free: a ready executor gets its ``batch``, or else its share of what is
left by weighted factoring (:mod:`.work_shares`: about half of it, split in proportion to the
executors' measured throughput; all of it when it is alone), so that the shares shrink as the
iteration fills up and a faster executor, asking more often and for more, does more.  Rollouts
still missing after ``retry_timeout`` seconds without progress (a dead executor's, a lost
message) are handed out again to the next free executor.  A run that can no longer finish (no
executor for ``executor_timeout`` s, no new cost for ``stall_timeout`` s) is failed: the
coordinator publishes ``run_status`` "failed" with the reason, once, and the learner ends.
Duplicates, stale iterations and malformed messages are dropped and counted.

The rules live in :mod:`.coordination` (pure, tested without DDS); this node decodes, feeds them
and publishes what they decide.
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("coordinator", __name__)  # first: a stop while this node imports prints one line, no traceback

import time

from rclpy.node import Node

from dmp_executor.task_params import declare_task
from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import decode_costs, decode_rollouts, encode_iteration_costs
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.report_msgs import encode_learned_cost
from pi2_msgs_py.ros_io import DropCounter, LatchedPublisher, flush, publisher, run_node, subscription
from pi2_msgs_py.run_status import encode_status
from pi2_msgs_py.trajectories import decode_trajectory
from pi2_msgs_py.work_msgs import decode_executor_ready, encode_rollout_request

from .coordination import (
    Action,
    CoordinatorProtocol,
    Drop,
    FailRun,
    PublishLearned,
    RequestRollouts,
    RetryNotice,
    SendIterationCosts,
)
from .node_params import CoordinatorParams


class CoordinatorNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("coordinator")
        given = (command_line or CommandLine()).given(self.get_name())
        p = CoordinatorParams.declare(self, given)
        self.retry_timeout, run_id = p.retry_timeout, p.run_id
        self.n_steps = declare_task(self, given).n_steps  # costs of any other length are malformed
        given.refuse_unknown(f"{self.get_name()} (pi2_learner/coordinator)")
        self.drops = DropCounter(self)
        self._closed_pub = publisher(self, t.ITERATION_COSTS)
        self._requests = publisher(self, t.ROLLOUT_REQUESTS)
        self._learned = LatchedPublisher(self, t.LEARNED_TRAJECTORY)
        self._learned_cost = LatchedPublisher(self, t.LEARNED_COST)
        self._ready_sub = subscription(self, t.EXECUTOR_READY, self._on_ready)
        self._status = LatchedPublisher(self, t.RUN_STATUS)  # only to fail the run (FailRun)
        self.protocol = CoordinatorProtocol(
            run_id=run_id,
            n_connected=self._ready_sub.get_publisher_count,
            executor_timeout=p.executor_timeout,
            stall_timeout=p.stall_timeout,
        )
        subscription(self, t.ROLLOUTS, self._on_rollouts)
        subscription(self, t.ROLLOUT_COSTS, self._on_costs)
        subscription(self, t.NOISELESS_TRAJECTORY, self._on_trajectory)
        self.create_timer(min(0.5, self.retry_timeout / 2), self._on_timer)
        self.get_logger().info("coordinator ready")

    @property
    def run_id(self) -> str:
        return self.protocol.run_id

    # -- inputs: decode, hand to the protocol ---------------------------------------------------------
    def _on_rollouts(self, data: bytes) -> None:
        msg = self.drops.decode(t.ROLLOUTS, decode_rollouts, data)
        if msg is not None:
            self._do(self.protocol.on_rollouts(msg, now=time.monotonic()))

    def _on_ready(self, data: bytes) -> None:
        ready = self.drops.decode(t.EXECUTOR_READY, decode_executor_ready, data)
        if ready is not None:
            self._do(self.protocol.on_ready(ready, now=time.monotonic()))

    def _on_costs(self, data: bytes) -> None:
        chunk = self.drops.decode(t.ROLLOUT_COSTS, decode_costs, data, n_steps=self.n_steps)
        if chunk is not None:
            self._do(self.protocol.on_costs(chunk, now=time.monotonic()))

    def _on_trajectory(self, data: bytes) -> None:
        traj = self.drops.decode(t.NOISELESS_TRAJECTORY, decode_trajectory, data)
        if traj is not None:
            self._do(self.protocol.on_trajectory(traj, data, now=time.monotonic()))

    def _on_timer(self) -> None:
        self._do(self.protocol.on_timer(now=time.monotonic(), retry_timeout=self.retry_timeout))

    # -- outputs ---------------------------------------------------------------------------------------
    def _do(self, actions: list[Action]) -> None:
        for a in actions:
            if isinstance(a, Drop):
                self.drops.drop(a.topic, a.reason, a.detail)
            elif isinstance(a, RequestRollouts):
                self._requests.publish(
                    encode_rollout_request(run=a.run, iteration=a.iteration, executor=a.executor, rollouts=a.rollouts)
                )
            elif isinstance(a, SendIterationCosts):
                self._closed_pub.publish(encode_iteration_costs(run=a.run, iteration=a.iteration, costs=a.costs))
            elif isinstance(a, PublishLearned):
                self._learned.publish(a.trajectory)
                self._learned_cost.publish(encode_learned_cost(run=a.run, iteration=a.iteration, cost=a.cost))
            elif isinstance(a, FailRun):
                self.get_logger().error(f"run {a.run} fails: {a.reason}")
                self._status.publish(
                    encode_status(
                        {
                            "run": a.run,
                            "state": "failed",
                            "reason": a.reason,
                            "by": "coordinator",
                            "iteration": a.iteration,
                        }
                    )
                )
            elif isinstance(a, RetryNotice):
                self.get_logger().warning(
                    f"iteration {a.iteration}: {a.missing} rollout(s) missing after {self.retry_timeout:g} s "
                    f"without progress, handing them out again (free executors: {', '.join(a.free) or 'none yet'})",
                    throttle_duration_sec=5.0,
                )

    def on_shutdown(self) -> None:
        """Let a lagging reader (a recorder) take the last learned trajectory before the writer goes."""
        self._do(self.protocol.on_stop(now=time.monotonic()))
        shares = self.protocol.shares
        totals = shares.totals()
        if totals:
            given = sum(totals.values())
            self.get_logger().info(
                "rollouts handed out: "
                + ", ".join(
                    f"{e} {n} ({100 * n / given:.0f}%, {shares.executors[e].throughput or 0:.3g}/s over the run)"
                    for e, n in sorted(totals.items())
                )
            )
        flush(self._learned, self._learned_cost, self._closed_pub, self._requests, self._status)


def main(args=None) -> int:
    return run_node(CoordinatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
