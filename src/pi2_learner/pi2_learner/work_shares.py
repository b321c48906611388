"""Who computes how many rollouts: weighted factoring over the executors that ask for work.

An iteration's K rollouts are handed out on demand: an executor that says it is free gets a
share of the ``left`` rollouts not handed out yet,

    n_e = ⌈left · r_e / (2 Σ_f r_f)⌉        (all ``left`` when it is the only executor),

where r_e is executor e's measured throughput (rollouts per second, from the moment it was given
work to the moment it said it was free again, smoothed over its shares) and the sum runs over the
executors active in this or the previous iteration, an executor not measured yet counting as the
mean of the measured ones.  Halving each round (factoring: Hummel, Schonberg and Flynn 1992; weighted factoring:
Hummel et al. 1996) keeps the shares
large while much is left and small at the end, so that all executors finish close together; the
weights give a faster executor proportionally more.  No ROS here: the coordinator node feeds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ExecutorStats", "WorkShares"]


@dataclass
class ExecutorStats:
    """What is known of one executor: its throughput ``rate`` (rollouts/s, None until measured),
    the rollouts it holds since ``busy_since``, the last iteration it asked for work in, how
    many rollouts it was given in all, and how many it finished (``done``) between its first share
    (``first_given``) and its last report of being free (``last_free``)."""

    rate: float | None = None
    busy_since: float | None = None
    pending: int = 0
    last_iteration: int = -1
    total: int = 0
    done: int = 0
    first_given: float | None = None
    last_free: float | None = None

    @property
    def throughput(self) -> float | None:
        """Rollouts per second over the run: ``done`` / (``last_free`` − ``first_given``) (None before any)."""
        if not self.done or self.first_given is None or self.last_free is None or self.last_free <= self.first_given:
            return None
        return self.done / (self.last_free - self.first_given)


class WorkShares:
    """The bookkeeping of the shares; times are seconds of any monotonic clock.

    ``smoothing`` is the weight of a new throughput measurement against the old estimate.
    """

    def __init__(self, *, smoothing: float = 0.5) -> None:
        if not 0.0 < smoothing <= 1.0:
            raise ValueError(f"smoothing must be in (0, 1], got {smoothing}")
        self.smoothing = smoothing
        self.executors: dict[str, ExecutorStats] = {}

    def _stats(self, executor: str) -> ExecutorStats:
        return self.executors.setdefault(executor, ExecutorStats())

    def ready(self, executor: str, *, iteration: int, now: float) -> None:
        """``executor`` is free in ``iteration``: everything it was given is done (measure it)."""
        st = self._stats(executor)
        st.last_iteration = max(st.last_iteration, iteration)
        if st.pending and st.busy_since is not None and now > st.busy_since:
            sample = st.pending / (now - st.busy_since)
            st.rate = sample if st.rate is None else (1 - self.smoothing) * st.rate + self.smoothing * sample
        if st.pending:
            st.done, st.last_free = st.done + st.pending, now
        st.pending, st.busy_since = 0, None

    def share(self, executor: str, *, left: int, iteration: int, n_connected: int = 1) -> int:
        """How many of the ``left`` rollouts to give ``executor`` now (1..left; 0 if none left).

        ``n_connected`` is how many executors the transport sees (some may not have asked yet).
        """
        if left <= 0:
            return 0
        active = {e: st for e, st in self.executors.items() if st.last_iteration >= iteration - 1}
        active.setdefault(executor, self._stats(executor))
        n = max(n_connected, len(active))
        if n <= 1:
            return left
        known = [st.rate for st in active.values() if st.rate is not None]
        default = sum(known) / len(known) if known else 1.0
        weights = {e: (st.rate if st.rate is not None else default) for e, st in active.items()}
        total = sum(weights.values()) + default * (n - len(active))
        return max(1, min(left, math.ceil(left * weights[executor] / (2 * total))))

    def assigned(self, executor: str, n: int, *, now: float) -> None:
        """``executor`` was given ``n`` more rollouts."""
        st = self._stats(executor)
        if st.busy_since is None:
            st.busy_since = now
        if st.first_given is None:
            st.first_given = now
        st.pending += n
        st.total += n

    def totals(self) -> dict[str, int]:
        """Rollouts given to each executor so far."""
        return {e: st.total for e, st in self.executors.items()}
