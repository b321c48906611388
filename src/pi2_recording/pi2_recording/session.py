"""The recorder's bookkeeping of one recording: pure, no ROS (times passed in, in seconds of any
monotonic clock).

:class:`RecordingSession` follows the recorded run through its ``run_status`` messages: the state
(``waiting`` → ``running`` → ``done``, or ``failed``, which is final), the run's id (given, or the
first run heard of), its config and whether its per-step costs are needed (a black-box variant's
are not: the recorder writes the K totals instead, see :mod:`.format`), and, with
``stop_when_done``, when the recording is to be finalized (:data:`DONE_LINGER` s after the run's
end, for its last messages on other topics).  Which run's messages to keep is its
:class:`~.run_filter.RunFilter`; what the ``pi2_run`` metadata record holds is
:meth:`RecordingSession.run_metadata`.
"""

from __future__ import annotations

import importlib.metadata
import json
from pathlib import Path

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.run_status import decode_status, run_of

from . import format as fmt
from .run_filter import RunFilter
from .writer import BagWriter

__all__ = [
    "DONE_LINGER",
    "VERSIONS",
    "PathRefused",
    "RecordingSession",
    "open_bag",
    "package_versions",
    "unmatched_topics",
]

DONE_LINGER = 1.5
"""Seconds a recorder with stop_when_done records on after its run's "done" or "failed"."""

VERSIONS = (
    "pi2_learner",
    "dmp_executor",
    "pi2_msgs_py",
    "pi2_recording",
    "ros-jazzy-rclpy",
    "ros-jazzy-rmw-fastrtps-cpp",
    "numpy",
    "mcap",
    "cma",
)


def package_versions() -> dict[str, str]:
    """The installed versions of :data:`VERSIONS` (those installed)."""
    out = {}
    for name in VERSIONS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


class PathRefused(Exception):
    """The recording's path cannot be written (the message says why)."""


def open_bag(path: Path, *, compression: str, chunk_size: int, overwrite: bool) -> BagWriter:
    """The recording's file, created (exclusively unless ``overwrite``); PathRefused says why not."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return BagWriter(path, compression=compression, chunk_size=chunk_size, exclusive=not overwrite)
    except FileExistsError:
        raise PathRefused(
            f"parameter 'path': {str(path)!r} exists already; another name, or overwrite:=true to replace it"
        ) from None
    except OSError as exc:
        raise PathRefused(f"parameter 'path': cannot write {str(path)!r}: {exc}") from None


def _state(data: bytes) -> str | None:
    try:
        return decode_status(data)["state"]
    except MessageError:
        return None


def unmatched_topics(publishers: list[tuple[t.Topic, int]], *, wait_for_executed: bool) -> list[str]:
    """The topics (given with their publisher counts) whose publisher the recorder still waits for
    before it subscribes to ``rollouts``: the robot executors' only with ``wait_for_executed``."""
    return [tp.name for tp, n in publishers if n == 0 and (wait_for_executed or tp not in fmt.ROBOT_EXECUTOR_TOPICS)]


class RecordingSession:
    """One recording's state; see the module docstring."""

    def __init__(
        self,
        run_id: str,
        record_intermediate: bool,
        stop_when_done: bool,
        *,
        started_at: str,
        versions: dict[str, str] | None = None,
    ) -> None:
        self.run_id = run_id
        self.record_intermediate, self.stop_when_done = record_intermediate, stop_when_done
        self.started_at = started_at
        self.versions = package_versions() if versions is None else versions
        self.config: dict | None = None
        self.step_costs = True  # the run's per-step costs are needed (its run_status says so, or it is unknown)
        self.state = "waiting"
        self.failure = ""  # why the run failed (its run_status' "reason")
        self.runs = RunFilter(run_id)  # only this run's messages are recorded
        self.done_at: float | None = None
        self.finished = False

    def on_status(self, data: bytes, *, now: float) -> bool:
        """A ``run_status`` message; True if it gave the run's config first (rewrite the metadata)."""
        try:
            status = decode_status(data)
        except MessageError:
            return False  # recorded as it came; not ours to interpret
        if self.run_id and status["run"] != self.run_id:
            return False
        if not self.run_id and status["state"] in ("done", "failed"):
            return False  # the end of a run before this recorder's: not the one to record
        first = self.config is None and isinstance(status.get("config"), dict)
        if isinstance(status.get("config"), dict):
            self.config = status["config"]
            self.step_costs = fmt.uses_step_costs(status)
        self.run_id = status["run"]
        if self.state != "failed":  # a failure is final (the learner's later "failed" repeats it)
            self.state = status["state"]
            self.failure = str(status.get("reason") or "")
        if self.state in ("done", "failed") and self.done_at is None:
            self.done_at = now
        return first

    def finish_due(self, *, now: float) -> bool:
        """stop_when_done: True once, when a run that is done or failed is to be finalized
        (DONE_LINGER s later), without waiting for a stop."""
        if self.finished or not self.stop_when_done or self.done_at is None or now - self.done_at <= DONE_LINGER:
            return False
        self.finished = True
        return True

    def offer(self, tp: t.Topic, item: tuple) -> tuple[list[tuple], str | None]:
        """The items to write now given a message ``item`` (name, data, stamp) of topic ``tp``, and
        the id of another run seen for the first time (None: none)."""
        run = run_of(tp.type_name, item[1])
        starts = tp is t.ROLLOUTS or (tp is t.RUN_STATUS and _state(item[1]) in ("waiting", "running"))
        kept = self.runs.offer(run, item, adopt=starts)
        other, self.runs.new_other = self.runs.new_other, None
        return kept, other

    def totals_only(self) -> bool:
        """Record a closed iteration's K totals instead of its K × N costs (see :mod:`.format`)."""
        return not self.record_intermediate and isinstance(self.config, dict) and not self.step_costs

    def run_metadata(self, recorded_topics: list[str], *, ended_at: str = "") -> dict:
        """The ``pi2_run`` metadata record; the final one (``ended_at`` given) says how the run ended."""
        data = {
            "run_id": self.run_id,
            "config": json.dumps(self.config),
            "started_at": self.started_at,
            "versions": json.dumps(self.versions),
            "recorded_topics": json.dumps(recorded_topics),
        }
        if ended_at:
            data.update(ended_at=ended_at, end=fmt.end_of(self.state))
            if self.failure:
                data["failure"] = self.failure
            data["other_runs"] = json.dumps(dict(self.runs.others))
        return data

    def summary(self, message_count: int, path: object) -> str:
        """The recorder's last log line."""
        others = sum(self.runs.others.values())
        return f"recorded {message_count} messages to {path} (run {self.run_id or '?'}, {self.state})" + (
            f"; {others} message(s) of {len(self.runs.others)} other run(s) not recorded" if others else ""
        )
