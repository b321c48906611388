"""Which messages a recorder keeps when several runs share one ROS domain: pure bookkeeping.

A recorder records one run.  Its id is given (``run_id``), or else it is the first run heard of
on a message that starts a run (``adopt``: the learner's ``rollouts`` or a ``run_status`` that is
not the end of a run), never a latched leftover of an earlier run.  Until the run is known,
messages wait (at most :data:`PENDING` of them) and are then kept or counted; a message without a
run id (malformed) is kept as it came.  Messages of other runs are counted by run, not recorded;
``new_other`` names a run the first time it is seen (for one log line per run, not one per message).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

__all__ = ["PENDING", "RunFilter"]

PENDING = 10_000


class RunFilter:
    def __init__(self, run_id: str = "", *, pending: int = PENDING) -> None:
        self.run_id = run_id
        self.others: Counter[str] = Counter()
        self.new_other: str | None = None
        self._pending: list[tuple[str | None, Any]] = []
        self._limit = pending

    def offer(self, run: str | None, item: Any, *, adopt: bool = False) -> list[Any]:
        """The items to record now, in order, given a message ``item`` of run ``run`` (None: none)."""
        if not self.run_id:
            if run is not None and adopt:
                self.run_id = run
                pending, self._pending = self._pending, []
                return [i for r, i in pending if self._keep(r)] + [item]
            if len(self._pending) < self._limit:
                self._pending.append((run, item))
                return []
            return [item]  # full: recorded as it comes
        return [item] if self._keep(run) else []

    def flush(self) -> list[Any]:
        """What still waits (the run never became known): everything, as it came."""
        pending, self._pending = self._pending, []
        return [i for _r, i in pending]

    def _keep(self, run: str | None) -> bool:
        if run is None or run == self.run_id:
            return True
        if run not in self.others:
            self.new_other = run
        self.others[run] += 1
        return False
