"""recorder: writes every topic of a run to one rosbag2-compatible MCAP file.

Subscribes raw (the wire CDR bytes) to every topic of the contract with its QoS — latched topics
as TRANSIENT_LOCAL, so their last message is recorded even if it was sent before — and hands the
bytes to a writer thread (callbacks must not wait for a zstd chunk to be closed).
``rollout_trajectories`` (every rollout's trajectory) only with ``record_trajectories:=true``;
``rollout_costs`` and ``noiseless_trajectory`` repeat ``iteration_costs`` and ``learned_trajectory``
and, with ``executor_ready`` (the executors' requests for work; ``rollout_requests`` records who
got what), are left out unless ``record_intermediate:=true``.

The file: profile ``ros2``, schemas ``pkg/msg/Type`` in ``ros2msg`` with their dependencies,
``cdr`` messages, ``offered_qos_profiles`` per channel, zstd chunks, indexes and a summary
(see :mod:`.writer`).  What a recording holds -- the metadata records ``pi2_run`` and
``parameters:<node>``, the topics, their QoS, the totals recorded instead of the per-step costs of
a black-box variant -- is :mod:`.format`; every node's parameters are read through the standard
parameter services once the run is running.

On SIGINT/SIGTERM the file is finalized; after SIGKILL ``scripts/recover_mcap.py`` recovers
every finished chunk.
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("recorder", __name__)  # first: a stop while this node imports prints one line, no traceback

import datetime as _dt
import os
import queue
import threading
import time
from pathlib import Path

from rclpy.node import Node

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.ros_io import StartupError, run_node, subscription

from . import format as fmt
from .parameter_services import ParameterCollector
from .recorder_params import RecorderParams
from .session import PathRefused, RecordingSession, open_bag, unmatched_topics


def _now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


class RecorderNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("recorder")
        given = (command_line or CommandLine()).given(self.get_name())
        p = RecorderParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (pi2_recording/recorder)")
        path = Path(p.path or f"runs/run_{_dt.datetime.now().strftime('%Y%m%d_%H%M%S')}_{os.getpid()}.mcap")
        try:
            self.bag = open_bag(path, compression=p.compression, chunk_size=p.chunk_size, overwrite=p.overwrite)
        except PathRefused as exc:
            raise StartupError(str(exc)) from None
        self.path, self.wait_for_executed = path, p.wait_for_executed
        self.session = RecordingSession(p.run_id, p.record_intermediate, p.stop_when_done, started_at=_now_iso())
        self.finished = False  # run_node's hook: the run is done or failed and stop_when_done
        self.linger_after_stop = 1.5  # see ros_io.run_node: drain the readers before closing
        self.last_activity = time.monotonic()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._writer = threading.Thread(target=self._write_loop, name="mcap-writer", daemon=True)
        self.topics = fmt.recorded_topics(trajectories=p.record_trajectories, intermediate=p.record_intermediate)
        # rollouts last: the learner starts when the recorder subscribes to it, and by then every
        # other topic must have its publisher matched, or the run's first messages would be missed
        self._subs = []
        self._costs_name = self.resolve_topic_name(t.ITERATION_COSTS.name)
        self._totals_name: str | None = None  # registered when the first totals are written
        for tp in self.topics:
            name = self.resolve_topic_name(tp.name)
            self.bag.add_topic(name, tp.type_name, qos=fmt.offered_qos(tp))
            if tp is not t.ROLLOUTS:
                self._subs.append((tp, subscription(self, tp, self._callback(name, tp))))
        self._since = time.monotonic()
        self._ready_timer = self.create_timer(0.1, self._subscribe_rollouts_when_matched)
        params = ParameterCollector(
            self, lambda fq, values: self.bag.add_metadata(f"{fmt.PARAMETERS_PREFIX}{fq}", values)
        )
        self.create_timer(0.5, params.poll)
        self.create_timer(0.25, self._finish_when_done)
        self._writer.start()
        self._write_run_metadata(final=False)
        self.get_logger().info(f"recording {len(self.topics)} topics to {path}")

    @property
    def run_id(self) -> str:
        return self.session.run_id

    @property
    def state(self) -> str:
        return self.session.state

    def _subscribe_rollouts_when_matched(self) -> None:
        counts = [(tp, sub.get_publisher_count()) for tp, sub in self._subs]
        waiting = unmatched_topics(counts, wait_for_executed=self.wait_for_executed)
        late = time.monotonic() - self._since > 10.0
        if waiting and not late:
            return
        if waiting:
            self.get_logger().warning(f"no publisher of {', '.join(waiting)} after 10 s; recording anyway")
        self._ready_timer.cancel()
        subscription(self, t.ROLLOUTS, self._callback(self.resolve_topic_name(t.ROLLOUTS.name), t.ROLLOUTS))

    def _callback(self, name: str, tp: t.Topic):
        def on_message(data: bytes) -> None:
            self._queue.put((name, data, time.time_ns()))
            self.last_activity = time.monotonic()
            if tp is t.RUN_STATUS and self.session.on_status(data, now=time.monotonic()):
                self._write_run_metadata(final=False)  # the run's config, first known

        return on_message

    def _write_loop(self) -> None:
        types = {self.resolve_topic_name(tp.name): tp for tp in self.topics}
        while True:
            item = self._queue.get()
            if item is None:
                for item in self.session.runs.flush():  # the run never became known: keep what came
                    self._write(*item)
                return
            kept, other = self.session.offer(types[item[0]], item)
            for k in kept:
                self._write(*k)
            if other is not None:
                self.get_logger().warning(
                    f"another run ({other}) shares this ROS domain: its messages are not recorded (counted); "
                    f"recording run {self.session.runs.run_id}"
                )

    def _write(self, name: str, data: bytes, stamp: int) -> None:
        if name == self._costs_name and self.session.totals_only():
            name, data = self._totals(data)
        self.bag.write(name, data, log_time_ns=stamp)

    def _totals(self, data: bytes) -> tuple[str, bytes]:
        try:
            totals = fmt.encode_total_costs(data)
        except MessageError:
            return self._costs_name, data  # recorded as it came
        if self._totals_name is None:
            name = self.resolve_topic_name(fmt.ITERATION_TOTAL_COSTS)
            self.bag.add_topic(name, t.ITERATION_COSTS.type_name, qos=fmt.offered_qos(t.ITERATION_COSTS))
            self._totals_name = name
        return self._totals_name, totals

    def _finish_when_done(self) -> None:
        if self.session.finish_due(now=time.monotonic()):
            self.get_logger().info(f"run {self.run_id} {self.state}: finalizing the recording")
            self.finished = True

    # -- metadata and the end -----------------------------------------------------------------------
    def _write_run_metadata(self, *, final: bool) -> None:
        topics = [self.resolve_topic_name(tp.name) for tp in self.topics] + [n for n in [self._totals_name] if n]
        self.bag.add_metadata(fmt.RUN_METADATA, self.session.run_metadata(topics, ended_at=_now_iso() if final else ""))

    def on_shutdown(self) -> None:
        """Write what is queued, the final metadata, and finish the file."""
        self._queue.put(None)
        self._writer.join(timeout=10)
        self._write_run_metadata(final=True)
        self.bag.close()
        self.get_logger().info(self.session.summary(self.bag.message_count, self.path))


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
