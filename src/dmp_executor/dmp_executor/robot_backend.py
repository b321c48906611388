"""The robot executor's back end (:class:`~.executor_protocol.Backend`): a share's rollouts executed on a
robot, one at a time (:class:`~.robot_share.RobotExecution`), after the robot executor's start-up
(:class:`RobotStartup`).  No ROS here: the node decodes nothing of the robot's (the bytes come here),
answers the queries it is given (is the action server there, the controller's subscriber, the reset
service) and carries out the actions it gets back; times are passed in.

The start-up: no work is taken before the robot's description (``robot_description_topic``, if read:
the task rebuilt with its limits), the robot's first joint state and the command path are there.  The
path: ``topic`` (the controller's subscriber matched), ``action`` (its server found) or ``auto`` (the
action when its server is found within ``action_timeout`` s of the first joint state, else the topic).
With any of them missing after ``startup_timeout`` s the executor says which, and what it waited on,
and exits with 1 (a description the task refuses: 2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from pi2_msgs_py import cdr
from pi2_msgs_py import topics as t
from pi2_msgs_py import trajectory_action as ta
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import IterationSamples
from pi2_msgs_py.robot_msgs import JointStateReader, decode_robot_description

from .executor_protocol import BackendReady, Computed, Drop, ShareDone
from .measured_motion import JointSelection, MeasurementError, executed_with_settle
from .robot_execution import CallReset, JointSample, RobotSettings, Send
from .robot_share import Costed, GaveUp, Log, RobotExecution, Skipped
from .robot_share import ShareDone as RolloutsDone
from .task import Task, TaskError

__all__ = [
    "SUCCEEDED",
    "RolloutKey",
    "Finish",
    "DropActionClient",
    "SendTrajectory",
    "PublishExecuted",
    "RobotNames",
    "RobotStartup",
    "RobotBackend",
    "goal_tolerances",
]

SUCCEEDED = 4  # action_msgs/GoalStatus.STATUS_SUCCEEDED


class RolloutKey:
    """Rollout ``k`` of a Rollouts message, as the pure execution names it (``run/iteration/k``)."""

    __slots__ = ("msg", "k")

    def __init__(self, msg: IterationSamples, k: int) -> None:
        self.msg, self.k = msg, k

    def __str__(self) -> str:
        return f"{self.msg.run}/{self.msg.iteration}/{self.k}"


# -- actions (besides the protocol's, RobotSession's CallReset and RobotExecution's Executed and Log) --
@dataclass(frozen=True)
class Finish:
    """The start-up failed (the line went out as a Log): the node ends with ``exit_code``."""

    exit_code: int


@dataclass(frozen=True)
class DropActionClient:
    """command_path auto chose the topic: the action client is not needed."""


@dataclass(frozen=True)
class SendTrajectory:
    """A trajectory for the controller (JointTrajectory CDR): on its topic, or as goal ``goal`` of its action."""

    goal: int
    data: bytes


@dataclass(frozen=True, eq=False)
class PublishExecuted:
    """Publish on ``executed_trajectories`` rollout ``rollout``'s measured motion (with its settle phase)."""

    run: str
    iteration: int
    rollout: int
    times: np.ndarray
    motion: object


@dataclass(frozen=True)
class RobotNames:
    """The resolved names the robot executor talks to ('' when not used)."""

    states: str
    action: str
    trajectory: str
    reset: str = ""
    description: str = ""


def goal_tolerances(joint_names, params) -> dict:
    """The goals' tolerances (keywords of :func:`pi2_msgs_py.trajectory_action.make_goal`) of the robot
    executor's parameters: each joint's path and goal tolerance (none when 0), goal_time_tolerance."""
    path, goal = params.path_tolerance, params.goal_tolerance
    return {
        "path_tolerance": [ta.JointToleranceSpec(n, path) for n in joint_names] if path else [],
        "goal_tolerance": [ta.JointToleranceSpec(n, goal) for n in joint_names] if goal else [],
        "goal_time_tolerance": params.goal_time_tolerance,
    }


class RobotStartup:
    """What the robot executor waits for before it takes work, and for how long.  ``server_ready()``
    and ``subscribers()`` ask the node about the action server and the controller topic's readers."""

    def __init__(
        self,
        names: RobotNames,
        command_path: str,
        *,
        action_timeout: float,
        startup_timeout: float,
        born: float,
        server_ready: Callable[[], bool],
        subscribers: Callable[[], int],
    ) -> None:
        self.names, self.command_path = names, command_path
        self.action_timeout, self.startup_timeout, self.born = action_timeout, startup_timeout, born
        self.server_ready, self.subscribers = server_ready, subscribers
        self.described = not names.description  # no work before the robot's description, if it is read
        self.first_state: float | None = None  # when the robot's first joint state came

    def describe(self, task: Task, text: str) -> tuple[Task | None, list]:
        """The task rebuilt with the description's limits (None, and the node ends with 2, if refused)."""
        where = f"robot description on {self.names.description}"
        try:
            task = Task.from_params(task.to_params(), robot_text=text)
        except TaskError as exc:
            return None, [Log("error", f"{where}: {exc}"), Finish(2)]
        self.described = True
        lim = task.limits
        return task, [
            Log(
                "info",
                f"{where}: joints {', '.join(task.joint_names)}, "
                f"positions within {lim.position_min.tolist() if lim.position_min is not None else 'no lower'} .. "
                f"{lim.position_max.tolist() if lim.position_max is not None else 'no upper'}",
            )
        ]

    def choose(self, now: float) -> tuple[str | None, list]:
        """The command path once everything is there (None: not yet), and what the node is to do."""
        if not self.described:
            return None, []  # the execution takes the task with the description's limits
        out: list = []
        if self.command_path == "auto":
            if not self.server_ready():
                if now - self.first_state < self.action_timeout:
                    return None, []
                self.command_path = "topic"
                out.append(DropActionClient())
            else:
                self.command_path = "action"
        if self.command_path == "action" and not self.server_ready():
            return None, out  # asked for: wait for it (the startup timeout names it)
        if self.command_path == "topic" and self.subscribers() == 0:
            return None, out  # a trajectory sent before the controller's subscriber is matched is lost or late
        return self.command_path, out

    def late(self, now: float, chosen: bool) -> list:
        """The error line and Finish(1) when what is still missing took longer than startup_timeout."""
        if now - self.born <= self.startup_timeout:
            return []
        n = self.names
        if not self.described:
            text = (
                f"no robot description on {n.description} within {self.startup_timeout:g} s: is "
                f"robot_state_publisher running?"
            )
            return [Log("error", text), Finish(1)]
        if chosen:
            return []
        waited = [n.states, n.action if self.command_path == "action" else n.trajectory]
        waited += [n.reset] if n.reset else []
        what = (
            f"no JointState on {n.states}"
            if self.first_state is None
            else f"no server of {n.action} (command_path action)"
            if self.command_path != "topic"
            else f"no subscriber of {n.trajectory} (command_path topic)"
        )
        text = f"{what} within {self.startup_timeout:g} s: is the robot running? (waited on {', '.join(waited)})"
        return [Log("error", text), Finish(1)]


class RobotBackend:
    """Rollouts on a robot: :class:`RobotStartup`, then a :class:`~.robot_share.RobotExecution` whose
    actions it gives the node (a measured cost as the protocol's :class:`Computed`, with the executed
    trajectory before it; the share's end as :class:`ShareDone`).  ``wanted(msg)``: ``msg``'s iteration
    is the one worked on; ``guard``: a :class:`~.kinematic_backend.CostGuard`; ``reset_ready()``: the
    reset service is there."""

    def __init__(
        self,
        task: Task,
        settings: RobotSettings,
        startup: RobotStartup,
        *,
        wanted: Callable[[IterationSamples], bool],
        guard,
        reset_ready: Callable[[], bool] = lambda: True,
    ) -> None:
        self.task, self.settings, self.startup = task, settings, startup
        self.wanted, self.guard, self.reset_ready = wanted, guard, reset_ready
        self.joints = JointSelection(task.joint_names)
        self._read_state = JointStateReader()
        self.execution: RobotExecution | None = None  # made once the command path is known
        self._latest: tuple[JointSample, float] | None = None  # the robot's latest state before that
        self.robot_seen = False
        self.executed = 0

    @property
    def command_path(self) -> str:
        return self.startup.command_path

    @property
    def ready(self) -> bool:
        return self.startup.described and self.robot_seen and self.execution is not None

    @property
    def busy(self) -> bool:
        return self.execution is not None and self.execution.busy

    def execute(self, msg: IterationSamples, indices: list[int], now: float) -> list:
        rollouts = [(RolloutKey(msg, k), msg.samples[k : k + 1]) for k in indices]
        return self._translate(self.execution.submit(rollouts, now), now)

    # -- the start-up ----------------------------------------------------------------------------------
    def on_description(self, data: bytes, now: float) -> list:
        """The robot's URDF (robot_description_topic): the task rebuilt with its limits, once."""
        if self.startup.described:
            return []
        try:
            text = decode_robot_description(data)
        except MessageError as exc:
            return [Drop(self.startup.names.description, "malformed", str(exc))]
        task, out = self.startup.describe(self.task, text)
        if task is None:
            return out
        self.task = task
        if self.execution is None and self.startup.first_state is not None:
            out += self._choose(now)  # the robot answered before its description came
        return out

    def _choose(self, now: float) -> list:
        path, out = self.startup.choose(now)
        if path is None:
            return out
        self.execution = RobotExecution(
            self.task,
            RobotSettings(**{**self.settings.__dict__, "action": path == "action"}),
            wanted=lambda key: self.wanted(key.msg),
            guard=lambda compute, key: self.guard(compute, key.msg, [key.k]),
        )
        self.execution.on_joint_state(*self._latest)  # where the robot is (idle: no actions)
        self.robot_seen = True
        n = self.startup.names
        target = n.action if path == "action" else n.trajectory
        how = "as goals of" if path == "action" else "to"
        text = f"robot answers on {n.states}; trajectories go {how} {target} ({path})"
        return out + [Log("info", text), BackendReady()]

    def tick(self, now: float) -> list:
        startup = self.startup
        if not startup.described:
            return startup.late(now, chosen=False)
        if self.execution is None:
            out = self._choose(now) if startup.first_state is not None else []
            return out + startup.late(now, chosen=self.execution is not None)
        return self._translate(self.execution.tick(now), now)

    # -- what the robot says ---------------------------------------------------------------------------
    def on_state(self, data: bytes, now: float) -> Iterator:
        """A joint state: its actions, lazily (a BackendReady first is carried out before the state goes
        to the execution)."""
        try:
            js = self._read_state(data)
            cols = self.joints.columns(js.names)
        except (MessageError, MeasurementError) as exc:
            yield Drop(self.startup.names.states, "malformed", str(exc))
            return
        sample = JointSample(js.stamp_ns, js.positions[cols], js.velocities[cols] if js.velocities.size else None)
        if self.startup.first_state is None:
            self.startup.first_state = now
        if self.execution is None:
            self._latest = (sample, now)
            yield from self._choose(now)
            return
        if not self.robot_seen:
            self.robot_seen = True
            yield BackendReady()
        yield from self._translate(self.execution.on_joint_state(sample, now), now)

    def on_reset_reply(self, ok: bool, text: str, now: float) -> list:
        return self._translate(self.execution.on_reset_reply(ok, text, now), now)

    def on_goal_refused(self, goal: int, error: str | None, now: float) -> list:
        """Goal ``goal`` was not accepted: ``error`` (the server went away), or None (rejected)."""
        text = error if error is not None else f"goal rejected by {self.startup.names.action} (its log says why)"
        return self._translate(self.execution.on_goal_result(goal, False, False, text, now), now)

    def on_goal_done(self, goal: int, status: int, code: int, text: str, now: float) -> list:
        ok = status == SUCCEEDED and code == ta.ERROR_CODES["SUCCESSFUL"]
        name = ta.ERROR_NAMES.get(code, "")
        return self._translate(
            self.execution.on_goal_result(goal, True, ok, ta.result_text(code, text), now, code=name), now
        )

    # -- the execution's actions -----------------------------------------------------------------------
    def _translate(self, actions: list, now: float) -> list:
        out: list = []
        for a in actions:
            if isinstance(a, CallReset) and not self.reset_ready():
                reason = f"reset service {self.startup.names.reset} is not there"
                out += self._translate(self.execution.fail(reason, now), now)
            elif isinstance(a, Send):
                out.append(SendTrajectory(a.goal, self._encode(a)))
            elif isinstance(a, Costed):
                out += self._costed(a)
            elif isinstance(a, Skipped):
                out.append(Drop(t.ROLLOUTS.name, a.reason, str(a.key)))
            elif isinstance(a, GaveUp):
                self.robot_seen = a.robot_answering
            elif isinstance(a, RolloutsDone):
                out.append(ShareDone())
            else:  # CallReset, Executed, Log
                out.append(a)
        return out

    def _encode(self, a: Send) -> bytes:
        return cdr.encode_joint_trajectory(
            stamp_ns=a.stamp_ns,
            frame_id="",
            joint_names=self.task.joint_names,
            times=a.times,
            positions=a.positions,
            velocities=a.velocities,
            accelerations=a.accelerations,
        )

    def _costed(self, a: Costed) -> list:
        msg, k = a.key.msg, a.key.k
        if a.measured is None:  # beyond the limits: the planned cost plus the penalty
            return [Computed(msg, [k], a.planned, a.cost)]
        if not self.wanted(msg) or not np.all(np.isfinite(a.cost)):
            return []
        self.executed += 1
        times, m = executed_with_settle(a.measured, a.settle, self.task.dmp.times)  # the settle phase too
        return [PublishExecuted(msg.run, msg.iteration, k, times, m), Computed(msg, [k], a.planned, a.cost)]
