"""A FollowJointTrajectory goal as ros2_controllers' joint_trajectory_controller judges it (pure:
numpy, no ROS): accept or reject, the tolerances in force, and when and why the goal ends.

* accept/reject (:func:`check_goal`): joint names that are not the arm's, or repeated, or none
  (``INVALID_JOINTS``); no points (``INVALID_GOAL``); a start stamp (≠ 0) so far in the past that the
  whole trajectory ends before now (``OLD_HEADER_TIMESTAMP``); a tolerance for a joint that is not
  the goal's or below −1 (``INVALID_GOAL``).  A rejected goal gets no result: the reason is the
  server's log line.
* tolerances (:func:`goal_tolerances`): per joint (position, velocity); the goal's value where it
  gives one (> 0), none where it gives −1 (within float32's epsilon, as the controller compares), the
  server's default where it gives 0 or nothing.  The goal tolerance's velocity defaults to the
  stopped-velocity tolerance.  Accelerations are not measured, so acceleration tolerances are
  accepted and not checked.
* following (:class:`GoalTracker`): a joint is within a tolerance tol > 0 when |e| ≤ tol (0: not
  checked).  Before the last point, a joint whose error e = desired − actual leaves its path
  tolerance aborts the goal (``PATH_TOLERANCE_VIOLATED``; the path tolerance is also checked at the
  goal's first check, should that be at or after the last point); from the last point's time on, the
  goal tolerance is checked instead: the goal succeeds on the first check at which every joint is
  within its goal tolerance of the last point, and aborts (``GOAL_TOLERANCE_VIOLATED``) at the first
  check more than ``goal_time_tolerance`` after the end at which it is not (0: no limit; times in
  whole ns, the action's Duration).

Error codes and their names are the action's (pi2_msgs_py.trajectory_action.ERROR_CODES).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pi2_msgs_py.trajectory_action import ERROR_CODES, JointToleranceSpec

__all__ = [
    "ERROR_CODES",
    "GoalRejected",
    "JointToleranceSpec",
    "Tolerances",
    "Outcome",
    "check_goal",
    "goal_tolerances",
    "GoalTracker",
]

PREEMPTED = "Current goal cancelled due to new incoming action."
_ERASE_EPS = float(np.finfo(np.float32).eps)  # a tolerance within this of −1 is −1 (the controller's test)


def _is_erase(value: float) -> bool:
    return abs(value + 1.0) < _ERASE_EPS


class GoalRejected(ValueError):
    """A goal the controller does not take; ``code`` is the error code that says why."""

    def __init__(self, code: str, reason: str) -> None:
        super().__init__(reason)
        self.code = code


@dataclass(frozen=True, eq=False)
class Tolerances:
    """Per goal joint (J, 2): columns position, velocity; 0 = not checked.  ``goal_time`` s (0: no limit)."""

    path: np.ndarray
    goal: np.ndarray
    goal_time: float


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: ``code`` (a key of :data:`ERROR_CODES`) and the error string."""

    code: str
    text: str

    @property
    def succeeded(self) -> bool:
        return self.code == "SUCCESSFUL"


def check_goal(
    arm_joints: Sequence[str],
    joint_names: Sequence[str],
    times: np.ndarray,
    stamp_ns: int,
    now_ns: int,
    tolerances: Sequence[JointToleranceSpec] = (),
) -> None:
    """Raise :class:`GoalRejected` for a goal the controller does not accept (see the module)."""
    names = list(joint_names)
    unknown = [n for n in names if n not in arm_joints]
    if not names or unknown or len(set(names)) != len(names):
        raise GoalRejected(
            "INVALID_JOINTS",
            f"joint names {names}: each must be one of the controller's joints {', '.join(arm_joints)}, once",
        )
    if len(times) == 0:
        raise GoalRejected("INVALID_GOAL", "empty trajectory: no points")
    if stamp_ns != 0 and stamp_ns + int(round(float(times[-1]) * 1e9)) < now_ns:
        raise GoalRejected(
            "OLD_HEADER_TIMESTAMP",
            f"trajectory starts at {stamp_ns * 1e-9:.6f} s and ends at "
            f"{stamp_ns * 1e-9 + float(times[-1]):.6f} s, before now ({now_ns * 1e-9:.6f} s)",
        )
    for tol in tolerances:
        if tol.name not in names:
            raise GoalRejected("INVALID_GOAL", f"tolerance for joint {tol.name!r}, which is not in the goal {names}")
        for what in ("position", "velocity", "acceleration"):
            if getattr(tol, what) < -1.0 and not _is_erase(getattr(tol, what)):
                raise GoalRejected(
                    "INVALID_GOAL", f"{what} tolerance {getattr(tol, what)} of joint {tol.name!r} is below -1"
                )


def _merged(default: np.ndarray, joint_names: Sequence[str], given: Sequence[JointToleranceSpec]) -> np.ndarray:
    out = default.copy()
    for tol in given:
        j = list(joint_names).index(tol.name)
        for col, value in enumerate((tol.position, tol.velocity)):
            if value > 0:
                out[j, col] = value
            elif _is_erase(value):
                out[j, col] = 0.0
    return out


def goal_tolerances(
    joint_names: Sequence[str],
    path: Sequence[JointToleranceSpec],
    goal: Sequence[JointToleranceSpec],
    goal_time: float,
    *,
    default_path: float = 0.0,
    default_goal: float = 0.0,
    stopped_velocity: float = 0.01,
    default_goal_time: float = 0.0,
) -> Tolerances:
    """The tolerances in force for a goal on ``joint_names`` (the server's defaults under the goal's)."""
    J = len(joint_names)
    path_default = np.column_stack([np.full(J, default_path), np.zeros(J)])
    goal_default = np.column_stack([np.full(J, default_goal), np.full(J, stopped_velocity)])
    return Tolerances(
        path=_merged(path_default, joint_names, path),
        goal=_merged(goal_default, joint_names, goal),
        goal_time=float(goal_time) if goal_time > 0 else 0.0 if _is_erase(goal_time) else float(default_goal_time),
    )


def _violations(error: np.ndarray, tol: np.ndarray, joint_names: Sequence[str]) -> list[str]:
    """error, tol: (J, 2) position, velocity; the violated ones as text."""
    bad = (tol > 0) & (np.abs(error) > tol)
    out = []
    for j, col in zip(*np.nonzero(bad)):
        what = ("position", "velocity")[col]
        out.append(f"joint {joint_names[j]} {what} error {error[j, col]:.6g} beyond tolerance {tol[j, col]:g}")
    return out


class GoalTracker:
    """One accepted goal on the arm's step grid: ``check`` at each step the arm reports on.

    start_step, end_step: the steps of the trajectory's start and of its last point; h: s per step;
    final: (J,) the last point's positions.
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        tolerances: Tolerances,
        start_step: int,
        end_step: int,
        h: float,
        final: np.ndarray,
    ) -> None:
        self.joint_names = list(joint_names)
        self.tolerances = tolerances
        self.start_step, self.end_step, self.h = int(start_step), int(end_step), float(h)
        self.final = np.asarray(final, dtype=float)
        self.outcome: Outcome | None = None
        self._h_ns = int(round(self.h * 1e9))
        self._goal_time_ns = int(round(tolerances.goal_time * 1e9))
        self._checked = False  # a check at or after the start happened (the controller's "first sample")

    def check(
        self, step: int, desired: tuple[np.ndarray, np.ndarray], actual: tuple[np.ndarray, np.ndarray]
    ) -> Outcome | None:
        """The goal's outcome once it has one (then always the same), else None.

        desired, actual: (q, q̇) of the goal's joints at ``step``.
        """
        if self.outcome is not None or step < self.start_step:
            return self.outcome
        q, v = (np.asarray(x, dtype=float) for x in actual)
        first, self._checked = not self._checked, True
        if step < self.end_step or first:
            error = np.column_stack([desired[0] - q, desired[1] - v])
            bad = _violations(error, self.tolerances.path, self.joint_names)
            if bad:
                self.outcome = Outcome(
                    "PATH_TOLERANCE_VIOLATED",
                    f"Aborted due to path tolerance violation at {(step - self.start_step) * self.h:.3f} s: "
                    + "; ".join(bad),
                )
            if step < self.end_step or self.outcome is not None:
                return self.outcome
        error = np.column_stack([self.final - q, -v])
        bad = _violations(error, self.tolerances.goal, self.joint_names)
        if not bad:
            self.outcome = Outcome("SUCCESSFUL", "Goal successfully reached!")
            return self.outcome
        late_ns = (step - self.end_step) * self._h_ns
        late = late_ns * 1e-9
        if self.tolerances.goal_time > 0 and late_ns > self._goal_time_ns:
            self.outcome = Outcome(
                "GOAL_TOLERANCE_VIOLATED",
                f"Aborted due to goal tolerance violation {late:.3f} s after the end "
                f"(goal_time_tolerance {self.tolerances.goal_time:g} s): " + "; ".join(bad),
            )
        return self.outcome

    def end(self, code: str, text: str) -> Outcome:
        """End the goal from outside (preempted, cancelled, reset)."""
        if self.outcome is None:
            self.outcome = Outcome(code, text)
        return self.outcome
