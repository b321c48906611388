"""rclpy plumbing shared by the nodes: typed publishers and raw subscriptions for the contract's
topics, parameter declaration with descriptors, counters for dropped messages, and the
standard ``main`` that turns start-up errors into a clear message and an exit code.

Every topic is published as pre-serialized CDR bytes and subscribed ``raw=True``: its codec
(``Topic.codec`` of :mod:`pi2_msgs_py.topics`) encodes and decodes with numpy, without rclpy
message objects.
"""

from __future__ import annotations

import importlib
import math
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions

from .ids import MessageError
from .params import CommandLine, GivenParameters, ParamError, ParamSpec, check_value
from .qos import qos_for
from .topics import Topic

__all__ = [
    "message_class",
    "publisher",
    "LatchedPublisher",
    "flush",
    "subscription",
    "declare",
    "declare_spec",
    "DropCounter",
    "OTHER_RUN",
    "run_node",
    "NodeHooks",
    "hooks_of",
    "StartupError",
]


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
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, depth=1, reliability=qos.reliability, durability=qos.durability
        )
    return node.create_subscription(message_class(topic.type_name), topic.name, callback, qos, raw=True)


_ROS_TYPES = {
    "bool": Parameter.Type.BOOL,
    "integer": Parameter.Type.INTEGER,
    "double": Parameter.Type.DOUBLE,
    "string": Parameter.Type.STRING,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}
_SPEC_TYPES = {bool: "bool", int: "integer", float: "double", str: "string"}


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(description=spec.description, read_only=True)
    if spec.type == "integer" and (spec.low is not None or spec.high is not None):
        d.integer_range = [
            IntegerRange(
                from_value=int(spec.low if spec.low is not None else -(2**63)),
                to_value=int(spec.high if spec.high is not None else 2**63 - 1),
                step=0,
            )
        ]
    elif spec.type == "double" and (spec.low is not None or spec.high is not None):
        low = -1e308 if spec.low is None else math.nextafter(spec.low, math.inf) if spec.low_open else spec.low
        high = 1e308 if spec.high is None else math.nextafter(spec.high, -math.inf) if spec.high_open else spec.high
        d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    if spec.choices or spec.low is not None or spec.high is not None:
        d.additional_constraints = spec.allowed()
    return d


def declare_spec(node: Node, spec: ParamSpec, given: GivenParameters | None = None) -> Any:
    """Declare a read-only parameter from its :class:`ParamSpec` and return its value.

    The value comes from ``given`` (the node's command line, read by :class:`CommandLine` in
    :func:`run_node`), checked against the spec first so that the message is the launcher's
    (:func:`pi2_msgs_py.params.check_value`: the parameter, the value, what is allowed); an integer
    given for a double parameter is taken as that number.  rclpy's own reading of the command line
    is not used (``ignore_override``): one parser, one set of messages.
    """
    value = None if given is None else given.get(spec.name)
    if value is not None:
        try:
            value = check_value(spec, value)  # of the parameter's type: 5 → 5.0 for a double
        except ParamError as exc:
            raise StartupError(str(exc)) from None
        if value == []:  # rclpy cannot tell an empty list's type: declared typed, and unset
            value = _ROS_TYPES[spec.type]
    elif spec.default is not None:
        value = spec.default
    else:
        value = _ROS_TYPES[spec.type]
    try:
        p = node.declare_parameter(spec.name, value, _descriptor(spec), ignore_override=True)
    except ParameterException as exc:
        raise StartupError(f"parameter {spec.name!r}: {exc}") from None
    return p.value


def declare(
    node: Node,
    name: str,
    default: Any,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[str] | None = None,
    type_: Parameter.Type | None = None,
    given: GivenParameters | None = None,
) -> Any:
    """Declare one read-only parameter (see :func:`declare_spec`) and return its value.

    ``low``/``high`` are inclusive; ``choices`` a list of allowed strings.  ``default=None`` with
    ``type_`` declares a typed parameter without a default (its value is then None unless given).
    """
    if default is None:
        kind = {v: k for k, v in _ROS_TYPES.items()}[type_]
    elif type_ == Parameter.Type.INTEGER:
        kind = "integer"
    elif isinstance(default, (list, tuple)):
        kind = "string_array" if default and all(isinstance(v, str) for v in default) else "double_array"
    else:
        kind = _SPEC_TYPES[type(default)]
    return declare_spec(
        node, ParamSpec(name, kind, default, description, low, high, choices=tuple(choices) if choices else None), given
    )


OTHER_RUN = "unknown run"
"""The drop reason of a message of another run (``detail``: its run id): said once per run."""


class DropCounter:
    """Counts messages that were dropped, by topic and reason, and logs them rate-limited; a
    message of another run (:data:`OTHER_RUN`) is counted, and said once per other run: runs that
    share a ROS domain are no error."""

    def __init__(self, node: Node, period: float = 5.0) -> None:
        self._node, self._period = node, period
        self.counts: Counter[tuple[str, str]] = Counter()
        self.other_runs: set[str] = set()

    def decode(self, topic: Topic, decoder: Callable[..., Any], data: bytes, **limits: Any) -> Any:
        """``decoder(data, **limits)``, or None after counting and logging a malformed message."""
        try:
            return decoder(data, **limits)
        except MessageError as exc:
            self.drop(topic.name, "malformed", str(exc))
            return None

    def drop(self, topic: str, reason: str, detail: str = "") -> None:
        self.counts[(topic, reason)] += 1
        if reason == OTHER_RUN:
            if detail not in self.other_runs:
                self.other_runs.add(detail)
                self._node.get_logger().info(
                    f"another run ({detail or '?'}) shares this ROS domain "
                    f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}): its messages are ignored (counted)"
                )
            return
        self._node.get_logger().warning(
            f"dropped a message on {topic!r} ({reason}{': ' + detail if detail else ''}); "
            f"{self.counts[(topic, reason)]} so far",
            throttle_duration_sec=self._period,
        )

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


class NodeHooks(Protocol):
    """What :func:`run_node` asks of a node, besides being an rclpy ``Node``; every hook is optional
    (:func:`hooks_of` fills in the defaults).

    - ``finished`` (bool, default False): the node is done; ``run_node`` stops spinning and returns
      ``exit_code`` (int, default 0).
    - ``linger_after_stop`` (s, default 0) and ``last_activity`` (monotonic time of the last
      message): after a stop request keep spinning until no message came for 0.25 s, at most that
      long (a recorder draining its readers).
    - ``on_shutdown()``: called once before the node is destroyed, however the spin ended (flush files).
    - ``failure`` (str or None): why the node failed; when it finished with one, ``run_node``
      prints ``error: <failure>`` (one line, stderr) and returns ``exit_code`` (1 if it is 0).
    """

    finished: bool
    exit_code: int
    failure: str | None
    linger_after_stop: float
    last_activity: float

    def on_shutdown(self) -> None: ...


def hooks_of(node: Node) -> dict[str, Any]:
    """The node's :class:`NodeHooks`, with their defaults where it has none."""
    return {
        "finished": bool(getattr(node, "finished", False)),
        "exit_code": int(getattr(node, "exit_code", 0)),
        "linger_after_stop": float(getattr(node, "linger_after_stop", 0.0)),
        "last_activity": float(getattr(node, "last_activity", 0.0)),
        "on_shutdown": getattr(node, "on_shutdown", None),
        "failure": getattr(node, "failure", None),
    }


EXIT_REFUSED, EXIT_FAILED = 2, 1


def run_node(make_node: Callable[[CommandLine], Node], args: Sequence[str] | None = None) -> int:
    """Create the node from its command line, spin until it is finished (:class:`NodeHooks`) or the
    process is told to stop.

    The command line (``args``, default ``sys.argv``) is read once, by :class:`CommandLine`, and
    handed to ``make_node``: the node declares its parameters with the values it gives (its struct's
    ``declare``, :mod:`pi2_msgs_py.param_struct`) and refuses a name it does not declare
    (``GivenParameters.refuse_unknown``).

    Returns the exit code: the node's ``exit_code`` (default 0) when it finished; 2 when it refused
    its parameters (:class:`StartupError` or ParamError, or rclpy refusing ``--ros-args``/``--params-file``:
    one line ``error: …`` on stderr naming the parameter); 1 when its construction failed otherwise
    (``error: could not create the node: …``, not reported as a parameter); 130/143 after
    SIGINT/SIGTERM, at any moment, without a traceback.
    """
    stop = {"signal": None}

    def _on_signal(signum, _frame):  # only a flag: the loop below notices it within 0.1 s
        stop["signal"] = signum

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    argv = list(sys.argv if args is None else args)
    use_fastdds_profile()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # RCLError: a missing or malformed --params-file, bad --ros-args
        text = str(exc).split(", at /")[0]
        print(f"error: {text}", file=sys.stderr, flush=True)
        return EXIT_REFUSED
    try:
        command_line = CommandLine.parse(argv)
    except ParamError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return EXIT_REFUSED
    node = None
    code = 0
    try:
        try:
            node = make_node(command_line)
        except (StartupError, ParamError) as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return EXIT_REFUSED
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:  # a bug or an environment problem, not a parameter
            print(f"error: could not create the node: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            return EXIT_FAILED
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and stop["signal"] is None and not hooks_of(node)["finished"]:
            executor.spin_once(timeout_sec=0.1)
        hooks = hooks_of(node)
        if hooks["linger_after_stop"] > 0 and rclpy.ok():  # a recorder: take what is still queued in its readers
            end = time.monotonic() + hooks["linger_after_stop"]
            while time.monotonic() < end and time.monotonic() - hooks_of(node)["last_activity"] < 0.25:
                executor.spin_once(timeout_sec=0.05)
        code = hooks["exit_code"]
        if hooks["finished"] and hooks["failure"]:
            print(f"error: {hooks['failure']}", file=sys.stderr, flush=True)
            code = code or EXIT_FAILED
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                on_shutdown = hooks_of(node)["on_shutdown"]
                if on_shutdown is not None:
                    on_shutdown()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    if stop["signal"] is not None:
        return 128 + int(stop["signal"])
    return code
