"""Robot time: the seconds a run's rollouts took on its robots, summed from the robot executors'
``robot_time`` rows (pure; the learner node and the analysis both sum them here).

A row is one execution of rollout k of iteration i on one robot: its reset and its movement, in
seconds of that robot's clock (joint_states stamps; a simulated arm's simulated time).  A rollout
executed again after a fault has several rows (the robot spent that time too); a rollout never sent
(beyond the joint limits) and the runs of a kinematic executor have none.

:meth:`RobotTimeLedger.at` u is the robot time of the rollouts :func:`~.convergence.rollouts_at`
counts until the noiseless cost c_u is known: every execution of iterations 0 … u−1 and those of
iteration u's rollout 0 (θ_u itself).  Each iteration's rows are summed with ``math.fsum``
(correctly rounded, so the order in which rows of several robots arrive does not matter), the
iterations one after the other.

Several robots: each has its own clock (a simulated arm's stands still while it waits), so their
spans cannot be set end to end; :attr:`RobotTimeLedger.by_robot` gives each robot's sum, and the
wall time of robots working in parallel is about the largest of them, not the total.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["RobotTimeLedger"]


class RobotTimeLedger:
    """The robot time of one run, by iteration (all rollouts, and rollout 0) and by robot."""

    def __init__(self) -> None:
        self._all: dict[int, list[float]] = {}  # iteration -> seconds of every execution
        self._first: dict[int, list[float]] = {}  # iteration -> seconds of rollout 0's executions
        self._robots: dict[str, list[float]] = {}
        self.executions = 0

    def add(self, iteration: int, rollout: int, seconds: float, robot: str = "") -> None:
        """One execution of ``rollout`` of ``iteration`` that took ``seconds`` (≥ 0, finite) on ``robot``."""
        seconds = float(seconds)
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"robot time must be a finite number of seconds >= 0, got {seconds}")
        it = int(iteration)
        self._all.setdefault(it, []).append(seconds)
        if int(rollout) == 0:
            self._first.setdefault(it, []).append(seconds)
        self._robots.setdefault(str(robot), []).append(seconds)
        self.executions += 1

    def __bool__(self) -> bool:
        return self.executions > 0

    def executions_in(self, iteration: int) -> int:
        """Executions reported for ``iteration`` so far."""
        return len(self._all.get(int(iteration), ()))

    def _iteration(self, it: int) -> float:
        return math.fsum(self._all.get(it, ()))

    @property
    def total(self) -> float:
        """Seconds of robot time over all robots and executions."""
        return float(sum(self._iteration(i) for i in sorted(self._all)))

    @property
    def by_robot(self) -> dict[str, float]:
        """Each robot's (executor id's) seconds, by id."""
        return {k: math.fsum(v) for k, v in sorted(self._robots.items())}

    def curve(self, n_costs: int) -> list[float]:
        """:meth:`at` of u = 0 … n_costs − 1."""
        out, before = [], 0.0
        for u in range(int(n_costs)):
            out.append(before + math.fsum(self._first.get(u, ())))
            before += self._iteration(u)
        return out

    def not_sent(self, n_costs: int) -> list[int]:
        """The updates u < n_costs whose noiseless rollout (rollout 0 of iteration u) has no execution
        (beyond the joint limits, not sent), so its cost is not a measurement; an execution of 0 s is one."""
        return [u for u in range(int(n_costs)) if u not in self._first]

    def at(self, update: int | None) -> float | None:
        """Robot seconds until c_u is known (see the module docstring); None stays None."""
        return None if update is None else self.curve(int(update) + 1)[-1]

    # -- checkpoints ------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """JSON-able: per iteration [all, rollout 0] sums (rollout 0's None without an execution), per
        robot sums, the executions counted."""
        return {
            "iterations": {
                str(i): [self._iteration(i), math.fsum(self._first[i]) if i in self._first else None]
                for i in sorted(self._all)
            },
            "robots": self.by_robot,
            "executions": self.executions,
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> RobotTimeLedger:
        ledger = cls()
        for key, (every, first) in state.get("iterations", {}).items():
            ledger._all[int(key)] = [float(every)]
            if first is not None:  # None: rollout 0 of that iteration has no execution
                ledger._first[int(key)] = [float(first)]
        ledger._robots = {str(k): [float(v)] for k, v in state.get("robots", {}).items()}
        ledger.executions = int(state.get("executions", 0))
        return ledger
