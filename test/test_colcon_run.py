"""The colcon-installed nodes, run as a user would run them (issue 3 §7).

A session fixture (conftest, shared with test_packaging.py) builds the workspace once with colcon
(no --symlink-install) into a temporary directory; the tests start ``install/<pkg>/lib/<pkg>/<exe>``
with the environment a user has after sourcing the install's setup script (emulated: PYTHONPATH and
AMENT_PREFIX_PATH prepended with the install's prefixes, in colcon's order; the venv stays on
AMENT_PREFIX_PATH and PATH) and check that the learner refuses an unknown variant listing the
allowed ones, starts with ``variant:=pi2-cma`` and stops on SIGINT with 130, imports the packages
from the install (not from src), and that the executor and coordinator refuse a bad parameter
naming it.

Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (conftest) and a domain id of its own.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from test_packaging import EXECUTABLES, PACKAGES, assert_ament_layout

pytestmark = [pytest.mark.slow, pytest.mark.ros]

ALLOWED_VARIANTS = ("pi2", "pi2-cma", "pibb", "pibb-cma", "cma-es", "lq-cma-es")
# colcon sources the packages in topological order (ties by name) and each prepends itself: the last
# one comes first
SOURCE_ORDER = (
    "pi2_msgs_py",
    "pi2_recording",
    "robot_model",
    "dmp_executor",
    "sim_robot",
    "pi2_learner",
    "pi2_analysis",
    "pi2_bringup",
    "pi2_reproduction",
)
LEARNER_IMPORTS = ("pi2_msgs_py", "dmp_executor", "pi2_learner")  # what the learner executable loads
START_TIMEOUT = 120  # guards against a hang only; no test asserts on how long start-up takes


@pytest.fixture(scope="module")
def install(colcon_build) -> Path:
    """The session's colcon build of src/ into a fresh temporary directory (conftest)."""
    proc, base = colcon_build
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return base / "install"


def site_packages(install: Path, pkg: str) -> Path:
    found = sorted((install / pkg / "lib").glob("python3*/site-packages"))
    assert found, f"no lib/python3*/site-packages under {install / pkg}"
    return found[0]


def sourced_env(install: Path, base: dict[str, str]) -> dict[str, str]:
    """``base`` as it would be after ``. install/setup.sh`` (what setup.bash does too): each package
    prepends its site-packages to PYTHONPATH and its prefix to AMENT_PREFIX_PATH, in source order;
    the venv (exported to AMENT_PREFIX_PATH first, as the notes say) stays behind them.  The ROS wheels'
    bootstrap guard is dropped, as in a fresh shell: each node re-executes itself with its libraries."""
    env = dict(base)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    ament = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in ament:
        ament.append(sys.prefix)
    pythonpath = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    for pkg in SOURCE_ORDER:
        ament.insert(0, str(install / pkg))
        pythonpath.insert(0, str(site_packages(install, pkg)))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(ament)
    env["PYTHONPATH"] = os.pathsep.join(pythonpath)
    venv_bin = str(Path(sys.executable).parent)
    path = [p for p in env.get("PATH", "").split(os.pathsep) if p and p != venv_bin]
    env["PATH"] = os.pathsep.join([venv_bin] + path)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and 1 <= int(env["ROS_DOMAIN_ID"]) <= 232
    return env


@pytest.fixture
def user_env(install, ros_env):
    return sourced_env(install, ros_env)


def exe(install: Path, pkg: str, name: str) -> Path:
    return install / pkg / "lib" / pkg / name


def interpreter(script: Path) -> str:
    """The interpreter of an installed console script (its shebang)."""
    first = script.read_text().splitlines()[0]
    assert first.startswith("#!"), first
    return first[2:].strip().split()[0]


# -- the layout ----------------------------------------------------------------------------------------
def test_colcon_installs_every_executable_under_lib(install):
    for pkg in PACKAGES:
        assert_ament_layout(install / pkg, pkg)
    for pkg, exes in EXECUTABLES.items():
        for name in exes:  # console scripts of this venv's interpreter (where rclpy is)
            assert Path(interpreter(exe(install, pkg, name))).parent == Path(sys.executable).parent
    # the Fast DDS profile every node loads (pi2_msgs_py.ros_io.FASTDDS_PROFILE) is installed with it
    assert (
        "leaseDuration" in (site_packages(install, "pi2_msgs_py") / "pi2_msgs_py" / "fastdds_profile.xml").read_text()
    )


def test_emulated_environment_is_what_the_setup_script_gives(install, ros_env):
    """The emulation above against the real thing: source the install's setup script in sh."""
    script = install / "setup.bash" if (install / "setup.bash").exists() else install / "setup.sh"
    shell = shutil.which("bash" if script.name == "setup.bash" else "sh")
    if shell is None:
        pytest.skip(f"no shell to source {script.name}")
    base = {k: v for k, v in ros_env.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    base["AMENT_PREFIX_PATH"] = sys.prefix
    out = subprocess.run([shell, "-c", f'. "{script}" && env -0'], env=base, capture_output=True, timeout=60)
    assert out.returncode == 0, out.stderr.decode()
    real = dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)
    mine = sourced_env(install, base)
    assert real["PYTHONPATH"].split(os.pathsep) == mine["PYTHONPATH"].split(os.pathsep)
    assert real["AMENT_PREFIX_PATH"].split(os.pathsep) == mine["AMENT_PREFIX_PATH"].split(os.pathsep)


# -- (c) the packages come from the install --------------------------------------------------------------
def test_installed_interpreter_imports_the_packages_from_the_install(install, user_env):
    script = exe(install, "pi2_learner", "learner")
    code = (
        "import importlib.metadata as m, pi2_learner, dmp_executor, pi2_msgs_py, pi2_recording\n"
        "for mod in (pi2_learner, dmp_executor, pi2_msgs_py, pi2_recording): print(mod.__name__, mod.__file__)\n"
        "print('dist', m.distribution('pi2-learner')._path)\n"
    )
    p = subprocess.run(
        [interpreter(script), "-c", code], env=user_env, capture_output=True, text=True, timeout=START_TIMEOUT
    )
    assert p.returncode == 0, p.stdout + p.stderr
    where = dict(line.split(" ", 1) for line in p.stdout.splitlines())
    for pkg in LEARNER_IMPORTS:
        assert Path(where[pkg]).is_relative_to(site_packages(install, pkg)), (pkg, where[pkg])
    # the console script loads its entry point through this distribution's metadata
    assert Path(where["dist"]).is_relative_to(site_packages(install, "pi2_learner")), where["dist"]


def test_installed_learner_itself_runs_the_installed_code(install, user_env):
    """The executable, not just its interpreter: python -v names the file each package came from."""
    env = dict(user_env, PYTHONVERBOSE="1")
    p = subprocess.run(
        [str(exe(install, "pi2_learner", "learner")), "--ros-args", "-p", "variant:=foo"],
        env=env,
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT,
    )
    assert p.returncode != 0
    for pkg in LEARNER_IMPORTS:  # the learner needs no recording or simulator code
        paths = set(re.findall(rf"(/\S*/{pkg}/(?:__pycache__/)?__init__\.\S*?)'?(?:\s|$)", p.stderr))
        assert paths, f"no import of {pkg} in the verbose output"
        outside = [q for q in paths if not Path(q).is_relative_to(site_packages(install, pkg))]
        assert not outside, f"{pkg} imported from outside the install: {outside}"


# -- (a), (b) the learner ------------------------------------------------------------------------------
def test_learner_refuses_an_unknown_variant_and_lists_the_allowed_ones(install, user_env):
    p = subprocess.run(
        [str(exe(install, "pi2_learner", "learner")), "--ros-args", "-p", "variant:=foo"],
        env=user_env,
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT,
    )
    assert p.returncode != 0
    assert "'variant'" in p.stderr and "'foo'" in p.stderr, p.stderr
    listed = re.search(r"one of ([^;\n]+)", p.stderr)
    assert listed, p.stderr
    assert {v.strip() for v in listed.group(1).split(",")} == set(ALLOWED_VARIANTS), p.stderr
    from pi2_learner.variants import VARIANTS

    assert set(VARIANTS) == set(ALLOWED_VARIANTS)


def _lines(proc: subprocess.Popen) -> queue.Queue[str | None]:
    q: queue.Queue[str | None] = queue.Queue()

    def read():
        for line in proc.stdout:
            q.put(line)
        q.put(None)

    threading.Thread(target=read, daemon=True).start()
    return q


def test_learner_starts_with_pi2_cma_and_stops_on_sigint(install, user_env):
    proc = subprocess.Popen(
        [str(exe(install, "pi2_learner", "learner")), "--ros-args", "-p", "variant:=pi2-cma"],
        env=user_env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    seen = []
    try:
        lines = _lines(proc)
        while True:
            try:
                line = lines.get(timeout=START_TIMEOUT)
            except queue.Empty:
                pytest.fail(f"no 'waiting for' line; output so far: {seen}")
            assert line is not None, f"the learner exited with {proc.wait()}: {seen}"
            seen.append(line)
            if "waiting for" in line:
                break
        assert "pi2-cma" in line, line
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=5) == 128 + signal.SIGINT  # 130
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


# -- (d) the executor and the coordinator --------------------------------------------------------------
@pytest.mark.parametrize(
    "pkg,name,param,needles",
    [
        ("dmp_executor", "executor", "task.kind:=spiral", ("task.kind", "spiral", "discrete", "rhythmic")),
        ("pi2_learner", "coordinator", "retry_timeout:=-1.0", ("retry_timeout",)),
    ],
)
def test_installed_node_refuses_a_bad_parameter_naming_it(install, user_env, pkg, name, param, needles):
    p = subprocess.run(
        [str(exe(install, pkg, name)), "--ros-args", "-p", param],
        env=user_env,
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT,
    )
    assert p.returncode != 0, p.stdout + p.stderr
    for needle in needles:
        assert needle in p.stderr, p.stderr
