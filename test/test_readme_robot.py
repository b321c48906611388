"""Every command of the robot tutorial's blocks robot-sim-arms, robot-external and robot-by-hand
(docs/tutorials/your_own_robot.md) run exactly as written, from the repository root after
``source scripts/env.sh``; the external robot is the package's simulated arm started on its own
(``sim_arm -p controller:=arm_controller`` in the root namespace: the names the command gives)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from doc_commands import command

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parent.parent


def _commands(block: str) -> list[str]:
    """The commands of a marked block (continuation lines joined, comments left out)."""
    joined = re.sub(r"\\\n\s*", "", block)
    return [line for line in joined.splitlines() if line.strip() and not line.lstrip().startswith("#")]


SIM_ARMS = _commands(command("robot-sim-arms"))
EXTERNAL = _commands(command("robot-external"))
BY_HAND = _commands(command("robot-by-hand"))


def _shell(command: str, env: dict, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        ["bash", "-c", f"source scripts/env.sh && exec {command}"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        **kw,
    )


def _stop(p: subprocess.Popen) -> str:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
    try:
        return p.communicate(timeout=15)[0]
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        return p.communicate()[0]


def _completed(out: str, code: int) -> None:
    assert code == 0, out[-3000:]
    assert "Traceback" not in out
    assert re.search(r"^recording: .*\.mcap$", out, re.M), out[-1500:]  # the default name, under $PI2_RUNS_DIR


def test_the_robot_blocks_are_what_this_test_runs():
    assert (len(SIM_ARMS), len(EXTERNAL), len(BY_HAND)) == (2, 1, 3), (SIM_ARMS, EXTERNAL, BY_HAND)
    assert "--robot external" in EXTERNAL[0] and "--reset-service" not in EXTERNAL[0]
    assert "--params-file config/robot_limits_2d.yaml" in EXTERNAL[0]  # the velocity limits it requires


@pytest.mark.parametrize("index", [0, 1])
def test_the_simulated_arm_commands(index, ros_env, tmp_path):
    env = {**ros_env, "PI2_RUNS_DIR": str(tmp_path)}
    p = _shell(SIM_ARMS[index], env)
    out = p.communicate(timeout=300)[0]
    _completed(out, p.returncode)


def test_the_external_robot_command_without_a_reset_service(ros_env, tmp_path):
    env = {**ros_env, "PI2_RUNS_DIR": str(tmp_path)}
    arm = _shell(
        ".venv/lib/sim_robot/sim_arm --ros-args -p model:=arm_2dof -p controller:=arm_controller "
        '-p initial_positions:="[0.0, 0.0]"',
        env,
    )
    try:
        time.sleep(1.0)
        p = _shell(EXTERNAL[0], env)
        out = p.communicate(timeout=300)[0]
    finally:
        arm_out = _stop(arm)
    _completed(out, p.returncode)
    assert "Traceback" not in arm_out
    # the first rollout too starts on time (the arm is at the start before its reset trajectory)
    assert "started late" not in out, out[-3000:]
    result = next(tmp_path.glob("*.json"))  # costed on the arm: the run has no other executor
    assert len(json.loads(result.read_text())["runs"][0]["costs"]) == 2


def test_the_nodes_by_hand_then_a_run_that_waits_for_them(ros_env, tmp_path):
    env = {**ros_env, "PI2_RUNS_DIR": str(tmp_path)}
    by_hand = [_shell(BY_HAND[0], env), _shell(BY_HAND[1], env)]
    try:
        p = _shell(BY_HAND[2], env)
        out = p.communicate(timeout=300)[0]
        assert all(n.poll() is None for n in by_hand)  # they stay (serving that run) until stopped
    finally:
        outs = [_stop(n) for n in by_hand]
    _completed(out, p.returncode)
    assert "Traceback" not in "".join(outs)
    result = next(tmp_path.glob("*.json"))  # --executors 0: the hand-started robot executor did the work
    assert len(json.loads(result.read_text())["runs"][0]["costs"]) == 2
