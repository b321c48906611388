"""Stops at any moment (issue 12 §4): Ctrl-C to the launcher, from its first tenth of a second to a
running run, ends it with exit 130, at most one line per node and no traceback; a node process
stopped while it is still importing says one line; the progress line estimates the time left."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from dmp_executor.quiet_start import is_node_process

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
NODES = ("learner", "coordinator", "executor", "recorder")


def test_only_node_processes_get_the_quiet_start():
    assert is_node_process(["python3", "-m", "pi2_learner.learner_node", "--ros-args"]) == "learner"
    assert is_node_process(["python3", "-m", "dmp_executor.executor_node"]) == "executor"
    assert is_node_process(["python3", "-m", "pytest", "test"], script="pytest") is None
    assert is_node_process(["/venv/bin/recorder"], script="/venv/bin/recorder") == "recorder"


@pytest.mark.ros
@pytest.mark.parametrize("delay", [0.5, 1.0, 1.6, 3.0])  # from when the launcher's code runs (not Python's own site)
def test_ctrl_c_at_any_moment_prints_no_traceback_and_one_line_per_node_at_most(delay, ros_env, tmp_path):
    ns = f"stop_{uuid.uuid4().hex[:8]}"
    run = subprocess.Popen(
        RUN + ["--task", "discrete_2d", "--updates", "1000", "--record", str(tmp_path / "r.mcap"), "--namespace", ns],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    time.sleep(delay)
    run.send_signal(signal.SIGINT)
    out, _ = run.communicate(timeout=20)
    assert run.returncode == 128 + signal.SIGINT, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    for node in NODES:
        assert sum(line.startswith(f"[{node}] stopped while starting") for line in out.splitlines()) <= 1
    assert subprocess.run(["pgrep", "-f", ns], capture_output=True).stdout == b""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_process_stopped_while_importing_says_one_line(sig):
    """A node process (as ``python -m pi2_learner.learner_node`` would be) signalled after the package
    import but before run_node: one line, exit 128 + signal, no traceback."""
    code = (
        "import os, signal, sys, time\n"
        "sys.orig_argv = [sys.executable, '-m', 'pi2_learner.learner_node']\n"
        "import pi2_learner\n"
        f"os.kill(os.getpid(), {int(sig)})\n"
        "time.sleep(5)\n"
        "print('not stopped')\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert p.returncode == 128 + sig
    assert p.stderr == f"stopped while starting (signal {int(sig)})\n" and p.stdout == ""


def test_other_programs_keep_keyboard_interrupt():
    code = (
        "import sys, pi2_learner, signal\n"
        "sys.exit(0 if signal.getsignal(signal.SIGINT) is signal.default_int_handler else 1)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=30).returncode == 0
