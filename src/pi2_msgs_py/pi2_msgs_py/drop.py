"""A dropped message as a pure protocol returns it: the node counts and logs it
(:class:`pi2_msgs_py.ros_io.DropCounter`).  One type for every protocol (the coordinator's, the
executor's, the learner's)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Drop"]


@dataclass(frozen=True)
class Drop:
    """Count and log a dropped message (or rollout) of ``topic``: ``reason`` names the count, ``detail``
    the log line's rest."""

    topic: str
    reason: str
    detail: str = ""
