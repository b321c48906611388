"""A stop while a node process is still starting (importing numpy and rclpy, before ``ros_io.run_node``
takes over the signals) ends it with one line and exit 128 + signal, not a KeyboardInterrupt traceback.

Each node module calls :func:`quiet_start` as its first statement, naming its executable: the handler
is installed only when the module is the program (``python -m <node module>``, or the ``<executable>``
console script or wrapper), so that other programs that import the module keep Python's
KeyboardInterrupt.  The packages' ``__init__`` import nothing heavy (their exports load on first use),
so the handler is in place before the node's imports.  Nothing is open yet at that point, so exiting
at once loses nothing; ``run_node`` replaces the handler before it creates the node.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["is_node_process", "quiet_start"]


def is_node_process(executable: str, module_name: str, script: str | None = None) -> bool:
    """Whether this process runs the node ``executable`` whose module is ``module_name`` (the caller's
    ``__name__``): the module is ``__main__``, or the program (``sys.argv[0]``) is the executable."""
    program = os.path.basename(sys.argv[0] if script is None and sys.argv else script or "")
    return module_name == "__main__" or program == executable


def quiet_start(executable: str, module_name: str) -> None:
    """Install the one-line stop handler if this process is the node ``executable`` (see the module)."""
    if (
        not is_node_process(executable, module_name)
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        return

    def _stop(signum, _frame):
        os.write(2, f"stopped while starting (signal {signum})\n".encode())
        os._exit(128 + signum)

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
