"""An executor's side of the work-pulling protocol as bookkeeping: which iteration it works on, which
rollouts it was given, when to say it is free, and what to publish for the rollouts it costed.

No ROS here (the contract's decoded messages only); time is any monotonic clock, passed in as
``clock``.  The executor nodes decode each message, hand it to :class:`ExecutorProtocol` and carry
out the :data:`Action` list they get back.  The rules:

* one run: the first run id heard of on ``rollouts`` (or the one given) is served; rollouts of any
  other are dropped (``unknown run``), and so are requests (``unknown run``);
* a new iteration's ``rollouts`` start it: the same sample again is ignored (the latched sample
  re-matched: recomputing goes through ``rollout_requests``), an older one is dropped (``stale
  iteration``);
* a request names an executor: another's is ignored, this one's for another iteration is dropped
  (``unknown iteration``), rollouts beyond the iteration's K are dropped (``rollout out of range``)
  and the rest queued;
* when the executor is connected (its readers and writers matched: ``connected()``) and its back end
  takes work (:class:`Backend`: ``ready`` and not ``busy``), the queue goes to the back end; when the
  back end is done with it (at once, or later by :class:`ShareDone`), the executor says it is free
  (:class:`SayReady`) at once; an idle one says so again every :data:`READY_REPEAT` s;
* a back end's :class:`Computed` rollouts are published: the trajectory of each rollout not sent
  already in this iteration (all with ``publish_trajectories`` "all", else rollout 0's only, as the
  noiseless trajectory), then the costs, one chunk per contiguous run of rollout indices.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pi2_msgs_py import topics as t
from pi2_msgs_py.drop import Drop
from pi2_msgs_py.iteration_msgs import IterationSamples
from pi2_msgs_py.work_msgs import RolloutRequest

__all__ = [
    "READY_REPEAT",
    "Drop",
    "SayReady",
    "PublishTrajectory",
    "PublishCosts",
    "Computed",
    "ShareDone",
    "BackendReady",
    "Action",
    "Backend",
    "ExecutorProtocol",
]

READY_REPEAT = 1.0
"""Seconds between ready messages of an idle executor."""


@dataclass(frozen=True)
class SayReady:
    """Publish on ``executor_ready``: ``executor`` is free for ``batch`` rollouts of this iteration."""

    run: str
    iteration: int
    executor: str
    batch: int


@dataclass(frozen=True, eq=False)
class PublishTrajectory:
    """Rollout ``rollout``'s planned trajectory (the task's joints and step times, stamped ``stamp_ns``):
    on ``rollout_trajectories`` when ``to_all``, and on ``noiseless_trajectory`` when it is rollout 0."""

    run: str
    iteration: int
    rollout: int
    stamp_ns: int
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    to_all: bool


@dataclass(frozen=True, eq=False)
class PublishCosts:
    """Publish on ``rollout_costs`` the per-step costs of rollouts ``first`` .. ``first + len(costs) - 1``."""

    run: str
    iteration: int
    first: int
    costs: np.ndarray


Action = Drop | SayReady | PublishTrajectory | PublishCosts


# -- what a back end gives back (besides actions of its own, passed through) -----------------------
@dataclass(frozen=True, eq=False)
class Computed:
    """The back end costed ``indices`` of ``msg``: their planned motion (rows of ``rollouts``) and costs."""

    msg: IterationSamples
    indices: list[int]
    rollouts: object
    costs: np.ndarray


@dataclass(frozen=True)
class ShareDone:
    """A share that took its time is done: the executor asks for the next one at once."""


@dataclass(frozen=True)
class BackendReady:
    """The back end can take work now (it could not before): the protocol ticks."""


class Backend(Protocol):
    """What computes an executor's rollouts: in process (:class:`~.kinematic_backend.KinematicBackend`)
    or on a robot (:class:`~.robot_backend.RobotBackend`)."""

    @property
    def ready(self) -> bool:
        """It can take work (a robot: it answers, its start-up is done)."""

    @property
    def busy(self) -> bool:
        """Still working on the last share (never, for one that computes it at once)."""

    def execute(self, msg: IterationSamples, indices: list[int], now: float) -> Iterable:
        """Start on rollouts ``indices`` of ``msg``: its actions (:class:`Computed` among them)."""


class ExecutorProtocol:
    """One executor's work pulling.  Every ``on_*``, :meth:`tick` and :meth:`absorb` gives the actions
    for the node (the back end's own passed through, in order) as an iterator that does its work as
    it is consumed: the node carries out each action as it comes, so that a back end that takes its
    time per rollout has each one published when it is done.  Consume it at once, and fully."""

    @classmethod
    def of_params(cls, executor_id: str, backend: Backend, params, connected: Callable[[], bool]) -> ExecutorProtocol:
        """The protocol of an executor node's struct (``batch``, ``run_id``, ``publish_trajectories``)."""
        return cls(
            executor_id,
            backend,
            batch=params.batch,
            run_id=params.run_id,
            trajectories=params.publish_trajectories,
            connected=connected,
        )

    def __init__(
        self,
        executor_id: str,
        backend: Backend,
        *,
        batch: int = 0,
        run_id: str = "",
        trajectories: str = "all",
        connected: Callable[[], bool] = lambda: True,
        clock: Callable[[], float] = time.monotonic,
        stamp: Callable[[], int] = time.time_ns,
    ) -> None:
        """``connected()``: whether this executor's readers and writers are matched (costs, ready
        messages and answers sent before are lost); ``clock()``: seconds of a monotonic clock;
        ``stamp()``: the trajectories' stamp, ns."""
        self.executor_id, self.backend, self.batch, self.run_id = executor_id, backend, batch, run_id
        self.trajectories = trajectories
        self.connected, self.clock, self.stamp = connected, clock, stamp
        self.current: IterationSamples | None = None
        self._sent: set[int] = set()  # rollouts of the current iteration whose trajectories went out
        self._queue: list[int] = []  # rollouts of the current iteration given to this executor, not yet done
        self._ready_at: float | None = None  # when this executor last said it is free (None: not yet)

    def is_current(self, msg: IterationSamples) -> bool:
        cur = self.current
        return cur is not None and (cur.run, cur.iteration) == (msg.run, msg.iteration)

    def on_rollouts(self, msg: IterationSamples) -> Iterator:
        if not self.run_id:
            self.run_id = msg.run
        if msg.run != self.run_id:
            yield Drop(t.ROLLOUTS.name, "unknown run", msg.run)
            return
        cur = self.current
        if self.is_current(msg):
            return  # the latched sample again (a re-match); recomputing goes through rollout_requests
        if cur is not None and msg.iteration < cur.iteration:
            yield Drop(t.ROLLOUTS.name, "stale iteration", str(msg.iteration))
            return
        self.current = msg
        self._sent = set()
        self._queue = []
        self._ready_at = None
        yield from self.tick()

    def on_request(self, req: RolloutRequest) -> Iterator:
        if req.executor != self.executor_id:
            return  # another executor's share
        cur = self.current
        if self.run_id and req.run != self.run_id:
            yield Drop(t.ROLLOUT_REQUESTS.name, "unknown run", req.run)
            return
        if cur is None or (req.run, req.iteration) != (cur.run, cur.iteration):
            yield Drop(t.ROLLOUT_REQUESTS.name, "unknown iteration", f"{req.run}/{req.iteration}")
            return
        wanted = [k for k in req.rollouts if k < cur.n_rollouts]
        if len(wanted) != len(req.rollouts):
            yield Drop(t.ROLLOUT_REQUESTS.name, "rollout out of range")
        self._queue += [k for k in wanted if k not in self._queue]
        yield from self.tick()

    def tick(self) -> Iterator:
        """The queue to the back end, or the ready message (again); nothing while it cannot take work."""
        cur, backend = self.current, self.backend
        if cur is None or not (backend.ready and self.connected()) or backend.busy:
            return
        if self._queue:
            queue, self._queue = self._queue, []
            yield from self._absorb(backend.execute(cur, queue, self.clock()), in_tick=True)
            if not backend.busy:
                yield self._say_ready(cur)  # at once: the next share is one round trip away
        elif self._ready_at is None or self.clock() - self._ready_at > READY_REPEAT:
            yield self._say_ready(cur)

    def absorb(self, actions: Iterable) -> Iterator:
        """The back end's actions from outside a tick (a robot's answer): its :class:`Computed` made
        publications, its :class:`ShareDone` the ready message, its :class:`BackendReady` a tick, the
        rest passed through."""
        return self._absorb(actions, in_tick=False)

    def _absorb(self, actions: Iterable, in_tick: bool) -> Iterator:
        for a in actions:
            if isinstance(a, Computed):
                yield from self.results(a.msg, a.indices, a.rollouts, a.costs)
            elif isinstance(a, ShareDone):
                if not in_tick:  # in a tick, the tick says ready itself once the back end is not busy
                    self._ready_at = None
                    yield from self.tick()
            elif isinstance(a, BackendReady):
                yield from self.tick()
            else:
                yield a

    def _say_ready(self, cur: IterationSamples) -> SayReady:
        self._ready_at = self.clock()
        return SayReady(cur.run, cur.iteration, self.executor_id, self.batch)

    def results(self, msg: IterationSamples, indices: list[int], rollouts, costs: np.ndarray) -> list:
        """The planned trajectories of ``indices`` (rows of ``rollouts``) unless sent already (a retry of
        this executor's own rollouts only needs the costs again), then their costs."""
        # trajectories first: a closed iteration's costs make the learner move on at once
        out: list = []
        stamp = self.stamp()
        for row, k in enumerate(indices):
            if k in self._sent:
                continue
            self._sent.add(k)
            if self.trajectories == "all" or k == 0:
                out.append(
                    PublishTrajectory(
                        msg.run,
                        msg.iteration,
                        k,
                        stamp,
                        rollouts.positions[row],
                        rollouts.velocities[row],
                        rollouts.accelerations[row],
                        to_all=self.trajectories == "all",
                    )
                )
        idx = np.asarray(indices)
        breaks = np.flatnonzero(np.diff(idx) != 1) + 1
        for part in np.split(np.arange(idx.size), breaks):
            out.append(PublishCosts(msg.run, msg.iteration, int(idx[part[0]]), costs[part]))
        return out
