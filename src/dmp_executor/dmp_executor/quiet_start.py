"""A stop while a node process is still starting (importing numpy and rclpy, before ``ros_io.run_node``
takes over the signals) ends it with one line and exit 128 + signal, not a KeyboardInterrupt traceback.

Installed by the first import of ``dmp_executor`` or ``pi2_learner`` (their ``__init__`` calls
:func:`quiet_until_running` before any heavy import), and only in a process started as one of the
nodes (``python -m <node module>`` or a ``bin/<node>`` console script): other programs that import
the packages keep Python's KeyboardInterrupt.  Nothing is open yet at that point, so exiting at
once loses nothing; ``run_node`` replaces the handler before it creates the node.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["NODE_MODULES", "is_node_process", "quiet_until_running"]

NODE_MODULES = {
    "pi2_learner.learner_node": "learner",
    "pi2_learner.coordinator_node": "coordinator",
    "pi2_learner.recorder_node": "recorder",
    "dmp_executor.executor_node": "executor",
}


def is_node_process(argv: list[str] | None = None, script: str | None = None) -> str | None:
    """The node this process was started as (from ``sys.orig_argv`` / ``sys.argv[0]``), else None."""
    argv = list(getattr(sys, "orig_argv", []) if argv is None else argv)
    for i, arg in enumerate(argv[:-1]):
        if arg == "-m":
            return NODE_MODULES.get(argv[i + 1])
    name = os.path.basename(sys.argv[0] if script is None and sys.argv else script or "")
    return name if name in NODE_MODULES.values() else None


def quiet_until_running() -> None:
    node = is_node_process()
    if node is None or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return

    def _stop(signum, _frame):
        os.write(2, f"stopped while starting (signal {signum})\n".encode())
        os._exit(128 + signum)

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
