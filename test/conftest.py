"""Shared test set-up: ROS 2 isolation (discovery range, domain ids) and the import path.

At import (before any test module imports rclpy):
- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set: no DDS traffic leaves the machine.
- ROS_DOMAIN_ID for this pytest session unless set, in 1..232 from the pid (ids above 232 crash this Fast
  DDS build; LOCALHOST alone does not separate two test runs on one host).
- ROS_LOG_DIR=log/ros when neither it nor HOME is set (rclpy.init needs one of them).
- AMENT_PREFIX_PATH includes sys.prefix (the venv), so ament_index_python finds the packages.
- src/<pkg> goes on sys.path for any of the packages that is not installed, so the numpy-only tests
  run without scripts/bootstrap.sh as well.
- PI2_RUNS_DIR: a temporary directory of the session, where run_pipeline.py puts the recordings it
  makes by default (instead of the checkout's runs/); removed at the end of the session.
At the end of the session the Fast DDS shared-memory files in /dev/shm that appeared during it and
that no process uses any more (participants killed with SIGKILL leave them) are removed
(test/tools/shm.py); files of other runs on the machine are never touched.
"""

import importlib.util
import itertools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
PACKAGES = (
    "pi2_msgs_py",
    "dmp_executor",
    "pi2_recording",
    "pi2_learner",
    "sim_robot",
    "robot_model",
    "pi2_bringup",
    "pi2_analysis",
    "pi2_reproduction",
)
_MAX_DOMAIN_ID = 232  # Fast DDS of these wheels exits inside node creation above 232


def _domain_from(value):
    """ROS_DOMAIN_ID as an int, or None when unset or not a number."""
    try:
        return int(value)
    except (TypeError, ValueError):
        return None


os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if _domain_from(os.environ.get("ROS_DOMAIN_ID")) is None:
    # 143 is coprime with 232: consecutive pids (runs started together) land far apart.
    os.environ["ROS_DOMAIN_ID"] = str((os.getpid() * 143) % _MAX_DOMAIN_ID + 1)
SESSION_DOMAIN_ID = int(os.environ["ROS_DOMAIN_ID"])
if not os.environ.get("HOME") and not os.environ.get("ROS_LOG_DIR"):
    # rclpy.init fails ("Failed to get logging directory") without either
    os.environ["ROS_LOG_DIR"] = str(REPO_ROOT / "log" / "ros")

_ament = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
if sys.prefix not in _ament:
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join([sys.prefix] + _ament)

for _pkg in PACKAGES:
    if importlib.util.find_spec(_pkg) is None:
        sys.path.insert(0, str(REPO_ROOT / "src" / _pkg))

_test_domains = itertools.count(1)

sys.path.insert(0, str(REPO_ROOT / "test" / "tools"))
import shm  # noqa: E402  (test/tools/shm.py)

_SHM_BEFORE = shm.fastdds_files()
_OWN_RUNS_DIR = "PI2_RUNS_DIR" not in os.environ
if _OWN_RUNS_DIR:
    os.environ["PI2_RUNS_DIR"] = tempfile.mkdtemp(prefix="pi2_test_runs_")


def pytest_sessionfinish(session, exitstatus):
    """Remove the session's recordings directory and the stale Fast DDS files it left."""
    if _OWN_RUNS_DIR:
        shutil.rmtree(os.environ["PI2_RUNS_DIR"], ignore_errors=True)
    shm.remove_stale(_SHM_BEFORE)


def run_launcher(cmd, env, timeout):
    """``subprocess.run(cmd, capture_output=True, text=True)`` for a launcher (run_pipeline.py).

    Past ``timeout`` it gets SIGINT, so that it stops the nodes it started (each runs in a session
    of its own: killing the launcher alone would leave them serving, and confusing other tests),
    then SIGKILL if it is still there after 15 s; the TimeoutExpired carries the output.
    """
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGINT)
        try:
            out, err = p.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
        raise subprocess.TimeoutExpired(cmd, timeout, output=out, stderr=err) from None
    return subprocess.CompletedProcess(cmd, p.returncode, out, err)


def next_domain_id():
    """A domain id in 1..232 for one test: counts up from the session's, never equal to it."""
    while True:
        domain = (SESSION_DOMAIN_ID - 1 + next(_test_domains)) % _MAX_DOMAIN_ID + 1
        if domain != SESSION_DOMAIN_ID:
            return domain


@pytest.fixture
def ros_env():
    """Environment for child processes that start ROS 2 nodes: the whole os.environ (children need
    LD_LIBRARY_PATH together with _ROS_WHEELS_BOOTSTRAP_COMPLETE) with a ROS_DOMAIN_ID of its own."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    return env


@pytest.fixture
def repo_root():
    """The repository root (Path)."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def colcon_build(tmp_path_factory):
    """``colcon build`` of the Python packages of src/ (not --symlink-install) into a fresh temporary
    workspace, once for the session (test_packaging.py checks it, test_colcon_run.py runs it).
    Returns the finished process (returncode, output) and the workspace (``install/`` inside)."""
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail("colcon not installed in this venv (bash scripts/bootstrap.sh)")
    base = tmp_path_factory.mktemp("colcon_ws")
    cmd = [
        str(colcon),
        "--log-base",
        str(base / "log"),
        "build",
        "--base-paths",  # the Python packages; control_msgs (ament_cmake) is built by scripts/bootstrap.sh
        *(str(REPO_ROOT / "src" / pkg) for pkg in PACKAGES),
        "--build-base",
        str(base / "build"),
        "--install-base",
        str(base / "install"),
        "--event-handlers",
        "console_direct-",
    ]
    return subprocess.run(cmd, cwd=base, capture_output=True, text=True, timeout=240), base
