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
message) are handed out again to the next free executor.  Duplicates, stale iterations and
malformed messages are dropped and counted.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node

from dmp_executor.task_params import declare_task
from pi2_msgs_py import contract as c
from pi2_msgs_py import topics as t
from pi2_msgs_py.ros_io import DropCounter, LatchedPublisher, flush, declare, publisher, run_node, subscription

from .work_shares import WorkShares


_LEARNED_WAIT = 5.0  # s a complete learned trajectory waits for an older, late one


class _Iteration:
    """The open iteration: which rollouts have reported their costs."""

    def __init__(self, run: str, iteration: int, n_rollouts: int) -> None:
        self.run, self.iteration, self.n_rollouts = run, iteration, n_rollouts
        self.costs: np.ndarray | None = None
        self.have = np.zeros(n_rollouts, dtype=bool)
        self.closed = False
        self.trajectory: bytes | None = None  # the noiseless rollout's, re-encoded as learned
        self.learned_sent = False
        self.last_progress = time.monotonic()
        self.unassigned: list[int] = list(range(n_rollouts))  # not given to any executor (yet, or again)
        self.idle: dict[str, int] = {}  # executors waiting for work -> the batch they asked for

    @property
    def key(self) -> tuple[str, int]:
        return self.run, self.iteration


class CoordinatorNode(Node):
    def __init__(self) -> None:
        super().__init__("coordinator")
        self.retry_timeout = declare(self, "retry_timeout", 2.0,
                                     "seconds without progress before missing rollouts are requested again",
                                     low=0.01, high=3600.0)
        self.run_id = declare(self, "run_id", "", "serve only this run (default: the first run heard of)")
        self.n_steps = declare_task(self).n_steps  # costs of any other length are malformed
        self.drops = DropCounter(self)
        self._closed_pub = publisher(self, t.ITERATION_COSTS)
        self._requests = publisher(self, t.ROLLOUT_REQUESTS)
        self._learned = LatchedPublisher(self, t.LEARNED_TRAJECTORY)
        self._learned_cost = LatchedPublisher(self, t.LEARNED_COST)
        self._open: _Iteration | None = None
        self._recent: dict[tuple[str, int], _Iteration] = {}  # the last few, for late trajectories
        self._learned_iteration = -1  # the last published; the next one is published first
        self._learned_queue: dict[int, _Iteration] = {}  # complete, waiting for their turn
        # costs and trajectories of an iteration whose rollouts this node has not seen yet: the
        # executor heard them first (topics are not ordered with each other); replayed on opening
        self._early: dict[tuple[str, int], list[tuple[str, bytes]]] = {}
        self._closed: set[tuple[str, int]] = set()
        self._shares = WorkShares()
        subscription(self, t.ROLLOUTS, self._on_rollouts)
        self._ready_sub = subscription(self, t.EXECUTOR_READY, self._on_ready)
        subscription(self, t.ROLLOUT_COSTS, self._on_costs)
        subscription(self, t.NOISELESS_TRAJECTORY, self._on_trajectory)
        self.create_timer(min(0.5, self.retry_timeout / 2), self._check_timeout)
        self.get_logger().info("coordinator ready")

    # -- inputs ---------------------------------------------------------------------------------
    def _on_rollouts(self, data: bytes) -> None:
        try:
            msg = c.decode_rollouts(data)
        except c.MessageError as exc:
            return self.drops.drop(t.ROLLOUTS.name, "malformed", str(exc))
        if not self._known_run(t.ROLLOUTS.name, msg.run):
            return
        key = (msg.run, msg.iteration)
        if key in self._closed:
            # the learner asks again for an iteration closed already: it was restarted (resume)
            # after the costs went out, or the sample came again; the learner drops a repeat
            it = self._recent.get(key)
            if it is not None and it.costs is not None:
                self._closed_pub.publish(c.encode_iteration_costs(run=it.run, iteration=it.iteration, costs=it.costs))
            return
        if self._open is not None and self._open.key == key:
            return  # the latched sample again (e.g. after a reconnect)
        if self._open is not None and msg.iteration < self._open.iteration:
            return self.drops.drop(t.ROLLOUTS.name, "stale iteration", str(msg.iteration))
        self._open = _Iteration(msg.run, msg.iteration, msg.n_rollouts)
        if self._learned_iteration < 0 and not self._learned_queue:
            self._learned_iteration = msg.iteration - 1  # the first iteration this node sees (resume)
        self._recent[key] = self._open
        while len(self._recent) > 64:
            self._recent.pop(next(iter(self._recent)))
        for k in [k for k in self._early if k[0] != msg.run or k[1] < msg.iteration]:
            del self._early[k]  # for iterations that will never open
        replay = {"costs": self._on_costs, "trajectory": self._on_trajectory, "ready": self._on_ready}
        for kind, data in self._early.pop(key, []):
            replay[kind](data)

    def _known_run(self, topic: str, run: str) -> bool:
        if not self.run_id:
            self.run_id = run
        if run != self.run_id:
            self.drops.drop(topic, "unknown run", run)
            return False
        return True

    def _early_or_stale(self, topic: str, kind: str, run: str, iteration: int, data: bytes) -> None:
        """Keep a message of a future iteration (bounded), drop one of a past iteration."""
        it = self._open
        key = (run, iteration)
        if (it is None or (run == it.run and iteration > it.iteration)) and (key in self._early or len(self._early) < 4):
            queue = self._early.setdefault(key, [])
            if len(queue) < 10_000:
                queue.append((kind, data))
                return
        self.drops.drop(topic, "stale or unknown iteration", f"{run}/{iteration}")

    def _on_ready(self, data: bytes) -> None:
        try:
            ready = c.decode_executor_ready(data)
        except c.MessageError as exc:
            return self.drops.drop(t.EXECUTOR_READY.name, "malformed", str(exc))
        if not self._known_run(t.EXECUTOR_READY.name, ready.run):
            return
        it = self._open
        if it is None or it.key != (ready.run, ready.iteration):
            if (ready.run, ready.iteration) in self._closed:
                return  # an idle executor repeating itself after the iteration closed: nothing to do
            return self._early_or_stale(t.EXECUTOR_READY.name, "ready", ready.run, ready.iteration, data)
        self._shares.ready(ready.executor, iteration=ready.iteration, now=time.monotonic())
        it.idle[ready.executor] = ready.batch
        self._assign(it)

    def _assign(self, it: _Iteration) -> None:
        """Give the rollouts not handed out yet to the free executors, first come first served."""
        while it.idle and it.unassigned and not it.closed:
            who, batch = next(iter(it.idle.items()))
            del it.idle[who]
            n = batch or self._shares.share(who, left=len(it.unassigned), iteration=it.iteration,
                                            n_connected=self._ready_sub.get_publisher_count())
            share, it.unassigned = it.unassigned[:n], it.unassigned[n:]
            self._shares.assigned(who, len(share), now=time.monotonic())
            self._requests.publish(c.encode_rollout_request(run=it.run, iteration=it.iteration,
                                                            executor=who, rollouts=share))

    def _on_costs(self, data: bytes) -> None:
        try:
            chunk = c.decode_costs(data, n_steps=self.n_steps)
        except c.MessageError as exc:
            return self.drops.drop(t.ROLLOUT_COSTS.name, "malformed", str(exc))
        if not self._known_run(t.ROLLOUT_COSTS.name, chunk.run):
            return
        it = self._open
        if it is None or it.key != (chunk.run, chunk.iteration):
            return self._early_or_stale(t.ROLLOUT_COSTS.name, "costs", chunk.run, chunk.iteration, data)
        n = chunk.costs.shape[0]
        if chunk.first + n > it.n_rollouts:
            return self.drops.drop(t.ROLLOUT_COSTS.name, "rollout out of range",
                                   f"{chunk.first}+{n} > K={it.n_rollouts}")
        if it.costs is None:
            it.costs = np.full((it.n_rollouts, chunk.costs.shape[1]), np.nan)
        elif chunk.costs.shape[1] != it.costs.shape[1]:
            return self.drops.drop(t.ROLLOUT_COSTS.name, "wrong number of steps")
        rows = np.arange(chunk.first, chunk.first + n)
        new = ~it.have[rows]
        if not new.all():
            self.drops.drop(t.ROLLOUT_COSTS.name, "duplicate", f"{int((~new).sum())} rollout(s)")
        it.costs[rows[new]] = chunk.costs[new]
        it.have[rows[new]] = True
        it.last_progress = time.monotonic()
        if it.have.all() and not it.closed:
            self._close(it)
        self._publish_learned(it)

    def _on_trajectory(self, data: bytes) -> None:
        try:
            traj = c.decode_trajectory(data)
        except c.MessageError as exc:
            return self.drops.drop(t.NOISELESS_TRAJECTORY.name, "malformed", str(exc))
        if traj.rollout != 0:
            return self.drops.drop(t.NOISELESS_TRAJECTORY.name, "not rollout 0", f"rollout {traj.rollout}")
        if not self._known_run(t.NOISELESS_TRAJECTORY.name, traj.run):
            return
        # a recent iteration's trajectory may come after the next iteration's rollouts (other topics)
        it = self._recent.get((traj.run, traj.iteration))
        if it is None:
            return self._early_or_stale(t.NOISELESS_TRAJECTORY.name, "trajectory", traj.run, traj.iteration, data)
        if it.trajectory is not None:
            return
        it.trajectory = data
        self._publish_learned(it)

    # -- outputs --------------------------------------------------------------------------------
    def _close(self, it: _Iteration) -> None:
        it.closed = True
        self._closed.add(it.key)
        self._closed_pub.publish(c.encode_iteration_costs(run=it.run, iteration=it.iteration, costs=it.costs))

    def _publish_learned(self, it: _Iteration) -> None:
        """Publish the learned trajectories in iteration order, every one of them.

        An iteration whose noiseless trajectory comes late (a lost sample is sent again only at
        the writer's next heartbeat, ~3 s) holds the newer ones back; after ``_LEARNED_WAIT`` s it
        is given up, so that the latched topic never lags for long.
        """
        if not it.learned_sent and it.trajectory is not None and it.costs is not None and it.have[0]:
            self._learned_queue[it.iteration] = it
        self._publish_learned_in_order()

    def _publish_learned_in_order(self, *, give_up: bool = False) -> None:
        while self._learned_queue:
            head = self._learned_iteration + 1
            if head not in self._learned_queue:
                oldest = min(self._learned_queue)
                if not (give_up or time.monotonic() - self._learned_queue[oldest].last_progress > _LEARNED_WAIT):
                    return
                head = oldest  # the iterations before it are given up
            it = self._learned_queue.pop(head)
            for old in [k for k in self._learned_queue if k < head]:
                del self._learned_queue[old]
            it.learned_sent = True
            self._learned_iteration = it.iteration
            self._learned.publish(it.trajectory)
            self._learned_cost.publish(c.encode_learned_cost(run=it.run, iteration=it.iteration,
                                                             cost=float(it.costs[0].sum())))

    def on_shutdown(self) -> None:
        """Let a lagging reader (a recorder) take the last learned trajectory before the writer goes."""
        self._publish_learned_in_order(give_up=True)
        totals = self._shares.totals()
        if totals:
            given = sum(totals.values())
            self.get_logger().info("rollouts handed out: " + ", ".join(
                f"{e} {n} ({100 * n / given:.0f}%, {self._shares.executors[e].rate or 0:.3g}/s)"
                for e, n in sorted(totals.items())))
        flush(self._learned, self._learned_cost, self._closed_pub, self._requests)

    def _check_timeout(self) -> None:
        self._publish_learned_in_order()
        it = self._open
        if it is None or it.closed or time.monotonic() - it.last_progress < self.retry_timeout:
            return
        missing = np.flatnonzero(~it.have).tolist()
        it.last_progress = time.monotonic()
        it.unassigned = missing  # whoever had them is dead, slow or lost a message: the next free one
        free = ", ".join(it.idle) or "none yet"
        self.get_logger().warning(f"iteration {it.iteration}: {len(missing)} rollout(s) missing after "
                                  f"{self.retry_timeout:g} s without progress, handing them out again "
                                  f"(free executors: {free})", throttle_duration_sec=5.0)
        self._assign(it)


def main(args=None) -> int:
    return run_node(CoordinatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
