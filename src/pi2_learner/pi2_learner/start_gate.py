"""When a run starts: the learner's start rule as pure bookkeeping, with time passed in.

The run starts once ``expected`` nodes subscribe to ``rollouts`` (executors, coordinator, recorder),
a coordinator publishes ``iteration_costs`` and ``watchers`` nodes (recorder, monitors) subscribe
to every output topic.  After ``start_timeout`` seconds (0: never) it starts without the rollouts
subscribers that are missing (executors pull their work, so one that comes late only makes the run
slower), never without the coordinator or a watcher: those missing after ``watcher_timeout``
seconds (0: no limit) fail the run.  While it waits it says so every 5 s.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["StartDecision", "StartGate", "WATCHED_TOPICS"]

WAIT_REPORT = 5.0  # s between "waiting: …" lines


@dataclass(frozen=True)
class StartDecision:
    start: bool
    message: str = ""  # a line to log (a warning when ``start``), or ""
    failure: str = ""  # the run cannot start: why (one line); the learner fails the run


WATCHED_TOPICS = (
    "rollouts",
    "rollout_costs",
    "iteration_costs",
    "progress",
    "run_status",
    "learned_trajectory",
    "learned_cost",
)
"""What a watcher (``watchers``; run_pipeline.py's --extra-subscribers) subscribes to, every one of
them, before the run starts: the recorder with ``record_intermediate`` does exactly this."""


class StartGate:
    def __init__(
        self, *, expected: int, watchers: int, start_timeout: float, now: float, watcher_timeout: float = 0.0
    ) -> None:
        self.expected, self.watchers, self.start_timeout = expected, watchers, start_timeout
        self.watcher_timeout = watcher_timeout
        self._since = self._reported = now
        self.started = False

    def check(self, *, subscribers: int, coordinators: int, watchers: int, now: float) -> StartDecision:
        """Whether to start now, given the counts seen on the graph at time ``now``."""
        if self.started:
            return StartDecision(True)
        waited = now - self._since
        if 0 < self.watcher_timeout < waited and (coordinators < 1 or watchers < self.watchers):
            missing = []
            if coordinators < 1:
                missing.append("no coordinator (a publisher of 'iteration_costs')")
            if watchers < self.watchers:
                missing.append(
                    f"{max(watchers, 0)}/{self.watchers} watcher(s) (nodes that subscribe to "
                    f"{', '.join(WATCHED_TOPICS)})"
                )
            return StartDecision(
                False,
                failure=f"the run cannot start: {' and '.join(missing)} after {waited:.0f} s "
                f"(watcher_timeout {self.watcher_timeout:g} s)",
            )
        late = 0 < self.start_timeout < waited
        if (subscribers >= self.expected or late) and coordinators >= 1 and watchers >= self.watchers:
            self.started = True
            if subscribers < self.expected:
                return StartDecision(
                    True,
                    f"starting with {subscribers}/{self.expected} subscriber(s) of "
                    f"'rollouts' after {self.start_timeout:g} s (start_timeout); "
                    f"executors that join later pull their work",
                )
            return StartDecision(True)
        if now - self._reported > WAIT_REPORT:
            self._reported = now
            return StartDecision(
                False,
                f"waiting: {subscribers}/{self.expected} subscriber(s) of 'rollouts', "
                f"{coordinators} coordinator(s), {max(watchers, 0)}/{self.watchers} watcher(s)",
            )
        return StartDecision(False)
