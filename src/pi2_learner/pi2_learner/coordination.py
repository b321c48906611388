"""The coordinator's protocol as bookkeeping: which iteration is open, which rollouts have their
costs, who is free, what to hand out again, and the in-order sequence of learned trajectories.

No ROS here (numpy and the contract's decoded messages only); times are seconds of any monotonic
clock, passed in.  The coordinator node decodes each message, hands it to
:class:`CoordinatorProtocol` and carries out the :data:`Action` list it gets back.  The rules:

* one run: the first run id heard of (or the one given) is served; any other is dropped
  (``unknown run``);
* iteration u opens when its ``rollouts`` arrive; the same sample again is ignored, an older
  iteration is dropped (``stale iteration``), a closed one is answered with its K × N costs again
  (a restarted learner asks after the costs went out);
* messages of an iteration not open yet (topics are not ordered with each other) are kept,
  bounded (:class:`EarlyMessages`), and replayed when it opens; those of older iterations dropped;
* free executors get the rollouts not handed out yet, first come first served: their ``batch``
  or their share by weighted factoring (:class:`~.work_shares.WorkShares`);
* costs of a rollout already in are dropped (``duplicate``); when all K are in, the iteration
  closes and its costs go to the learner, once;
* rollouts still missing ``retry_timeout`` s after the last progress go to the next free executor;
* learned trajectories go out in iteration order (:class:`LearnedSequencer`); one that is late by
  more than :data:`LEARNED_WAIT` s is given up;
* a run that can no longer finish is failed, once (:class:`FailRun`, the node publishes it as the
  run's ``run_status`` "failed" and the learner ends with exit 1): an open iteration with no
  executor connected for ``executor_timeout`` s, or with no new cost for ``stall_timeout`` s
  (executors there, but none gives a cost: a cost that raises on these rollouts, a robot that no
  longer answers).  0 turns either off.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pi2_msgs_py import topics as t
from pi2_msgs_py.drop import Drop
from pi2_msgs_py.iteration_msgs import CostChunk, IterationSamples
from pi2_msgs_py.trajectories import Trajectory
from pi2_msgs_py.work_msgs import ExecutorReady

from .work_shares import WorkShares

__all__ = [
    "LEARNED_WAIT",
    "Drop",
    "SendIterationCosts",
    "RequestRollouts",
    "PublishLearned",
    "RetryNotice",
    "FailRun",
    "Action",
    "Iteration",
    "EarlyMessages",
    "LearnedSequencer",
    "CoordinatorProtocol",
]

LEARNED_WAIT = 5.0
"""Seconds a complete learned trajectory waits for an older, late one."""
RECENT = 64  # iterations kept for late trajectories and repeated rollouts


@dataclass(frozen=True)
class SendIterationCosts:
    """Publish the closed iteration's K × N costs on ``iteration_costs``."""

    run: str
    iteration: int
    costs: np.ndarray


@dataclass(frozen=True)
class RequestRollouts:
    """Publish on ``rollout_requests``: ``executor`` is to compute ``rollouts``."""

    run: str
    iteration: int
    executor: str
    rollouts: list[int]


@dataclass(frozen=True)
class PublishLearned:
    """Publish the noiseless rollout's trajectory (the CDR bytes as received) on
    ``learned_trajectory`` and its total cost on ``learned_cost``."""

    run: str
    iteration: int
    trajectory: bytes
    cost: float


@dataclass(frozen=True)
class RetryNotice:
    """``missing`` rollouts of ``iteration`` are handed out again (for the log)."""

    iteration: int
    missing: int
    free: tuple[str, ...]


@dataclass(frozen=True)
class FailRun:
    """The run can no longer finish: fail it, saying ``reason`` (one line)."""

    run: str
    iteration: int
    reason: str


Action = Drop | SendIterationCosts | RequestRollouts | PublishLearned | RetryNotice | FailRun


class Iteration:
    """One iteration: which of its K rollouts have reported their costs (the K × N matrix),
    which are not handed out (yet, or again), who is waiting for work, its noiseless trajectory."""

    def __init__(self, run: str, iteration: int, n_rollouts: int, *, now: float) -> None:
        self.run, self.iteration, self.n_rollouts = run, iteration, n_rollouts
        self.costs: np.ndarray | None = None
        self.have = np.zeros(n_rollouts, dtype=bool)
        self.closed = False
        self.trajectory: bytes | None = None  # the noiseless rollout's, re-published as learned
        self.learned_sent = False
        self.last_progress = now
        self.last_cost = now  # when the last new cost came (or it opened): retries do not count
        self.unassigned: list[int] = list(range(n_rollouts))  # not given to any executor (yet, or again)
        self.idle: dict[str, int] = {}  # executors waiting for work -> the batch they asked for

    @property
    def key(self) -> tuple[str, int]:
        return self.run, self.iteration

    @property
    def learned_ready(self) -> bool:
        """Its learned trajectory can go out: the trajectory and rollout 0's costs are in."""
        return not self.learned_sent and self.trajectory is not None and self.costs is not None and bool(self.have[0])


class EarlyMessages:
    """Messages of iterations not open yet, kept for when they open: at most ``iterations``
    iterations of ``per_iteration`` messages each."""

    def __init__(self, *, iterations: int = 4, per_iteration: int = 10_000) -> None:
        self.iterations, self.per_iteration = iterations, per_iteration
        self._held: dict[tuple[str, int], list[tuple]] = {}

    def keep(self, key: tuple[str, int], item: tuple) -> bool:
        """Hold ``item`` for iteration ``key``; False when the bounds are reached."""
        if key not in self._held and len(self._held) >= self.iterations:
            return False
        queue = self._held.setdefault(key, [])
        if len(queue) >= self.per_iteration:
            return False
        queue.append(item)
        return True

    def release(self, run: str, iteration: int) -> list[tuple]:
        """The items of ``(run, iteration)``, which opens now; those of earlier iterations and
        of other runs are discarded (they will never open)."""
        for k in [k for k in self._held if k[0] != run or k[1] < iteration]:
            if k != (run, iteration):
                del self._held[k]
        return self._held.pop((run, iteration), [])

    def __len__(self) -> int:
        return sum(len(v) for v in self._held.values())


class LearnedSequencer:
    """Learned trajectories in iteration order, every one of them.

    An iteration whose noiseless trajectory comes late (a lost sample is sent again only at the
    writer's next heartbeat, ~3 s) holds the newer ones back; once the oldest waiting one made no
    progress for ``wait`` s the missing ones before it are given up, so that the latched topic
    never lags for long.  ``last`` is the iteration published last (-1: none yet)."""

    def __init__(self, *, wait: float = LEARNED_WAIT) -> None:
        self.wait = wait
        self.last = -1
        self._started = False
        self._queue: dict[int, Iteration] = {}  # complete, waiting for their turn

    def start_at(self, iteration: int) -> None:
        """An iteration opens; the first one this node sees (0, or later after a resume) starts the
        sequence.  Only the first: iteration 0's trajectory may come after iteration 1 opened."""
        if not self._started:
            self._started = True
            self.last = iteration - 1

    def offer(self, it: Iteration) -> None:
        if it.learned_ready:
            self._queue[it.iteration] = it

    def due(self, now: float, *, give_up: bool = False) -> list[PublishLearned]:
        """What to publish now, in order (``give_up``: everything waiting, the gaps skipped)."""
        out: list[PublishLearned] = []
        while self._queue:
            head = self.last + 1
            if head not in self._queue:
                oldest = min(self._queue)
                if not (give_up or now - self._queue[oldest].last_progress > self.wait):
                    break
                head = oldest  # the iterations before it are given up
            it = self._queue.pop(head)
            for old in [k for k in self._queue if k < head]:
                del self._queue[old]
            it.learned_sent = True
            self.last = it.iteration
            out.append(PublishLearned(it.run, it.iteration, it.trajectory, float(it.costs[0].sum())))
        return out

    @property
    def waiting(self) -> list[int]:
        return sorted(self._queue)


class CoordinatorProtocol:
    """The coordinator's state and rules (see the module docstring); every ``on_*`` returns the
    actions to carry out, in order.

    ``run_id``: the run to serve ('' = the first heard of).  ``n_connected()``: how many executors
    the transport sees (some may not have asked for work yet), for the shares."""

    def __init__(
        self,
        *,
        run_id: str = "",
        n_connected: Callable[[], int] = lambda: 1,
        shares: WorkShares | None = None,
        learned_wait: float = LEARNED_WAIT,
        executor_timeout: float = 0.0,
        stall_timeout: float = 0.0,
    ) -> None:
        self.run_id = run_id
        self.executor_timeout, self.stall_timeout = executor_timeout, stall_timeout
        self.failed: FailRun | None = None  # the run was failed (no more actions but late learned ones)
        self._alone_since: float | None = None  # an iteration open and no executor connected since
        self.n_connected = n_connected
        self.shares = shares or WorkShares()
        self.open: Iteration | None = None
        self.recent: dict[tuple[str, int], Iteration] = {}  # the last few, for late trajectories
        self.closed: set[tuple[str, int]] = set()
        self.early = EarlyMessages()
        self.learned = LearnedSequencer(wait=learned_wait)

    # -- inputs -----------------------------------------------------------------------------------
    def on_rollouts(self, msg: IterationSamples, *, now: float) -> list[Action]:
        """Iteration ``msg.iteration`` is open (the learner's θ samples)."""
        if not self._known_run(t.ROLLOUTS.name, msg.run):
            return [Drop(t.ROLLOUTS.name, "unknown run", msg.run)]
        key = (msg.run, msg.iteration)
        if key in self.closed:
            # the learner asks again for an iteration closed already: it was restarted (resume)
            # after the costs went out, or the sample came again; the learner drops a repeat
            it = self.recent.get(key)
            if it is not None and it.costs is not None:
                return [SendIterationCosts(it.run, it.iteration, it.costs)]
            return []
        if self.open is not None and self.open.key == key:
            return []  # the latched sample again (e.g. after a reconnect)
        if self.open is not None and msg.iteration < self.open.iteration:
            return [Drop(t.ROLLOUTS.name, "stale iteration", str(msg.iteration))]
        self.open = Iteration(msg.run, msg.iteration, msg.n_rollouts, now=now)
        self.learned.start_at(msg.iteration)
        self.recent[key] = self.open
        while len(self.recent) > RECENT:
            self.recent.pop(next(iter(self.recent)))
        actions: list[Action] = []
        for kind, early, data in self.early.release(*key):
            if kind == "costs":
                actions += self.on_costs(early, now=now)
            elif kind == "trajectory":
                actions += self.on_trajectory(early, data, now=now)
            else:
                actions += self.on_ready(early, now=now)
        return actions

    def on_ready(self, ready: ExecutorReady, *, now: float) -> list[Action]:
        """An executor is free in ``ready.iteration``."""
        if not self._known_run(t.EXECUTOR_READY.name, ready.run):
            return [Drop(t.EXECUTOR_READY.name, "unknown run", ready.run)]
        it = self.open
        if it is None or it.key != (ready.run, ready.iteration):
            if (ready.run, ready.iteration) in self.closed:
                return []  # an idle executor repeating itself after the iteration closed: nothing to do
            return self._early_or_stale(t.EXECUTOR_READY.name, "ready", ready.run, ready.iteration, ready)
        self.shares.ready(ready.executor, iteration=ready.iteration, now=now)
        it.idle[ready.executor] = ready.batch
        return self._assign(it, now)

    def on_costs(self, chunk: CostChunk, *, now: float) -> list[Action]:
        """Per-step costs of rollouts ``chunk.first`` … of an iteration."""
        topic = t.ROLLOUT_COSTS.name
        if not self._known_run(topic, chunk.run):
            return [Drop(topic, "unknown run", chunk.run)]
        it = self.open
        if it is None or it.key != (chunk.run, chunk.iteration):
            return self._early_or_stale(topic, "costs", chunk.run, chunk.iteration, chunk)
        n = chunk.costs.shape[0]
        if chunk.first + n > it.n_rollouts:
            return [Drop(topic, "rollout out of range", f"{chunk.first}+{n} > K={it.n_rollouts}")]
        if it.costs is None:
            it.costs = np.full((it.n_rollouts, chunk.costs.shape[1]), np.nan)
        elif chunk.costs.shape[1] != it.costs.shape[1]:
            return [Drop(topic, "wrong number of steps")]
        actions: list[Action] = []
        rows = np.arange(chunk.first, chunk.first + n)
        new = ~it.have[rows]
        if not new.all():
            actions.append(Drop(topic, "duplicate", f"{int((~new).sum())} rollout(s)"))
        it.costs[rows[new]] = chunk.costs[new]
        it.have[rows[new]] = True
        it.last_progress = now
        if new.any():
            it.last_cost = now
        if it.have.all() and not it.closed:
            it.closed = True
            self.closed.add(it.key)
            actions.append(SendIterationCosts(it.run, it.iteration, it.costs))
        self.learned.offer(it)
        return actions + self.learned.due(now)

    def on_trajectory(self, traj: Trajectory, data: bytes, *, now: float) -> list[Action]:
        """The noiseless rollout's trajectory of an iteration (``data``: its CDR bytes)."""
        topic = t.NOISELESS_TRAJECTORY.name
        if traj.rollout != 0:
            return [Drop(topic, "not rollout 0", f"rollout {traj.rollout}")]
        if not self._known_run(topic, traj.run):
            return [Drop(topic, "unknown run", traj.run)]
        # a recent iteration's trajectory may come after the next iteration's rollouts (other topics)
        it = self.recent.get((traj.run, traj.iteration))
        if it is None:
            return self._early_or_stale(topic, "trajectory", traj.run, traj.iteration, traj, data)
        if it.trajectory is not None:
            return []
        it.trajectory = data
        self.learned.offer(it)
        return self.learned.due(now)

    def on_timer(self, *, now: float, retry_timeout: float) -> list[Action]:
        """Late learned trajectories given up; the open iteration's missing rollouts handed out
        again after ``retry_timeout`` s without progress."""
        actions: list[Action] = list(self.learned.due(now))
        it = self.open
        if it is None or it.closed or self.failed is not None:
            self._alone_since = None
            return actions
        fail = self._cannot_finish(it, now)
        if fail is not None:
            self.failed = fail
            return actions + [fail]
        if now - it.last_progress < retry_timeout:
            return actions
        missing = np.flatnonzero(~it.have).tolist()
        it.last_progress = now
        it.unassigned = missing  # whoever had them is dead, slow or lost a message: the next free one
        actions.append(RetryNotice(it.iteration, len(missing), tuple(it.idle)))
        return actions + self._assign(it, now)

    def on_stop(self, *, now: float) -> list[Action]:
        """The last learned trajectories, gaps skipped."""
        return list(self.learned.due(now, give_up=True))

    # -- rules --------------------------------------------------------------------------------------
    def _cannot_finish(self, it: Iteration, now: float) -> FailRun | None:
        """The open iteration ``it`` can no longer close: no executor for executor_timeout s, or
        no new cost for stall_timeout s."""
        if self.n_connected() > 0:
            self._alone_since = None
        elif self._alone_since is None:
            self._alone_since = now
        missing = int((~it.have).sum())
        if self.executor_timeout > 0 and self._alone_since is not None:
            alone = now - self._alone_since
            if alone > self.executor_timeout:
                return FailRun(
                    it.run,
                    it.iteration,
                    f"no executor left: none connected for {alone:.0f} s (executor_timeout "
                    f"{self.executor_timeout:g} s) while iteration {it.iteration} waits for {missing} rollout(s)",
                )
        waited = now - it.last_cost
        if self.stall_timeout > 0 and waited > self.stall_timeout:
            return FailRun(
                it.run,
                it.iteration,
                f"iteration {it.iteration}: no new cost for {waited:.0f} s (stall_timeout "
                f"{self.stall_timeout:g} s), {missing} rollout(s) missing though handed out again "
                f"every retry_timeout; the executors' logs say why (a cost that raised?)",
            )
        return None

    def _known_run(self, topic: str, run: str) -> bool:
        if not self.run_id:
            self.run_id = run
        return run == self.run_id

    def _early_or_stale(
        self, topic: str, kind: str, run: str, iteration: int, msg, data: bytes | None = None
    ) -> list[Action]:
        """Keep a message of a future iteration (bounded), drop one of a past iteration."""
        it = self.open
        if (it is None or (run == it.run and iteration > it.iteration)) and self.early.keep(
            (run, iteration), (kind, msg, data)
        ):
            return []
        return [Drop(topic, "stale or unknown iteration", f"{run}/{iteration}")]

    def _assign(self, it: Iteration, now: float) -> list[Action]:
        """Give the rollouts not handed out yet to the free executors, first come first served."""
        actions: list[Action] = []
        while it.idle and it.unassigned and not it.closed:
            who, batch = next(iter(it.idle.items()))
            del it.idle[who]
            n = batch or self.shares.share(
                who, left=len(it.unassigned), iteration=it.iteration, n_connected=self.n_connected()
            )
            share, it.unassigned = it.unassigned[:n], it.unassigned[n:]
            self.shares.assigned(who, len(share), now=now)
            actions.append(RequestRollouts(it.run, it.iteration, who, share))
        return actions
