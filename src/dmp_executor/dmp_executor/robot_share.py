"""A share of rollouts on one robot, one at a time, through a :class:`~.robot_execution.RobotSession`:
the robot executor's policy (the limit check and its penalty, the re-execution of a faulted rollout,
giving the rest up), without ROS (time passed in).  The protocol of one rollout on the robot is
:mod:`.robot_execution`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .cost_terms import PAPER_WEIGHTS
from .joint_limits import LIMIT_PENALTY, LimitLog
from .measured_motion import Settle, settled_cost
from .robot_execution import (
    Fault,
    JointSample,
    Measured,
    RobotSession,
    RobotSettings,
    RolloutTime,
)
from .transformation_system import Rollouts

__all__ = ["RobotExecution", "Costed", "Executed", "Skipped", "Log", "GaveUp", "ShareDone"]


# -- its actions (besides the session's CallReset and Send) ------------------------------------------
@dataclass(frozen=True, eq=False)
class Costed:
    """A rollout's cost: of its measured motion (``measured``), or its planned cost plus the graded
    limit penalty when the plan leaves the joint limits (``measured`` None: it was not sent)."""

    key: object
    planned: Rollouts
    cost: np.ndarray
    measured: Rollouts | None
    settle: Settle | None = None


@dataclass(frozen=True)
class Executed:
    """Rollout ``key`` was executed once on the robot, taking ``time`` (``measured``: its motion was
    measured; False: a fault ended it).  Comes before the rollout's ``Costed``; one per execution, so
    a rollout executed again has several."""

    key: object
    time: RolloutTime
    measured: bool


@dataclass(frozen=True)
class Skipped:
    """A rollout not executed: its planned cost is not finite."""

    key: object
    reason: str


@dataclass(frozen=True)
class Log:
    level: str  # "info" | "warning" | "error"
    text: str


@dataclass(frozen=True)
class GaveUp:
    """These rollouts are given up (another executor will have them); ``robot_answering``: whether the
    robot still publishes joint states."""

    keys: tuple
    robot_answering: bool


@dataclass(frozen=True)
class ShareDone:
    pass


class RobotExecution:
    """A share of rollouts, one at a time, on one robot (:class:`RobotSession`).

    ``submit`` queues rollouts (``key``: the caller's name for one, θ its parameters (1, P)); each is
    planned with the task (its DMP's motion and cost); a plan that leaves the task's joint limits is
    never sent: its cost is the planned cost plus the graded limit penalty (:mod:`.joint_limits`;
    counted in ``limit_violations``, the line naming the joint, limit, amount and time, rate-limited).
    A fault re-executes the rollout up to ``max_attempts`` times while the robot
    answers; then it and the rest of the share are given up.  ``wanted(key)`` is asked before a queued
    rollout starts (False: its iteration closed without it; it is dropped).

    Every method returns the actions for the node: ``CallReset``, ``Send`` (the session's), ``Executed``
    (an execution's robot time, measured or faulted, before its ``Costed``), ``Costed``, ``Skipped``,
    ``Log``, ``GaveUp`` and ``ShareDone`` (the share is finished: ask for more).
    """

    def __init__(
        self,
        task,
        settings: RobotSettings,
        wanted: Callable[[object], bool] = lambda key: True,
        guard: Callable[[Callable, object], object] = lambda compute, key: compute(),
    ) -> None:
        """guard(compute, key): ``compute()`` (the task's planning or costing of rollout ``key``), or None
        when it failed (the caller says so): that rollout then gets no cost and the share goes on."""
        self.task = task
        limits = task.limits
        self.session = RobotSession(
            task.dmp.start,
            task.dmp.times,
            settings,
            velocity_max=None if limits is None else limits.velocity_max,
            acceleration_max=None if limits is None else limits.acceleration_max,
            settle=getattr(task, "kind", "discrete") == "discrete",
        )
        self.settings = settings
        self.wanted = wanted
        self.guard = guard
        self._pending: list[tuple[object, np.ndarray]] = []
        self._active: tuple[object, np.ndarray, Rollouts, int] | None = None  # key, θ, planned, attempt
        self.limit_violations = 0
        self._limit_log = LimitLog()
        self.faults = 0
        self.unsettled = 0  # measured rollouts not at rest by T + settle_time

    @property
    def busy(self) -> bool:
        return bool(self._pending) or self._active is not None

    def submit(self, rollouts: list[tuple[object, np.ndarray]], now: float) -> list:
        self._pending += list(rollouts)
        return self._next(now)

    def _next(self, now: float) -> list:
        out: list = []
        while self._active is None and self._pending:
            key, theta = self._pending.pop(0)
            if not self.wanted(key):
                continue
            with np.errstate(over="ignore", invalid="ignore"):
                evaluated = self.guard(lambda theta=theta: self.task.evaluate(theta), key)
            if evaluated is None:
                continue
            planned, planned_cost = evaluated
            if not np.all(np.isfinite(planned_cost)):
                out.append(Skipped(key, "non-finite costs"))
                continue
            limits = self.task.limits
            if (
                limits is not None
                and limits.bounded
                and limits.violations(planned.positions, planned.velocities, planned.accelerations)[0]
            ):
                out += self._not_sent(key, planned, planned_cost, now)
                continue
            self._active = (key, theta, planned, 1)
            out += self._session(self.session.start(*self._plan(planned), now), now)
        if self._active is None and not self._pending:
            out.append(ShareDone())
        return out

    def _not_sent(self, key, planned: Rollouts, planned_cost: np.ndarray, now: float) -> list:
        """A plan beyond the limits: never sent; its cost is the planned cost plus the graded penalty
        (:meth:`.joint_limits.JointLimits.penalty`, w = task.limit_penalty), the line rate-limited."""
        self.limit_violations += 1
        limits = self.task.limits
        weight = float(self.task.params.get("limit_penalty", LIMIT_PENALTY))
        penalty = limits.penalty(planned, self.task.dmp.dt, weight)
        worst = limits.worst(planned, self.task.dmp.times)
        where = "" if worst is None else f": {worst.describe(getattr(self.task, 'joint_names', None))}"
        text = self._limit_log.line(
            f"rollout {key} leaves the task's joint limits: not sent{where}; cost = planned "
            f"{float(planned_cost.sum()):.4g} + limit penalty {float(penalty.sum()):.4g} "
            f"({self.limit_violations} not sent so far)",
            now,
        )
        return ([Log("warning", text)] if text else []) + [Costed(key, planned, planned_cost + penalty, None)]

    @staticmethod
    def _plan(planned: Rollouts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return planned.positions[0], planned.velocities[0], planned.accelerations[0]

    def _session(self, actions: list, now: float) -> list:
        """The session's actions, with its Measured and Fault turned into the share's."""
        out: list = []
        for a in actions:
            if isinstance(a, Measured):
                out += self._measured(a, now)
            elif isinstance(a, Fault):
                out += self._fault(a.reason, a.time, now)
            else:
                out.append(a)
        return out

    def _measured(self, m: Measured, now: float) -> list:
        """A measured rollout's cost: :func:`.measured_motion.settled_cost` (the terminal terms at the
        settled state, the motion after T costed)."""
        key, theta, planned, _ = self._active
        self._active = None
        out = [Executed(key, m.time, True)] if m.time is not None else []
        settle = m.settle
        if m.note:
            out.append(Log("warning", f"rollout {key}: {m.note}"))
        if settle is not None and not settle.at_rest:
            self.unsettled += 1
            if self.unsettled == 1 or self.unsettled % 20 == 0:
                out.append(
                    Log(
                        "warning",
                        f"rollout {key}: the arm was not at rest (|q̇| within {self.settings.velocity_tolerance:g}) "
                        f"{self.settings.settle_time:g} s after the movement's end (max |q̇| "
                        f"{float(np.max(np.abs(settle.velocities))):.3g}); costed where it was then "
                        f"({self.unsettled} such so far)",
                    )
                )
        q_e = float(self.task.params.get("q_e", PAPER_WEIGHTS.q_e))
        with np.errstate(over="ignore", invalid="ignore"):
            cost = self.guard(
                lambda: settled_cost(self.task.cost, m.rollouts, settle, self.task.split(theta)[0], q_e), key
            )
        if cost is not None:
            out.append(Costed(key, planned, cost, m.rollouts, settle))
        return out + self._next(now)

    def _fault(self, reason: str, time: RolloutTime | None, now: float) -> list:
        self.faults += 1
        if self._active is None:
            return [Log("error", reason)]
        key, theta, planned, attempt = self._active
        self._active = None
        executed = [Executed(key, time, False)] if time is not None else []
        answering = self.session.answering(now)
        if attempt < self.settings.max_attempts and answering:
            self._active = (key, theta, planned, attempt + 1)
            log = Log(
                "warning",
                f"rollout {key}: {reason}; no cost, executing it again "
                f"(attempt {attempt + 1} of {self.settings.max_attempts})",
            )
            return executed + [log] + self._session(self.session.start(*self._plan(planned), now), now)
        given_up = (key,) + tuple(k for k, _ in self._pending)
        self._pending = []
        log = Log(
            "error",
            f"rollout {key}: {reason}; no cost; giving up rollouts [{', '.join(map(str, given_up))}] "
            f"(the coordinator hands them to another executor)",
        )
        return executed + [log, GaveUp(given_up, answering)] + self._next(now)

    # -- what the robot says ------------------------------------------------------------------------
    def on_joint_state(self, sample: JointSample, now: float) -> list:
        return self._session(self.session.on_joint_state(sample, now), now)

    def on_reset_reply(self, ok: bool, message: str, now: float) -> list:
        return self._session(self.session.on_reset_reply(ok, message, now), now)

    def on_goal_result(self, goal: int, accepted: bool, succeeded: bool, text: str, now: float, code: str = "") -> list:
        return self._session(self.session.on_goal_result(goal, accepted, succeeded, text, now, code), now)

    def fail(self, reason: str, now: float) -> list:
        """The current rollout cannot go on (a command could not be given)."""
        return self._session(self.session.fail(reason), now)

    def tick(self, now: float) -> list:
        return self._session(self.session.tick(now), now)
