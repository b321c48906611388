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

from pi2_msgs_py.quiet_start import is_node_process

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
NODES = ("learner", "coordinator", "executor", "recorder")


def test_only_node_processes_get_the_quiet_start():
    assert is_node_process("learner", "__main__")  # python -m pi2_learner.learner_node
    assert is_node_process("recorder", "pi2_recording.recorder_node", script="/venv/lib/pi2_recording/recorder")
    assert not is_node_process("learner", "pi2_learner.learner_node", script="/venv/bin/pytest")
    assert not is_node_process("executor", "dmp_executor.executor_node", script="/venv/bin/robot_executor")


def test_the_packages_import_nothing_heavy_before_a_node_installs_its_handler():
    """``python -m pi2_learner.learner_node`` imports the packages first: they must not load numpy or
    rclpy, so that the node module's first statement (quiet_start) comes before the slow imports."""
    code = (
        "import sys, dmp_executor, pi2_learner, pi2_msgs_py.quiet_start\n"
        "heavy = sorted(m for m in ('numpy', 'rclpy', 'yaml') if m in sys.modules)\n"
        "from pi2_learner import Pi2  # the exports still work\n"
        "from dmp_executor import DiscreteDmp\n"
        "print(heavy, Pi2.__name__, DiscreteDmp.__name__)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[] Pi2 DiscreteDmp", p.stdout + p.stderr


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


@pytest.mark.parametrize("exe,module", [("learner", "pi2_learner.learner_node"), ("sim_arm", "sim_robot.sim_arm_node")])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_process_stopped_while_importing_says_one_line(sig, exe, module):
    """A node process (as its console script ``exe`` would be) signalled after its module's imports
    but before run_node: one line, exit 128 + signal, no traceback."""
    code = (
        "import os, signal, sys, time\n"
        f"sys.argv[0] = '/venv/lib/pkg/{exe}'\n"
        f"import {module}\n"
        f"os.kill(os.getpid(), {int(sig)})\n"
        "time.sleep(5)\n"
        "print('not stopped')\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 128 + sig
    assert p.stderr == f"stopped while starting (signal {int(sig)})\n" and p.stdout == ""


def test_other_programs_keep_keyboard_interrupt():
    code = (
        "import sys, signal, pi2_learner.learner_node, dmp_executor.executor_node, pi2_recording.recorder_node\n"
        "sys.exit(0 if signal.getsignal(signal.SIGINT) is signal.default_int_handler else 1)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=30).returncode == 0
