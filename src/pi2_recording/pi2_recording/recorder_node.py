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
import importlib.metadata
import json
import os
import queue
import threading
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.ros_io import StartupError, run_node, subscription
from pi2_msgs_py.run_status import decode_status, run_of

from . import format as fmt
from .recorder_params import RecorderParams
from .run_filter import RunFilter
from .writer import BagWriter

DONE_LINGER = 1.5  # s a recorder with stop_when_done records on after its run's "done" or "failed"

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


def _now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _state(data: bytes) -> str | None:
    try:
        return decode_status(data)["state"]
    except MessageError:
        return None


def package_versions() -> dict[str, str]:
    out = {}
    for name in VERSIONS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


class RecorderNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("recorder")
        given = (command_line or CommandLine()).given(self.get_name())
        p = RecorderParams.declare(self, given)
        given.refuse_unknown(f"{self.get_name()} (pi2_recording/recorder)")
        path = Path(p.path or f"runs/run_{_dt.datetime.now().strftime('%Y%m%d_%H%M%S')}_{os.getpid()}.mcap")
        self.record_trajectories, self.record_intermediate = p.record_trajectories, p.record_intermediate
        compression, chunk = p.compression, p.chunk_size
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.bag = BagWriter(path, compression=compression, chunk_size=chunk, exclusive=not p.overwrite)
        except FileExistsError:
            raise StartupError(
                f"parameter 'path': {str(path)!r} exists already; another name, or overwrite:=true to replace it"
            ) from None
        except OSError as exc:
            raise StartupError(f"parameter 'path': cannot write {str(path)!r}: {exc}") from None
        self.path = path
        self.started_at = _now_iso()
        self.config: dict | None = None
        self.step_costs = True  # the run's per-step costs are needed (its run_status says so, or it is unknown)
        self.run_id, self.wait_for_executed = p.run_id, p.wait_for_executed
        self.stop_when_done = p.stop_when_done
        self.state = "waiting"
        self.failure = ""  # why the run failed (its run_status' "reason")
        self.runs = RunFilter(self.run_id)  # only this run's messages are recorded
        self.finished = False  # run_node's hook: the run is done or failed and stop_when_done
        self._done_at: float | None = None
        self.linger_after_stop = 1.5  # see ros_io.run_node: drain the readers before closing
        self.last_activity = time.monotonic()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._writer = threading.Thread(target=self._write_loop, name="mcap-writer", daemon=True)
        self.topics = fmt.recorded_topics(trajectories=self.record_trajectories, intermediate=self.record_intermediate)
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
        self._asked: set[str] = set()
        self.create_timer(0.5, self._request_parameters)
        self.create_timer(0.25, self._finish_when_done)
        self._writer.start()
        self._write_run_metadata(final=False)
        self.get_logger().info(f"recording {len(self.topics)} topics to {path}")

    def _subscribe_rollouts_when_matched(self) -> None:
        waiting = [
            tp.name
            for tp, sub in self._subs
            if sub.get_publisher_count() == 0 and (self.wait_for_executed or tp not in fmt.ROBOT_EXECUTOR_TOPICS)
        ]
        late = time.monotonic() - self._since > 10.0
        if waiting and not late:
            return
        if waiting:
            self.get_logger().warning(f"no publisher of {', '.join(waiting)} after 10 s; recording anyway")
        self._ready_timer.cancel()
        subscription(self, t.ROLLOUTS, self._callback(self.resolve_topic_name(t.ROLLOUTS.name), t.ROLLOUTS))

    def _callback(self, name: str, tp: t.Topic):
        q = self._queue
        if tp is t.RUN_STATUS:

            def on_status(data: bytes) -> None:
                q.put((name, data, time.time_ns()))
                self.last_activity = time.monotonic()
                self._on_status(data)

            return on_status

        def on_message(data: bytes) -> None:
            q.put((name, data, time.time_ns()))
            self.last_activity = time.monotonic()

        return on_message

    def _write_loop(self) -> None:
        types = {self.resolve_topic_name(tp.name): tp for tp in self.topics}
        while True:
            item = self._queue.get()
            if item is None:
                for item in self.runs.flush():  # the run never became known: keep what came
                    self._write(*item)
                return
            tp = types[item[0]]
            run = run_of(tp.type_name, item[1])
            starts = tp is t.ROLLOUTS or (tp is t.RUN_STATUS and _state(item[1]) in ("waiting", "running"))
            for kept in self.runs.offer(run, item, adopt=starts):
                self._write(*kept)
            if self.runs.new_other is not None:
                other, self.runs.new_other = self.runs.new_other, None
                self.get_logger().warning(
                    f"another run ({other}) shares this ROS domain: its messages are not recorded (counted); "
                    f"recording run {self.runs.run_id}"
                )

    def _write(self, name: str, data: bytes, stamp: int) -> None:
        if name == self._costs_name and self._totals_only():
            name, data = self._totals(data)
        self.bag.write(name, data, log_time_ns=stamp)

    def _totals_only(self) -> bool:
        """Record a closed iteration's K totals instead of its K × N costs (see :mod:`.format`)."""
        config = self.config
        return not self.record_intermediate and isinstance(config, dict) and not self.step_costs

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

    def _on_status(self, data: bytes) -> None:
        try:
            status = decode_status(data)
        except MessageError:
            return  # recorded as it came; not ours to interpret
        if self.run_id and status["run"] != self.run_id:
            return
        if not self.run_id and status["state"] in ("done", "failed"):
            return  # the end of a run before this recorder's: not the one to record
        first = self.config is None and isinstance(status.get("config"), dict)
        if isinstance(status.get("config"), dict):
            self.config = status["config"]
            self.step_costs = fmt.uses_step_costs(status)
        self.run_id = status["run"]
        if self.state != "failed":  # a failure is final (the learner's later "failed" repeats it)
            self.state = status["state"]
            self.failure = str(status.get("reason") or "")
        if first:
            self._write_run_metadata(final=False)
        if self.state in ("done", "failed") and self._done_at is None:
            self._done_at = time.monotonic()

    def _finish_when_done(self) -> None:
        """stop_when_done: a run that is done or failed is finalized DONE_LINGER s later (its last
        messages on other topics may come after its run_status), without waiting for a stop."""
        if self.stop_when_done and self._done_at is not None and time.monotonic() - self._done_at > DONE_LINGER:
            if not self.finished:
                self.get_logger().info(f"run {self.run_id} {self.state}: finalizing the recording")
            self.finished = True

    # -- every node's parameters, through the standard parameter services ----------------------
    def _request_parameters(self) -> None:
        """Ask every node of this namespace for its parameters, once, as soon as it appears."""
        me = self.get_fully_qualified_name()
        for name, ns in self.get_node_names_and_namespaces():
            fq = (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name
            if fq == me or ns != self.get_namespace() or fq in self._asked:
                continue
            self._asked.add(fq)
            client = AsyncParameterClient(self, fq)
            future = client.list_parameters()
            future.add_done_callback(lambda f, fq=fq, client=client: self._got_names(fq, client, f))

    def _got_names(self, fq: str, client: AsyncParameterClient, future) -> None:
        # get_parameters answers nothing at all if one of the names is declared but unset
        # (theta_init, say), so ask for the types first and fetch only the parameters with a value
        result = future.result()
        if result is None or not result.result.names:
            return
        names = list(result.result.names)
        client.get_parameter_types(names).add_done_callback(lambda f: self._got_types(fq, client, names, f))

    def _got_types(self, fq: str, client: AsyncParameterClient, names: list[str], future) -> None:
        result = future.result()
        if result is None:
            return
        kinds = dict(zip(names, result.types))
        have = [n for n in names if kinds.get(n, 0) != 0]  # 0: PARAMETER_NOT_SET
        unset = {n: "null" for n in names if n not in have}
        client.get_parameters(have).add_done_callback(lambda f: self._got_values(fq, have, unset, f))

    def _got_values(self, fq: str, names: list[str], unset: dict[str, str], future) -> None:
        result = future.result()
        if result is None or len(result.values) != len(names):
            return
        values = {n: json.dumps(parameter_value_to_python(v)) for n, v in zip(names, result.values)}
        self.bag.add_metadata(f"{fmt.PARAMETERS_PREFIX}{fq}", {**values, **unset})

    # -- metadata and the end -----------------------------------------------------------------------
    def _write_run_metadata(self, *, final: bool) -> None:
        data = {
            "run_id": self.run_id,
            "config": json.dumps(self.config),
            "started_at": self.started_at,
            "versions": json.dumps(package_versions()),
            "recorded_topics": json.dumps(
                [self.resolve_topic_name(tp.name) for tp in self.topics]
                + ([self._totals_name] if self._totals_name else [])
            ),
        }
        if final:
            data.update(ended_at=_now_iso(), end=fmt.end_of(self.state))
            if self.failure:
                data["failure"] = self.failure
            data["other_runs"] = json.dumps(dict(self.runs.others))
        self.bag.add_metadata(fmt.RUN_METADATA, data)

    def on_shutdown(self) -> None:
        """Write what is queued, the final metadata, and finish the file."""
        self._queue.put(None)
        self._writer.join(timeout=10)
        self._write_run_metadata(final=True)
        self.bag.close()
        others = sum(self.runs.others.values())
        self.get_logger().info(
            f"recorded {self.bag.message_count} messages to {self.path} (run {self.run_id or '?'}, {self.state})"
            + (f"; {others} message(s) of {len(self.runs.others)} other run(s) not recorded" if others else "")
        )


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
