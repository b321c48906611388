"""One rollout at a time on one robot: the robot executor's protocol, without ROS (time passed in).

Per rollout: reset → at the start and at rest → move → measured.

* reset: with an exact reset (a simulator's service) the executor calls it (when the reply ends with
  ``stamp_ns=<n>``, the time of the reset state, the movement starts from there at once); otherwise it sends a
  smooth reset trajectory (:mod:`.reset_trajectory`) from where the robot is.  Either way it then
  waits for a joint state within ``position_tolerance`` of the start and ``velocity_tolerance`` of
  rest (a robot that does not get there within ``reset_timeout`` is a fault);
* move: the rollout's trajectory is sent with header.stamp = that joint state's stamp +
  ``start_delay`` (the robot's clock, so the start is known exactly and lies on a simulated arm's
  step grid), and every joint state is kept until one lies a step past the movement's end;
* measured: :func:`.measured_motion.measured_rollout` gives the motion on the task's step times.

Faults end the rollout with no measurement (never a half-measured cost): no joint state for
``joint_state_timeout`` s of wall time (the message names the topic; while moving, none that
advances the movement), the start not reached, a movement cut short (stamps going back once it
began: the robot was restarted; or the timeout mid-movement).
The caller re-executes the rollout or gives it up, so that the coordinator hands it to another
robot.

:meth:`RobotSession.start`, :meth:`on_joint_state`, :meth:`on_reset_reply` and :meth:`tick`
return a list of actions for the node: ``CallReset()``, ``Send(stamp_ns, times, positions,
velocities, accelerations)`` (stamp 0: now), ``Measured(rollouts)`` or ``Fault(reason)``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .measured_motion import MeasurementError, measured_rollout
from .reset_trajectory import reset_trajectory
from .transformation_system import Rollouts

__all__ = ["RobotSettings", "RobotSession", "JointSample", "CallReset", "Send", "Measured", "Fault"]


@dataclass(frozen=True)
class RobotSettings:
    joint_states_topic: str = "joint_states"
    exact_reset: bool = True
    position_tolerance: float = 0.01
    velocity_tolerance: float = 0.01
    joint_state_timeout: float = 2.0
    reset_timeout: float = 10.0
    start_delay: float = 0.0
    reset_velocity: float = 0.5


@dataclass(frozen=True)
class JointSample:
    """One joint state of the task's joints (task order): robot clock stamp, q (J), q̇ (J) or None."""

    stamp_ns: int
    positions: np.ndarray
    velocities: np.ndarray | None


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


@dataclass(frozen=True, eq=False)
class Measured:
    rollouts: Rollouts


@dataclass(frozen=True)
class Fault:
    reason: str


class RobotSession:
    """The state of one robot: ``idle``, ``resetting`` (waiting for the reset's reply), ``to_start``
    (waiting to be at the start and at rest), ``moving``."""

    def __init__(
        self,
        start: np.ndarray,
        times: np.ndarray,
        settings: RobotSettings,
        velocity_max: np.ndarray | None = None,
        acceleration_max: np.ndarray | None = None,
    ) -> None:
        """velocity_max, acceleration_max: the task's limits (None: none), which a reset trajectory keeps."""
        self.start_position = np.asarray(start, dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.settings = settings
        self.velocity_max = (
            settings.reset_velocity if velocity_max is None else np.minimum(settings.reset_velocity, velocity_max)
        )
        self.acceleration_max = acceleration_max
        self.phase = "idle"
        self.latest: JointSample | None = None
        self._latest_wall: float | None = None
        self._progress_wall: float | None = None  # wall time of the last joint state that advanced the movement
        self._deadline = 0.0
        self._plan: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._start_ns = 0
        self._samples: list[JointSample] = []

    @property
    def busy(self) -> bool:
        return self.phase != "idle"

    def _fault(self, reason: str) -> list:
        self.phase = "idle"
        self._samples = []
        return [Fault(reason)]

    def start(self, positions: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray, now: float) -> list:
        """Begin one rollout whose planned motion is (N, J) each at the task's step times."""
        if self.busy:
            raise RuntimeError("one rollout at a time")
        self._plan = (positions, velocities, accelerations)
        self._deadline = now + self.settings.reset_timeout
        if self.settings.exact_reset:
            self.phase = "resetting"
            return [CallReset()]
        self.phase = "to_start"
        q = self.latest.positions if self.latest is not None else self.start_position
        times, pos, vel, acc = reset_trajectory(
            q, self.start_position, self.velocity_max, acceleration_max=self.acceleration_max
        )
        self._deadline += float(times[-1])
        return [Send(0, times, pos, vel, acc, reset=True)]

    def on_reset_reply(self, ok: bool, message: str, now: float) -> list:
        if self.phase != "resetting":
            return []
        if not ok:
            return self._fault(f"the reset service refused: {message}")
        stamp = re.search(r"stamp_ns=(\d+)\s*$", message)
        if stamp:  # the service says when the robot was at the start, at rest: start from there at once
            self.latest = JointSample(
                int(stamp.group(1)), self.start_position.copy(), np.zeros_like(self.start_position)
            )
            return self._check_at_start(now)
        self.phase = "to_start"  # judged on joint states that come after the reply: an earlier one may
        self._deadline = now + self.settings.reset_timeout  # be of before the reset, on an older stamp
        return []

    def _check_at_start(self, now: float) -> list:
        s = self.latest
        err = float(np.max(np.abs(s.positions - self.start_position)))
        speed = float(np.max(np.abs(s.velocities))) if s.velocities is not None else 0.0
        if err > self.settings.position_tolerance or speed > self.settings.velocity_tolerance:
            return []
        self.phase = "moving"
        self._progress_wall = now  # the movement's joint states are timed from here
        self._start_ns = s.stamp_ns + int(round(self.settings.start_delay * 1e9))
        self._samples = [s]
        pos, vel, acc = self._plan
        return [Send(self._start_ns, self.times, pos, vel, acc, reset=False)]

    def on_joint_state(self, sample: JointSample, now: float) -> list:
        self.latest, self._latest_wall = sample, now
        if self.phase == "to_start":
            return self._check_at_start(now)
        if self.phase != "moving":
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
        self._samples.append(sample)
        self._progress_wall = now
        end_ns = self._start_ns + int(round((self.times[-1] + self.times[0]) * 1e9))
        if sample.stamp_ns < end_ns - 1000:
            return []
        samples, self._samples = self._samples, []
        self.phase = "idle"
        try:
            stamps = np.array([x.stamp_ns for x in samples], dtype=np.int64)
            q = np.array([x.positions for x in samples])
            v = None if samples[0].velocities is None else np.array([x.velocities for x in samples])
            return [Measured(measured_rollout(stamps, q, v, self._start_ns, self.times))]
        except MeasurementError as exc:
            return [Fault(f"movement not measured: {exc}")]

    def tick(self, now: float) -> list:
        """Timeouts (wall time ``now``)."""
        if not self.busy:
            return []
        seen = self._latest_wall
        if self.phase == "moving":
            seen = self._progress_wall
        if seen is None or now - seen > self.settings.joint_state_timeout:
            what = {"moving": "movement cut short", "resetting": "reset", "to_start": "reset"}[self.phase]
            return self._fault(
                f"{what}: no JointState on {self.settings.joint_states_topic} for "
                f"{self.settings.joint_state_timeout:g} s"
            )
        if self.phase in ("resetting", "to_start") and now > self._deadline:
            s = self.latest
            err = float(np.max(np.abs(s.positions - self.start_position)))
            return self._fault(
                f"the robot did not reach the start within the reset timeout "
                f"(position error {err:.4g}, tolerance {self.settings.position_tolerance:g})"
            )
        return []
