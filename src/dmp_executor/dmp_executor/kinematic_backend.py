"""The executor's in-process back end (:class:`~.executor_protocol.Backend`): a rollout's cost is that of
its DMP's integration (the task's ``evaluate``), computed at once; and the guard both back ends cost
through (:class:`CostGuard`: a cost that raises costs those rollouts nothing, not the executor).
No ROS here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np

from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import IterationSamples

from .executor_protocol import Computed, Drop

__all__ = ["CostGuard", "KinematicBackend", "ranges"]


class CostGuard:
    """``guard(compute, msg, indices)``: ``compute()``, or None after one error line naming the cost
    (through ``log_error``) when it raises: those rollouts get no cost (the coordinator hands them out
    again after retry_timeout, and fails the run when no cost came for stall_timeout); the executor
    goes on with its next share.  ``failures`` counts the calls that raised."""

    def __init__(self, cost_name: str, log_error: Callable[[str], None]) -> None:
        self.cost_name, self.log_error = cost_name, log_error
        self.failures = 0

    def __call__(self, compute: Callable, msg: IterationSamples, indices: list[int]):
        try:
            return compute()
        except Exception as exc:  # noqa: BLE001 - a plug-in's bug must not kill the executor
            self.failures += 1
            self.log_error(
                f"cost {self.cost_name!r} raised {type(exc).__name__}: {exc} while costing rollout(s) "
                f"{ranges(indices)} of {msg.run}/{msg.iteration}; no cost for them "
                f"({self.failures} failure(s) so far)"
            )
            return None


class KinematicBackend:
    """Costs each share at once with the task's DMP; ``latency`` > 0 (a slow robot, simulated): each
    rollout after ``latency`` s (``sleep``), reported when it is done, so that the coordinator sees
    progress and does not ask again too early."""

    ready = True
    busy = False

    def __init__(self, task, guard: CostGuard, latency: float = 0.0, sleep: Callable[[float], None] = time.sleep):
        self.task, self.guard, self.latency, self.sleep = task, guard, latency, sleep

    def execute(self, msg: IterationSamples, indices: list[int], now: float) -> Iterator:
        """The share's :class:`Computed` (or a :class:`Drop`), each as it is done."""
        if self.latency <= 0:
            yield from self._compute(msg, indices)
            return
        for k in indices:
            self.sleep(self.latency)
            yield from self._compute(msg, [k])

    def _compute(self, msg: IterationSamples, indices: list[int]) -> list:
        samples = msg.samples[indices]
        with np.errstate(over="ignore", invalid="ignore"):
            out = self.guard(lambda: self.task.evaluate(samples), msg, indices)
        if out is None:
            return []
        rollouts, costs = out
        if not np.all(np.isfinite(costs)):  # θ so large that a cost overflows: never part of an update
            return [Drop(t.ROLLOUTS.name, "non-finite costs", f"{msg.run}/{msg.iteration}")]
        return [Computed(msg, indices, rollouts, costs)]


def ranges(indices: list[int]) -> str:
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
