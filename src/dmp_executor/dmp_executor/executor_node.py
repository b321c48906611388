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

    ros2 run dmp_executor executor --ros-args --params-file config/discrete_3d.yaml
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("executor", __name__)  # first: a stop while this node imports prints one line, no traceback

import secrets
import time

import numpy as np
from rclpy.node import Node

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError, format_id
from pi2_msgs_py.iteration_msgs import IterationSamples, decode_rollouts, encode_costs
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.ros_io import DropCounter, StartupError, publisher, run_node, subscription
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_msgs_py.work_msgs import decode_rollout_request, encode_executor_ready

from .executor_params import ExecutorParams
from .task_params import declare_task

READY_REPEAT = 1.0  # s between ready messages of an idle executor


class ExecutorNode(Node):
    """Pulls work from the coordinator and computes it.  Subclasses (the robot executor) override
    ``_execute`` and ``_busy``: a share may then take its time, and the executor says it is free
    only when ``_busy()`` is false (after calling ``_share_done``)."""

    PARAMS = ExecutorParams  # the node's parameters, one struct (a robot executor's has no 'latency')
    EXECUTABLE = "dmp_executor/executor"

    def __init__(self, command_line: CommandLine | None = None, node_name: str = "executor") -> None:
        super().__init__(node_name)
        given = (command_line or CommandLine()).given(self.get_name())
        self.task = declare_task(self, given)
        self.params = p = self.PARAMS.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} ({self.EXECUTABLE})")
        self.trajectories = p.publish_trajectories
        self.latency = p.latency if isinstance(p, ExecutorParams) else 0.0  # a robot has latency of its own
        self.expected = p.expected_subscribers
        self.batch, self.executor_id, self.run_id = p.batch, p.executor_id, p.run_id
        if not self.executor_id:
            self.executor_id = f"{self.get_name()}-{secrets.token_hex(3)}"
        try:
            format_id(self.executor_id, 0, 0)
        except MessageError:
            raise StartupError(
                f"parameter 'executor_id' must be 1-64 characters of [A-Za-z0-9_-], got {self.executor_id!r}"
            ) from None
        self.drops = DropCounter(self)
        self._costs = publisher(self, t.ROLLOUT_COSTS)
        self._trajs = publisher(self, t.ROLLOUT_TRAJECTORIES)
        self._noiseless = publisher(self, t.NOISELESS_TRAJECTORY)
        self._ready = publisher(self, t.EXECUTOR_READY)
        self.cost_failures = 0  # calls of the cost that raised
        self._current: IterationSamples | None = None
        self._sent: set[int] = set()  # rollouts of the current iteration whose trajectories went out
        self._queue: list[int] = []  # rollouts of the current iteration given to this executor, not yet done
        self._ready_at: float | None = None  # when this executor last said it is free (None: not yet)
        subscription(self, t.ROLLOUTS, self._on_rollouts)
        self._assignments = subscription(self, t.ROLLOUT_REQUESTS, self._on_request)
        self.create_timer(0.05, self._tick)
        self.get_logger().info(
            f"executor {self.executor_id} ready: task {self.task.name} ({self.task.kind}, "
            f"J={self.task.dmp.n_dofs}, D={self.task.dmp.n_kernels}, N={self.task.n_steps})"
        )

    def _on_rollouts(self, data: bytes) -> None:
        msg = self.drops.decode(
            t.ROLLOUTS, decode_rollouts, data, n_params=self.task.n_params, n_steps=self.task.n_steps
        )
        if msg is None:
            return
        if not self.run_id:
            self.run_id = msg.run
        if msg.run != self.run_id:
            return self.drops.drop(t.ROLLOUTS.name, "unknown run", msg.run)
        cur = self._current
        if cur is not None and (cur.run, cur.iteration) == (msg.run, msg.iteration):
            return  # the latched sample again (a re-match); recomputing goes through rollout_requests
        if cur is not None and msg.iteration < cur.iteration:
            return self.drops.drop(t.ROLLOUTS.name, "stale iteration", str(msg.iteration))
        self._current = msg
        self._sent = set()
        self._queue = []
        self._ready_at = None
        self._tick()

    def _on_request(self, data: bytes) -> None:
        req = self.drops.decode(t.ROLLOUT_REQUESTS, decode_rollout_request, data)
        if req is None:
            return
        if req.executor != self.executor_id:
            return  # another executor's share
        cur = self._current
        if self.run_id and req.run != self.run_id:
            return self.drops.drop(t.ROLLOUT_REQUESTS.name, "unknown run", req.run)
        if cur is None or (req.run, req.iteration) != (cur.run, cur.iteration):
            return self.drops.drop(t.ROLLOUT_REQUESTS.name, "unknown iteration", f"{req.run}/{req.iteration}")
        wanted = [k for k in req.rollouts if k < cur.n_rollouts]
        if len(wanted) != len(req.rollouts):
            self.drops.drop(t.ROLLOUT_REQUESTS.name, "rollout out of range")
        self._queue += [k for k in wanted if k not in self._queue]
        self._tick()

    def _connected(self) -> bool:
        """Costs sent before their subscribers listen are lost (the coordinator would have to ask
        again, a recorder would miss them); so is a ready message before the coordinator's reader
        and an answer before this executor's reader matched."""
        return (
            self._costs.get_subscription_count() >= self.expected
            and self._ready.get_subscription_count() >= 1
            and self._assignments.get_publisher_count() >= 1
        )

    def _busy(self) -> bool:
        """Still working on the last share (never, for an executor that computes it at once)."""
        return False

    def _share_done(self) -> None:
        """A share that took its time is done: ask for the next one at once."""
        self._ready_at = None
        self._tick()

    def _tick(self) -> None:
        cur = self._current
        if cur is None or not self._connected() or self._busy():
            return
        if self._queue:
            queue, self._queue = self._queue, []
            self._execute(cur, queue)
            if not self._busy():
                self._say_ready(cur)  # at once: the next share is one round trip away
        elif self._ready_at is None or time.monotonic() - self._ready_at > READY_REPEAT:
            self._say_ready(cur)

    def _say_ready(self, cur: IterationSamples) -> None:
        self._ready_at = time.monotonic()
        self._ready.publish(
            encode_executor_ready(run=cur.run, iteration=cur.iteration, executor=self.executor_id, batch=self.batch)
        )

    def _execute(self, msg: IterationSamples, indices: list[int]) -> None:
        if self.latency > 0:  # a slow robot: report every rollout when it is done, so that the
            for k in indices:  # coordinator sees progress and does not ask again too early
                time.sleep(self.latency)
                self._compute(msg, [k])
        else:
            self._compute(msg, indices)

    def _compute(self, msg: IterationSamples, indices: list[int]) -> None:
        """Costs of ``indices``, and their trajectories unless this executor sent them already (a
        retry of its own rollouts only needs the costs again; another's share needs everything)."""
        samples = msg.samples[indices]
        with np.errstate(over="ignore", invalid="ignore"):
            out = self._costing(lambda: self.task.evaluate(samples), msg, indices)
        if out is None:
            return
        rollouts, costs = out
        if not np.all(np.isfinite(costs)):  # θ so large that a cost overflows: never part of an update
            return self.drops.drop(t.ROLLOUTS.name, "non-finite costs", f"{msg.run}/{msg.iteration}")
        self._publish_results(msg, indices, rollouts, costs)

    def _costing(self, compute, msg: IterationSamples, indices: list[int]):
        """``compute()``, or None after one log line naming the cost when it raises: those rollouts
        get no cost (the coordinator hands them out again after retry_timeout, and fails the run
        when no cost came for stall_timeout); the executor goes on with its next share."""
        try:
            return compute()
        except Exception as exc:  # noqa: BLE001 - a plug-in's bug must not kill the executor
            self.cost_failures += 1
            self.get_logger().error(
                f"cost {self.task.cost_name!r} raised {type(exc).__name__}: {exc} while costing rollout(s) "
                f"{_ranges(indices)} of {msg.run}/{msg.iteration}; no cost for them "
                f"({self.cost_failures} failure(s) so far)",
                throttle_duration_sec=2.0,
            )
            return None

    def _publish_results(self, msg: IterationSamples, indices: list[int], rollouts, costs: np.ndarray) -> None:
        """The planned trajectories of ``indices`` (rows of ``rollouts``), then their costs."""
        # trajectories first: a closed iteration's costs make the learner move on at once
        stamp = time.time_ns()
        for row, k in enumerate(indices):
            if k in self._sent:
                continue
            self._sent.add(k)
            if self.trajectories == "all" or k == 0:
                data = encode_trajectory(
                    run=msg.run,
                    iteration=msg.iteration,
                    rollout=k,
                    stamp_ns=stamp,
                    joint_names=self.task.joint_names,
                    times=self.task.dmp.times,
                    positions=rollouts.positions[row],
                    velocities=rollouts.velocities[row],
                    accelerations=rollouts.accelerations[row],
                )
                if self.trajectories == "all":
                    self._trajs.publish(data)
                if k == 0:
                    self._noiseless.publish(data)
        # one cost chunk per contiguous run of indices
        idx = np.asarray(indices)
        breaks = np.flatnonzero(np.diff(idx) != 1) + 1
        for part in np.split(np.arange(idx.size), breaks):
            self._costs.publish(
                encode_costs(run=msg.run, iteration=msg.iteration, first=int(idx[part[0]]), costs=costs[part])
            )


def _ranges(indices: list[int]) -> str:
    """[0, 1, 2, 5] -> '0-2, 5'."""
    out, idx = [], sorted(indices)
    start = prev = idx[0] if idx else 0
    for k in idx[1:] + [None]:
        if k is not None and k == prev + 1:
            prev = k
            continue
        out.append(f"{start}-{prev}" if prev > start else str(start))
        if k is not None:
            start = prev = k
    return ", ".join(out)


def main(args=None) -> int:
    return run_node(ExecutorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
