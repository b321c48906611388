"""rclpy plumbing shared by the nodes: typed publishers and raw subscriptions for the contract's
topics, parameter declaration with descriptors, counters for dropped messages, and the
standard ``main`` that turns start-up errors into a clear message and an exit code.

Every topic is published as pre-serialized CDR bytes and subscribed ``raw=True``: the contract
(:mod:`pi2_msgs_py.contract`) encodes and decodes with numpy, which is about 50 times cheaper
than building rclpy message objects (see ``../shared/notes``).
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
import time
from collections import Counter
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile

from .contract import MessageError
from .qos import qos_for
from .topics import Topic

__all__ = ["message_class", "publisher", "LatchedPublisher", "flush", "subscription", "declare", "DropCounter", "run_node",
           "StartupError"]


class StartupError(ValueError):
    """A node cannot start with these parameters; the message names the parameter."""


def message_class(type_name: str) -> type:
    """The rclpy class of 'pkg/msg/Type'."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def publisher(node: Node, topic: Topic):
    """A publisher of ``topic`` with its contract QoS; publish pre-serialized bytes on it."""
    return node.create_publisher(message_class(topic.type_name), topic.name, qos_for(topic))


class LatchedPublisher:
    """A latched (depth 1) publisher that never replaces a sample some reader has not received.

    With history depth 1, publishing sample u + 1 drops u from the writer; a reader that lags
    (a recorder under load) would never get u.  ``publish`` first waits, up to ``timeout``
    seconds, until every reliable reader has acknowledged the previous sample (readers
    acknowledge on receipt, not when their callback runs, so this costs microseconds unless a
    reader is really behind: then it is backpressure).  A dead reader costs at most one wait,
    until DDS drops it (the lease: 6 s with :data:`FASTDDS_PROFILE`; Fast DDS's default is 20 s).
    ``lagging`` counts the waits that timed out.
    """

    def __init__(self, node: Node, topic: Topic, timeout: float = 10.0) -> None:
        self._pub = publisher(node, topic)
        self._timeout = Duration(seconds=timeout)
        self.lagging = 0

    def publish(self, data: bytes) -> None:
        if not self._pub.wait_for_all_acked(self._timeout):
            self.lagging += 1
        self._pub.publish(data)

    def flush(self, timeout: float = 4.0) -> bool:
        """Wait until every reader has acknowledged the last sample (before the node exits)."""
        return self._pub.wait_for_all_acked(Duration(seconds=timeout))

    def get_subscription_count(self) -> int:
        return self._pub.get_subscription_count()


def flush(*publishers, timeout: float = 4.0) -> None:
    """Wait (bounded) until every reader has acknowledged what these publishers sent: a node that
    exits right after publishing would take unacknowledged samples with it.  The default outlasts
    Fast DDS's heartbeat period (3 s), after which a lost sample is sent again."""
    for pub in publishers:
        if isinstance(pub, LatchedPublisher):
            pub.flush(timeout)
        else:
            pub.wait_for_all_acked(Duration(seconds=timeout))


def subscription(node: Node, topic: Topic, callback: Callable[[bytes], None], *, keep_all: bool = True):
    """A raw subscription of ``topic``: ``callback`` receives the CDR bytes.

    The reader keeps every message (KEEP_ALL) even on latched topics, whose writers keep depth 1:
    a depth-1 reader holds one sample for all writers together, so any other publisher on the
    topic (a flood) could evict the real sample before the callback takes it.  Durability stays
    the topic's, so latched topics still deliver their last message to a late subscriber; the
    nodes drop stale samples themselves.  ``keep_all=False`` gives the topic's own profile.
    """
    qos = qos_for(topic)
    if keep_all:
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=qos.reliability,
                         durability=qos.durability)
    return node.create_subscription(message_class(topic.type_name), topic.name, callback, qos, raw=True)


_TYPES = {bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER, float: Parameter.Type.DOUBLE,
          str: Parameter.Type.STRING}


def declare(node: Node, name: str, default: Any, description: str, *,
            low: float | None = None, high: float | None = None,
            choices: Sequence[str] | None = None, type_: Parameter.Type | None = None) -> Any:
    """Declare a read-only parameter with a descriptor and return its value.

    ``low``/``high`` become an IntegerRange or FloatingPointRange (inclusive); ``choices`` is
    checked here, since ROS descriptors cannot express it.  ``default=None`` with ``type_``
    declares a typed parameter without a default (its value is then None unless given).
    """
    d = ParameterDescriptor(description=description, read_only=True)
    if low is not None or high is not None:
        if isinstance(default, int) and not isinstance(default, bool) or type_ == Parameter.Type.INTEGER:
            d.integer_range = [IntegerRange(from_value=int(low if low is not None else -2**63),
                                            to_value=int(high if high is not None else 2**63 - 1), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low if low is not None else -1e308),
                                                         to_value=float(high if high is not None else 1e308),
                                                         step=0.0)]
    if choices:
        d.additional_constraints = f"one of: {', '.join(choices)}"
    try:
        p = node.declare_parameter(name, default if default is not None else type_, d)
    except ParameterException as exc:
        raise StartupError(f"parameter {name!r}: {exc}") from None
    value = p.value
    if choices and value not in choices:
        raise StartupError(f"parameter {name!r} must be one of {', '.join(choices)}; got {value!r}")
    return value


class DropCounter:
    """Counts messages that were dropped, by topic and reason, and logs them rate-limited."""

    def __init__(self, node: Node, period: float = 5.0) -> None:
        self._node, self._period = node, period
        self.counts: Counter[tuple[str, str]] = Counter()

    def decode(self, topic: Topic, decoder: Callable[..., Any], data: bytes, **limits: Any) -> Any:
        """``decoder(data, **limits)``, or None after counting and logging a malformed message."""
        try:
            return decoder(data, **limits)
        except MessageError as exc:
            self.drop(topic.name, "malformed", str(exc))
            return None

    def drop(self, topic: str, reason: str, detail: str = "") -> None:
        self.counts[(topic, reason)] += 1
        self._node.get_logger().warning(
            f"dropped a message on {topic!r} ({reason}{': ' + detail if detail else ''}); "
            f"{self.counts[(topic, reason)]} so far", throttle_duration_sec=self._period)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        return {f"{t}:{r}": n for (t, r), n in sorted(self.counts.items())}


def make_executor():
    """rclpy's EventsExecutor (C++, about 6 times the message rate of the SingleThreadedExecutor
    here), unless ``PI2_EXECUTOR=single`` asks for the classic one."""
    if os.environ.get("PI2_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        except ImportError:  # an rclpy without it
            pass
    return SingleThreadedExecutor()


FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profile.xml")
"""Fast DDS participant defaults of every node of the project: a 6 s lease (Fast DDS: 20 s)."""


def use_fastdds_profile(environ: dict | None = None) -> None:
    """Point ``FASTRTPS_DEFAULT_PROFILES_FILE`` at :data:`FASTDDS_PROFILE` unless a profile file
    is set already (the user's wins); before the first participant is created."""
    env = os.environ if environ is None else environ
    if os.path.isfile(FASTDDS_PROFILE):
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", FASTDDS_PROFILE)


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node, spin until it says it is finished or the process is told to stop.

    Nodes with ``linger_after_stop`` (seconds) and ``last_activity`` (monotonic time of their
    last message) keep spinning after a stop request until no message came for 0.25 s, at most
    that long.

    Returns the exit code: 0 when the node finished (``node.exit_code``, default 0), 2 when it
    could not start (the reason is printed to stderr, naming the parameter), 130/143 after
    SIGINT/SIGTERM.  Nodes may define ``finished`` (bool) and ``on_shutdown()`` (flush files).
    """
    stop = {"signal": None}

    def _on_signal(signum, _frame):  # only a flag: the loop below notices it within 0.1 s
        stop["signal"] = signum

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    use_fastdds_profile()
    try:
        rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # RCLError: a missing or malformed --params-file, bad --ros-args
        text = str(exc).split(", at /")[0]
        print(f"error: {text}", file=sys.stderr, flush=True)
        return 2
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except (StartupError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and stop["signal"] is None and not getattr(node, "finished", False):
            executor.spin_once(timeout_sec=0.1)
        linger = float(getattr(node, "linger_after_stop", 0.0))
        if linger > 0 and rclpy.ok():  # a recorder: take what is still queued in its readers
            end = time.monotonic() + linger
            while time.monotonic() < end and time.monotonic() - node.last_activity < 0.25:
                executor.spin_once(timeout_sec=0.05)
        code = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                if hasattr(node, "on_shutdown"):
                    node.on_shutdown()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    if stop["signal"] is not None:
        return 128 + int(stop["signal"])
    return code
