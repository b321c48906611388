"""One rollout at a time on one robot: the robot executor's protocol, without ROS (time passed in).

Two layers: :class:`RobotSession` runs one rollout on the robot; ``RobotExecution`` (:mod:`.robot_share`)
runs a share of rollouts through it (the limit check and its penalty, the re-execution of a faulted
rollout, giving the rest up).  The robot back end (:mod:`.robot_backend`) decodes the robot's messages and
calls these; the node (robot_executor_node.py) carries out the actions they return, as
coordinator_node.py does with coordination.py.

Per rollout: reset → at the start and at rest → move → measured.

* reset: with a reset service (a simulator's exact reset) the executor calls it and starts from the
  reset state: the first joint state since the call that is at rest exactly (q̇ = 0, as a simulator's
  reset leaves it; any q̇ with joint states that carry none; within ``velocity_tolerance`` with
  ``exact_rest`` False, for a real robot's homing service) within ``position_tolerance`` of the
  start, so that the movement starts on the reset state's own stamp.  Otherwise it sends a smooth reset
  trajectory (:mod:`.reset_trajectory`) from where the robot is and waits for a joint state within
  ``position_tolerance`` of the start and ``velocity_tolerance`` of rest.  A robot that does not get
  there within ``reset_timeout`` is a fault;
  After a reset trajectory, no state stamped before it can have ended (the robot's latest stamp when
  it was sent + its duration) is the reset state: an arm at the start already would otherwise start
  the movement before it even received the reset, and get the movement after its stamp;
* move: the rollout's trajectory is sent with header.stamp = that joint state's stamp +
  ``start_delay`` (the robot's clock, so the start is known exactly and lies on a simulated arm's
  step grid), and every joint state is kept until one lies a step past the movement's end and, for a
  discrete task, the settle phase is over: from T on, the first joint state with every task joint's
  |q̇| within ``velocity_tolerance`` (the settled state), or the first at T + ``settle_time`` (not at
  rest: still measured and costed where the arm was, since executing the same plan again would leave
  it moving again; the robot clock standing still after T, an idle simulated arm, ends it too);
* late: an arm still at rest at the start (``position_tolerance``, ``velocity_tolerance``) one step
  after the plan has left the start by more than ``position_tolerance`` started late (the trajectory
  reached the controller after its stamp and it joined it mid-way): a fault, never costed;
* measured: :func:`.measured_motion.measured_rollout` gives the motion on the task's step times,
  :func:`.measured_motion.measured_settle` the settle phase; the cost is
  :func:`.measured_motion.settled_cost` (the terminal terms at the settled state, the motion after T
  costed).

With ``action`` (the controller's FollowJointTrajectory action) every :class:`Send` is a goal, numbered
by ``goal``; the node reports its end with :meth:`RobotSession.on_goal_result`.  A rejected or aborted
goal is a fault naming the controller's error; a movement is measured once its joint states are in
and its goal succeeded or ended with GOAL_TOLERANCE_VIOLATED (the arm not within the goal's tolerances by
the end + ``goal_time``: measured as it is, a cost), within max(``reset_timeout``, ``goal_time`` +
``joint_state_timeout``) of the measurement, else a fault.  Results of earlier goals (a reset preempted
by the movement) are ignored.

Robot time (:class:`RolloutTime`, on the robot's clock: joint_states stamps, a simulator's simulated
time): every execution of a rollout is timed from the robot's latest joint state when it began (or the
first one after, if none was seen yet) to the movement's start (``reset``: the reset service or
trajectory, the wait at rest, ``start_delay``), and from there to the joint state that completed the
movement (``movement``: one step past its end, or its settle phase's end if later). An execution a fault
ends is timed up to the latest joint state before the fault. What comes after a movement (the
controller's result, the arm settling beyond the settle phase, waiting for work) belongs to no rollout,
unless the next rollout began before it was over: then it lies in that one's reset (an exact reset takes
the clock as it finds it).

Faults end the rollout with no measurement (never a half-measured cost): no joint state for
``joint_state_timeout`` s of wall time (the message names the topic; while moving, none that
advances the movement), the start not reached, a late start, a movement cut short (stamps going back once it
began: the robot was restarted; or the timeout mid-movement), a goal rejected or aborted.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from .measured_motion import EXACT_NS, MeasurementError, Settle, measured_rollout, measured_settle
from .reset_trajectory import reset_trajectory
from .transformation_system import Rollouts

#: |q̇| above which a joint_trajectory_controller counts a last point as moving (float32's epsilon)
NONZERO_END_VELOCITY = float(np.finfo(np.float32).eps)

__all__ = [
    "Phase",
    "RobotSettings",
    "RobotSession",
    "JointSample",
    "RolloutTime",
    "CallReset",
    "Send",
    "Measured",
    "Fault",
]


class Phase(Enum):
    IDLE = "idle"
    RESETTING = "resetting"  # waiting for the reset service's reply
    TO_START = "to_start"  # waiting to be at the start and at rest
    MOVING = "moving"


@dataclass(frozen=True)
class RobotSettings:
    joint_states_topic: str = "joint_states"
    exact_reset: bool = True  # a reset service is called (else a reset trajectory is sent)
    exact_rest: bool = True  # after the service: the reset state is at rest exactly (else within tolerances)
    position_tolerance: float = 0.01
    velocity_tolerance: float = 0.01
    joint_state_timeout: float = 2.0
    reset_timeout: float = 10.0
    start_delay: float = 0.0
    reset_velocity: float = 0.5
    action: bool = False  # commands are FollowJointTrajectory goals whose results count
    max_attempts: int = 2  # executions of a rollout before it is given up
    settle_time: float = 2.0  # s on the robot's clock after T to come to rest (the settle phase)
    goal_time: float = 2.0  # the goals' goal_time_tolerance (s; 0: the controller's default, unknown)


@dataclass(frozen=True)
class JointSample:
    """One joint state of the task's joints (task order): robot clock stamp, q (J), q̇ (J) or None."""

    stamp_ns: int
    positions: np.ndarray
    velocities: np.ndarray | None


@dataclass(frozen=True)
class RolloutTime:
    """The robot time of one execution of a rollout, in s of the robot's clock: ``reset`` (to the start,
    at rest, and ``start_delay``) and ``movement`` (from its start to the joint state completing it)."""

    reset: float
    movement: float

    @property
    def seconds(self) -> float:
        return self.reset + self.movement


# -- actions of RobotSession ----------------------------------------------------------------------
@dataclass(frozen=True)
class CallReset:
    pass


@dataclass(frozen=True, eq=False)
class Send:
    stamp_ns: int
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    reset: bool  # a reset trajectory (True) or the rollout's (False)
    goal: int = 0  # the goal's number (with the action): on_goal_result names it


@dataclass(frozen=True, eq=False)
class Measured:
    rollouts: Rollouts
    time: RolloutTime | None = None
    settle: Settle | None = None  # the settle phase after T (discrete tasks)
    note: str = ""  # the controller's word on a goal measured but not within its tolerance


@dataclass(frozen=True)
class Fault:
    reason: str
    time: RolloutTime | None = None  # the robot time the execution took until the fault


class RobotSession:
    """The state of one robot (:class:`Phase`) while it runs one rollout.

    :meth:`start`, :meth:`on_joint_state`, :meth:`on_reset_reply`, :meth:`on_goal_result`, :meth:`fail`
    and :meth:`tick` return a list of actions for the caller: ``CallReset()``, ``Send(...)`` (stamp 0:
    now), ``Measured(rollouts)`` or ``Fault(reason)``.
    """

    def __init__(
        self,
        start: np.ndarray,
        times: np.ndarray,
        settings: RobotSettings,
        velocity_max: np.ndarray | None = None,
        acceleration_max: np.ndarray | None = None,
        settle: bool = True,
    ) -> None:
        """velocity_max, acceleration_max: the task's limits (None: none), which a reset trajectory keeps;
        settle: measure a settle phase after T (a discrete movement; a rhythmic one is not meant to stop)."""
        self.start_position = np.asarray(start, dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.settings = settings
        self.velocity_max = (
            settings.reset_velocity if velocity_max is None else np.minimum(settings.reset_velocity, velocity_max)
        )
        self.acceleration_max = acceleration_max
        self.phase = Phase.IDLE
        self.latest: JointSample | None = None  # the robot's latest joint state
        self._latest_wall: float | None = None
        self._progress_wall: float | None = None  # wall time of the last joint state that advanced the movement
        self._deadline = 0.0
        self._plan: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._start_ns = 0
        self._samples: list[JointSample] = []
        self._reset_state: JointSample | None = None  # an exact reset's state, seen since the call
        self._goal = 0  # the number of the latest goal sent
        self._goal_succeeded = False  # the movement's goal (with the action)
        self._measured: tuple[Rollouts, Settle | None] | None = None  # measured, waiting for the goal's result
        self._began_ns: int | None = None  # the robot's clock when this execution began
        self._until_ns: int | None = None  # its latest stamp since (no later than a clock going back)
        self._timing: RolloutTime | None = None  # the measured execution's, waiting for the goal's result
        self.settle = bool(settle)
        dt = float(self.times[0])
        self._dt_ns = int(round(dt * 1e9))
        self._end_ns_rel = int(round(float(self.times[-1]) * 1e9))  # T
        self._grid_end_rel = int(round((float(self.times[-1]) + dt) * 1e9))  # T + Δt
        self._reset_done_ns: int | None = None  # no reset state before this stamp (a reset trajectory's end)
        self._onset_rel: int | None = None  # the arm must have moved by this time after the start
        self._moved = False
        self._settled: tuple[int, bool] | None = None  # (sample index, at rest) of the settled state
        self._goal_note = ""

    @property
    def busy(self) -> bool:
        return self.phase is not Phase.IDLE

    def answering(self, now: float) -> bool:
        """Whether the robot has published a joint state within the last ``joint_state_timeout`` s."""
        return self._latest_wall is not None and now - self._latest_wall <= self.settings.joint_state_timeout

    def _time(self, until_ns: int | None) -> RolloutTime:
        """This execution's robot time up to stamp ``until_ns`` (the movement, once it started)."""
        began = self._began_ns
        if began is None or until_ns is None:
            return RolloutTime(0.0, 0.0)
        if self.phase is Phase.MOVING:
            start = self._start_ns
            return RolloutTime(max(0, min(start, until_ns) - began) * 1e-9, max(0, until_ns - start) * 1e-9)
        return RolloutTime(max(0, until_ns - began) * 1e-9, 0.0)

    def _fault(self, reason: str) -> list:
        spent = self._time(self._until_ns)
        self.phase = Phase.IDLE
        self._samples, self._measured, self._timing = [], None, None
        return [Fault(reason, spent)]

    def fail(self, reason: str) -> list:
        """End the rollout with a fault from outside (a command that could not be given)."""
        return self._fault(reason) if self.busy else []

    def _send(self, stamp_ns: int, times, pos, vel, acc, reset: bool) -> Send:
        self._goal += 1
        return Send(stamp_ns, times, pos, vel, acc, reset=reset, goal=self._goal)

    def start(self, positions: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray, now: float) -> list:
        """Begin one rollout whose planned motion is (N, J) each at the task's step times."""
        if self.busy:
            raise RuntimeError("one rollout at a time")
        self._plan = (positions, velocities, accelerations)
        self._deadline = now + self.settings.reset_timeout
        self._goal_succeeded, self._measured, self._timing, self._goal_note = False, None, None, ""
        self._began_ns = self._until_ns = self.latest.stamp_ns if self.latest is not None else None
        moved = np.max(np.abs(np.asarray(positions) - self.start_position), axis=1) > self.settings.position_tolerance
        # the plan has left the start by t_p: the arm must be seen moving one step later
        self._onset_rel = (
            int(round(float(self.times[int(np.argmax(moved))]) * 1e9)) + self._dt_ns if moved.any() else None
        )
        self._reset_done_ns = None
        if self.settings.exact_reset:
            self.phase = Phase.RESETTING
            self._reset_state = None
            return [CallReset()]
        self.phase = Phase.TO_START
        q = self.latest.positions if self.latest is not None else self.start_position
        times, pos, vel, acc = reset_trajectory(
            q, self.start_position, self.velocity_max, acceleration_max=self.acceleration_max
        )
        self._deadline += float(times[-1])
        if self.latest is not None:  # it cannot be over before the robot's clock has run its length
            self._reset_done_ns = self.latest.stamp_ns + int(round(float(times[-1]) * 1e9))
        return [self._send(0, times, pos, vel, acc, reset=True)]

    def on_reset_reply(self, ok: bool, message: str, now: float) -> list:
        if self.phase is not Phase.RESETTING:
            return []
        if not ok:
            return self._fault(f"the reset service refused: {message}")
        self.phase = Phase.TO_START
        self._deadline = now + self.settings.reset_timeout
        if self._reset_state is not None:  # it came before the reply
            return self._check_at_start(self._reset_state, now)
        return []

    def _at_reset_state(self, s: JointSample) -> bool:
        """At the start (within ``position_tolerance``) and at rest: exactly (q̇ = 0, an exact reset's
        state, as a simulator's reset leaves it) or, after a reset trajectory or a reset service that
        is not exact (``exact_rest`` False: a real robot's homing), within ``velocity_tolerance``."""
        err = float(np.max(np.abs(s.positions - self.start_position)))
        if err > self.settings.position_tolerance:
            return False
        if s.velocities is None:
            return True
        if self.settings.exact_reset and self.settings.exact_rest:
            return not np.any(s.velocities)
        return float(np.max(np.abs(s.velocities))) <= self.settings.velocity_tolerance

    def _check_at_start(self, s: JointSample, now: float) -> list:
        if self._reset_done_ns is not None and s.stamp_ns < self._reset_done_ns - EXACT_NS:
            return []  # a state from before the reset trajectory could have ended (the arm was there already)
        if not self._at_reset_state(s):
            return []
        self.phase = Phase.MOVING
        self._progress_wall = now  # the movement's joint states are timed from here
        self._start_ns = s.stamp_ns + int(round(self.settings.start_delay * 1e9))
        self._samples = [s]
        self._moved, self._settled = False, None
        pos, vel, acc = self._plan
        return [self._send(self._start_ns, self.times, pos, vel, acc, reset=False)]

    def on_joint_state(self, sample: JointSample, now: float) -> list:
        self.latest, self._latest_wall = sample, now
        if self.busy:
            if self._began_ns is None:
                self._began_ns = sample.stamp_ns
            if self._until_ns is None or sample.stamp_ns > self._until_ns:
                self._until_ns = sample.stamp_ns
        if self.phase is Phase.RESETTING:
            if self._at_reset_state(sample):
                self._reset_state = sample
            return []
        if self.phase is Phase.TO_START:
            return self._check_at_start(sample, now)
        if self.phase is not Phase.MOVING or self._measured is not None:
            return []
        last = self._samples[-1].stamp_ns
        if sample.stamp_ns < last:
            if last > self._start_ns:  # the movement had begun: the robot was restarted
                return self._fault(
                    f"movement cut short: the robot's clock went back from {last} to {sample.stamp_ns} ns (restarted?)"
                )
            return []  # a state from before the start, late (a reply can overtake it)
        if sample.stamp_ns == last:
            return []  # a repeated state (an idle simulated arm)
        previous = self._samples[-1]
        self._samples.append(sample)
        self._progress_wall = now
        rel = sample.stamp_ns - self._start_ns
        if not self._moved and self._onset_rel is not None and rel >= 0:
            if self._moving(sample, previous):
                self._moved = True
            elif rel > self._onset_rel + EXACT_NS:
                return self._fault(
                    f"the movement started late: the arm was still at rest at the start {rel * 1e-9:.3f} s after "
                    f"the trajectory's stamp, more than a step (Δt = {self._dt_ns * 1e-9:g} s) after the plan "
                    f"left it (the trajectory reached the controller after its stamp, which then joined it "
                    f"mid-way)"
                )
        if self.settle and self._settled is None and rel >= self._end_ns_rel - EXACT_NS:
            if self._at_rest(sample, previous):
                self._settled = (len(self._samples) - 1, True)
            elif rel >= self._end_ns_rel + int(round(self.settings.settle_time * 1e9)) - EXACT_NS:
                self._settled = (len(self._samples) - 1, False)
        if rel < self._grid_end_rel - EXACT_NS or (self.settle and self._settled is None):
            return []
        return self._finish(sample, now)

    def _velocity(self, sample: JointSample, previous: JointSample) -> np.ndarray:
        if sample.velocities is not None:
            return sample.velocities
        return (sample.positions - previous.positions) / max(1e-9, (sample.stamp_ns - previous.stamp_ns) * 1e-9)

    def _at_rest(self, sample: JointSample, previous: JointSample) -> bool:
        """Every task joint's |q̇| within ``velocity_tolerance`` (by differences without velocities)."""
        return float(np.max(np.abs(self._velocity(sample, previous)))) <= self.settings.velocity_tolerance

    def _moving(self, sample: JointSample, previous: JointSample) -> bool:
        """Away from the state at the start (beyond ``position_tolerance``) or not at rest."""
        ref = self._samples[0].positions
        away = float(np.max(np.abs(sample.positions - ref))) > self.settings.position_tolerance
        return away or not self._at_rest(sample, previous)

    def _finish(self, sample: JointSample, now: float) -> list:
        """The movement's joint states are in (and its settle phase): measure it."""
        samples, self._samples = self._samples, []
        try:
            stamps = np.array([x.stamp_ns for x in samples], dtype=np.int64)
            q = np.array([x.positions for x in samples])
            v = None if samples[0].velocities is None else np.array([x.velocities for x in samples])
            k = int(np.searchsorted(stamps, self._start_ns + self._grid_end_rel - EXACT_NS))  # the state at T + Δt
            measured = measured_rollout(
                stamps[: k + 1], q[: k + 1], None if v is None else v[: k + 1], self._start_ns, self.times
            )
            settle = None
            if self.settle:
                index, rest = self._settled if self._settled is not None else (len(samples) - 1, False)
                settle = measured_settle(stamps, q, v, self._start_ns, self.times, index, rest)
        except MeasurementError as exc:
            return self._fault(f"movement not measured: {exc}")
        timing = self._time(sample.stamp_ns)
        if self.settings.action and not self._goal_succeeded:
            self._measured, self._timing = (measured, settle), timing  # the controller's result decides
            wait = self.settings.reset_timeout
            if self.settings.goal_time > 0:
                wait = max(wait, self.settings.goal_time + self.settings.joint_state_timeout)
            self._deadline = now + wait
            return []
        self.phase = Phase.IDLE
        return [Measured(measured, timing, settle, self._goal_note)]

    def _rejection_hint(self) -> str:
        """Why a joint_trajectory_controller may have rejected the movement: since Jazzy it refuses a
        trajectory whose last point has |q̇| > float32's epsilon unless its parameter
        ``allow_nonzero_velocity_at_trajectory_end`` is true (ros2_controllers #834)."""
        if self.phase is not Phase.MOVING or self._plan is None:
            return ""
        end = np.abs(np.asarray(self._plan[1])[-1])
        if not np.any(end > NONZERO_END_VELOCITY):
            return ""
        return (
            f" (the movement ends moving, max |q̇| {float(end.max()):.3g} at its last point: a Jazzy "
            "joint_trajectory_controller rejects such a trajectory unless its parameter "
            "allow_nonzero_velocity_at_trajectory_end is true)"
        )

    def on_goal_result(self, goal: int, accepted: bool, succeeded: bool, text: str, now: float, code: str = "") -> list:
        """The end of goal number ``goal``: rejected (``accepted`` False), succeeded, or aborted (``text``:
        the controller's error; ``code`` its name).  A movement's goal aborted with GOAL_TOLERANCE_VIOLATED
        (the arm not within the goal's tolerances by the end + goal_time_tolerance) is measured all the
        same: where the arm came to rest is its cost (the terminal terms), not a fault."""
        if goal != self._goal or self.phase in (Phase.IDLE, Phase.RESETTING):
            return []  # an earlier goal's (e.g. a reset preempted by the movement)
        what = "movement" if self.phase is Phase.MOVING else "reset trajectory"
        if not accepted:
            return self._fault(f"the controller rejected the {what}: {text}{self._rejection_hint()}")
        missed = self.phase is Phase.MOVING and code == "GOAL_TOLERANCE_VIOLATED"
        if not succeeded and not missed:
            return self._fault(f"the controller aborted the {what}: {text}")
        if self.phase is not Phase.MOVING:
            return []  # the reset trajectory's end: the joint states say when the robot is at the start
        self._goal_succeeded = True
        if missed:
            self._goal_note = f"the controller aborted the movement's goal: {text}; measured as it is"
        if self._measured is not None:
            (measured, settle), self._measured = self._measured, None
            self.phase = Phase.IDLE
            return [Measured(measured, self._timing, settle, self._goal_note)]
        return []

    def tick(self, now: float) -> list:
        """Timeouts (wall time ``now``)."""
        if not self.busy:
            return []
        if self._measured is not None:  # waiting for the controller's result
            if now > self._deadline:
                wait = self.settings.reset_timeout
                if self.settings.goal_time > 0:
                    wait = max(wait, self.settings.goal_time + self.settings.joint_state_timeout)
                hint = (
                    "" if self.settings.goal_time > 0 else " (goal_time_tolerance 0: the controller may wait forever)"
                )
                return self._fault(f"movement measured, but the controller gave no result within {wait:g} s{hint}")
            return []
        if (
            self.phase is Phase.MOVING
            and self.settle
            and self._settled is None
            and len(self._samples) > 1
            and self._samples[-1].stamp_ns - self._start_ns >= self._grid_end_rel - EXACT_NS
            and now - self._progress_wall > self.settings.joint_state_timeout
            and self.answering(now)
        ):  # the robot's clock stands still after T (an idle simulated arm): settled where it is
            last = self._samples[-1]
            self._settled = (len(self._samples) - 1, self._at_rest(last, self._samples[-2]))
            return self._finish(last, now)
        seen = self._progress_wall if self.phase is Phase.MOVING else self._latest_wall
        if seen is None or now - seen > self.settings.joint_state_timeout:
            what = "movement cut short" if self.phase is Phase.MOVING else "reset"
            return self._fault(
                f"{what}: no JointState on {self.settings.joint_states_topic} for "
                f"{self.settings.joint_state_timeout:g} s"
            )
        if self.phase in (Phase.RESETTING, Phase.TO_START) and now > self._deadline:
            s = self.latest
            err = float(np.max(np.abs(s.positions - self.start_position)))
            rest = ""
            if s.velocities is not None:
                exact = self.settings.exact_reset and self.settings.exact_rest
                allowed = "0 exactly (reset_service_rest exact)" if exact else f"{self.settings.velocity_tolerance:g}"
                rest = f"; speed {float(np.max(np.abs(s.velocities))):.4g}, allowed {allowed}"
            return self._fault(
                f"the robot did not reach the start within the reset timeout "
                f"(position error {err:.4g}, tolerance {self.settings.position_tolerance:g}{rest})"
            )
        return []
