"""Start a learning run as separate ROS 2 processes, watch it, and stop it cleanly.

The launcher is plain Python (no rclpy): it starts the nodes from their installed executables
(``<prefix>/lib/<pkg>/<exe>``, found through the ament index), each in its own process group,
passes parameters with ``--ros-args``, forwards their logs with a ``[node]`` prefix, and waits
for the learner to finish.  Defaults keep DDS on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE``
= LOCALHOST and a ``ROS_DOMAIN_ID`` of its own (both can be overridden).

Exit codes: 0 run completed; 1 a node failed (the launcher says which and why, and stops the
others), or every executor it started has exited and none elsewhere was asked for
(``remote_executors`` 0: no executor is left to finish the run; the last one's reason ends the
line, at once rather than after the coordinator's ``executor_timeout``); 130 / 143 interrupted by
SIGINT / SIGTERM (every node stopped within ``stop_timeout``).
"""

from __future__ import annotations

import os
import queue
import random
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["NodeSpec", "Launcher", "find_executable", "run_env", "EXIT_COMPLETED", "EXIT_FAILED"]

EXIT_COMPLETED, EXIT_FAILED = 0, 1
EXIT_REFUSED = 2  # a node refused its parameters at start (ros_io.run_node): a configuration error, the run fails
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")


def find_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` as ``ros2 run`` finds it (AMENT_PREFIX_PATH, then sys.prefix)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        exe = Path(prefix) / "lib" / package / executable
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
    raise FileNotFoundError(
        f"no executable {executable!r} of package {package!r} under "
        f"{', '.join(prefixes)} (lib/{package}/{executable}); install the workspace first"
    )


def run_env(
    *, domain_id: int | None = None, discovery_range: str = "LOCALHOST", base: dict[str, str] | None = None
) -> dict[str, str]:
    """The environment of every node: the parent's, whole (the ROS wheels' bootstrap needs its
    LD_LIBRARY_PATH and guard variable together), plus the run's DDS isolation."""
    env = dict(os.environ if base is None else base)
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery_range must be one of {', '.join(DISCOVERY_RANGES)}; got {discovery_range!r}")
    if domain_id is None:
        domain_id = int(env.get("ROS_DOMAIN_ID") or random.Random(os.getpid() ^ time.time_ns()).randint(1, 232))
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"domain_id must be in 0..232 (this Fast DDS build fails above 232); got {domain_id}")
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(prefixes)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # the matrices are small: threads only cost here
    return env


@dataclass
class NodeSpec:
    """One node process: ``package``/``executable``, its node ``name`` and ``--ros-args`` arguments."""

    name: str
    package: str
    executable: str
    ros_args: list[str] = field(default_factory=list)
    essential: bool = True  # its failure fails the run (a non-essential one fails it only by refusing to start, exit 2)
    stop_last: bool = False  # stopped after the others (a recorder: it must see their last messages)
    sub_namespace: str = ""  # below the run's namespace (a simulated arm: arm0)
    executor: bool = False  # an executor (kinematic or robot): with none left and none remote, the run fails

    def command(self, namespace: str = "") -> list[str]:
        args = [str(find_executable(self.package, self.executable)), "--ros-args", "-r", f"__node:={self.name}"]
        if self.sub_namespace:
            namespace = f"{namespace.rstrip('/')}/{self.sub_namespace}"
        if namespace:
            args += ["-r", f"__ns:={namespace if namespace.startswith('/') else '/' + namespace}"]
        return args + self.ros_args


class _Child:
    def __init__(self, spec: NodeSpec, cmd: list[str], env: dict, out: queue.Queue) -> None:
        self.spec = spec
        self.tail: deque[str] = deque(maxlen=20)
        self.reported = False
        self.proc = subprocess.Popen(
            cmd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        self._reader = threading.Thread(target=self._read, args=(out,), daemon=True)
        self._reader.start()

    def _read(self, out: queue.Queue) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.tail.append(line)
            out.put((self.spec.name, line))

    def signal(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


class Launcher:
    """Run ``nodes`` until the node named ``until`` exits; see the module docstring."""

    def __init__(
        self,
        nodes: Sequence[NodeSpec],
        *,
        until: str = "learner",
        env: dict[str, str] | None = None,
        namespace: str = "",
        stop_timeout: float = 4.0,
        finish_timeout: float = 15.0,
        echo: Callable[[str, str], None] | None = None,
        remote_executors: int = 0,
    ) -> None:
        self.nodes, self.until, self.namespace = list(nodes), until, namespace
        self.remote_executors = remote_executors
        self.env = run_env() if env is None else env
        self.stop_timeout, self.finish_timeout = stop_timeout, finish_timeout
        self.echo = echo or (lambda name, line: print(f"[{name}] {line}", flush=True))
        self.children: list[_Child] = []
        self.failure: str | None = None
        self._signal: int | None = None

    def _on_signal(self, signum, _frame) -> None:
        self._signal = signum

    def run(self) -> int:
        out: queue.Queue = queue.Queue()
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            try:
                for spec in self.nodes:
                    self.children.append(_Child(spec, spec.command(self.namespace), self.env, out))
            except (FileNotFoundError, OSError) as exc:
                self.failure = f"could not start the nodes: {exc}"
                self.stop()
                return EXIT_FAILED
            code = self._watch(out)
            # a completed run may take its time to deliver the last messages (nodes flush their
            # publishers before they exit); an interrupted one must stop within stop_timeout
            self.stop(self.finish_timeout if code == EXIT_COMPLETED else self.stop_timeout)
            self._drain(out)
            return code
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _watch(self, out: queue.Queue) -> int:
        while True:
            self._drain(out, wait=0.1)
            if self._signal is not None:
                return 128 + self._signal
            for child in self.children:
                rc = child.proc.poll()
                if rc is None or child.reported:
                    continue
                if child.spec.name == self.until and rc == 0:
                    return EXIT_COMPLETED
                if child.spec.stop_last and rc == 0:  # a recorder that finalized its file by itself
                    child.reported = True
                    continue
                time.sleep(0.2)
                self._drain(out)
                if child.spec.essential or child.spec.name == self.until or rc == EXIT_REFUSED:
                    self.failure = self._why(child, rc)
                    return EXIT_FAILED
                child.reported = True
                if child.spec.executor and self._no_executor_left():
                    self.failure = (
                        "no executor left: every executor this run started has exited and none elsewhere was "
                        f"asked for (--remote-executors 0); the last, node {child.spec.name!r} (exit code {rc}): "
                        f"{self._reason(child, rc)}"
                    )
                    return EXIT_FAILED
                self.echo("launcher", f"node {child.spec.name!r} exited with code {rc}; the run goes on without it")

    def _no_executor_left(self) -> bool:
        """Every executor started here has exited and no remote one was asked for."""
        executors = [c for c in self.children if c.spec.executor]
        return self.remote_executors == 0 and bool(executors) and all(c.proc.poll() is not None for c in executors)

    @classmethod
    def _reason(cls, child: _Child, rc: int) -> str:
        """A node's reason in one line: its last ``error: …`` or logged ``[ERROR]`` message, else :meth:`_why`."""
        for line in reversed(child.tail):
            if line.startswith("error: "):
                return line[len("error: ") :]
            m = re.match(r"\[ERROR\] \[[^\]]*\] \[[^\]]*\]: (.+)", line)
            if m:
                return m.group(1)
        return cls._why(child, rc).replace("\n", " ")

    @staticmethod
    def _why(child: _Child, rc: int) -> str:
        """What the launcher says of a node that failed the run: its own one-line ``error: …``
        (a run that can no longer finish, a refused parameter) if it printed one, else its last lines."""
        what = "refused its parameters (exit code 2)" if rc == EXIT_REFUSED else f"exited with code {rc}"
        said = [line[len("error: ") :] for line in child.tail if line.startswith("error: ")]
        if said and rc == EXIT_FAILED:
            return f"node {child.spec.name!r}: {said[-1]}"
        why = "\n".join(f"    {line}" for line in child.tail) or "    (no output)"
        return f"node {child.spec.name!r} {what}:\n{why}"

    def _drain(self, out: queue.Queue, wait: float = 0.0) -> None:
        try:
            name, line = out.get(timeout=wait) if wait else out.get_nowait()
            self.echo(name, line)
            while True:
                name, line = out.get_nowait()
                self.echo(name, line)
        except queue.Empty:
            pass

    def stop(self, timeout: float | None = None) -> None:
        """SIGTERM to every node's process group (``stop_last`` nodes once the others are gone),
        SIGKILL to what is left after ``timeout`` (default ``stop_timeout``) in all.  SIGTERM, not
        SIGINT: a node still in Python's start-up (before any project code runs) then ends without a
        KeyboardInterrupt traceback; later every node takes either as a stop (``ros_io.run_node``)."""
        deadline = time.monotonic() + (self.stop_timeout if timeout is None else timeout)
        for last in (False, True):
            alive = [c for c in self.children if c.proc.poll() is None and c.spec.stop_last == last]
            for c in alive:
                c.signal(signal.SIGTERM)
            for c in alive:
                share = deadline - time.monotonic() if last else 0.6 * (deadline - time.monotonic())
                try:
                    c.proc.wait(timeout=max(0.0, share))
                except subprocess.TimeoutExpired:
                    pass
        for c in self.children:
            if c.proc.poll() is None:
                c.signal(signal.SIGKILL)
                c.proc.wait()
            c.signal(signal.SIGKILL)  # anything the node left in its group
