"""Shared helpers of the ROS 2 pipeline tests (test_pipeline_costs, test_pipeline_startup,
test_pipeline_faults): the launcher's and the spy's command lines, ``run`` (the launcher to its end,
never recording into runs/) and ``alive`` (the processes still running under a test's namespace)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from conftest import run_launcher

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
SPY = [sys.executable, str(ROOT / "test" / "tools" / "ros_spy.py")]


def alive(marker: str) -> list[str]:
    """Processes whose command line contains ``marker`` (a namespace unique to the test)."""
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line and str(os.getpid()) != line.split()[0]]


def run(args, env, timeout=120):
    """``scripts/run_pipeline.py args`` to its end (conftest.run_launcher); --no-record unless the
    arguments say how to record."""
    if "--record" not in args and "--no-record" not in args:  # the default is runs/…: tests write to tmp only
        args = [*args, "--no-record"]
    return run_launcher(RUN + args, env, timeout)
