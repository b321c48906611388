"""The ROS 2 pipeline, run for real (separate processes over DDS, localhost only, a domain id per
test): starting a run.  Behaviour checked: the learner's ``ros2 run`` executable starts, bad
parameters and an unknown variant fail at start with a message that names them and nothing left
running, and a missing executor: the learner waits for it without spinning, and after
start_timeout starts with the executors there."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest
from pipeline_helpers import ROOT
from pipeline_helpers import alive as _alive
from pipeline_helpers import run as _run

from dmp_executor.task import load_task
from pi2_bringup.launcher import find_executable
from pi2_learner.experiment import run_experiment

pytestmark = pytest.mark.ros


def test_ros2_run_layout_starts_the_learner_and_refuses_an_unknown_variant(ros_env):
    exe = find_executable("pi2_learner", "learner")
    assert exe.parent.name == "pi2_learner" and exe.parent.parent.name == "lib"
    bad = subprocess.run(
        [str(exe), "--ros-args", "-p", "variant:=foo"], env=ros_env, capture_output=True, text=True, timeout=60
    )
    assert bad.returncode != 0
    for name in ("variant", "foo", "pi2", "pi2-cma", "pibb", "pibb-cma", "cma-es"):
        assert name in bad.stderr, bad.stderr
    good = subprocess.Popen(
        [str(exe), "--ros-args", "-p", "variant:=pi2-cma"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    lines = []
    for line in good.stdout:
        lines.append(line)
        if "waiting for" in line:
            break
    assert any("pi2-cma" in line for line in lines), lines
    good.send_signal(signal.SIGINT)
    assert good.wait(timeout=5) == 128 + signal.SIGINT


@pytest.mark.parametrize(
    "param,needle",
    [("n_rollouts:=1", "n_rollouts"), ("lambda_init:=-1.0", "lambda_init"), ("theta_init:=[1.0,2.0]", "theta_init")],
)
def test_launcher_refuses_a_bad_learner_parameter_before_starting_anything(param, needle, ros_env):
    ns = f"fail_{uuid.uuid4().hex[:8]}"
    p = _run(
        ["--task", "discrete_2d", "--updates", "5", "--no-record", "--namespace", ns, "-p", param], ros_env, timeout=60
    )
    assert p.returncode == 2
    assert needle in p.stderr and "[learner]" not in p.stdout, p.stdout + p.stderr
    assert _alive(ns) == []


def test_a_bad_parameter_of_one_executor_is_refused_before_starting_anything(ros_env):
    ns = f"fail_{uuid.uuid4().hex[:8]}"
    p = _run(
        [
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--no-record",
            "--namespace",
            ns,
            "--executors",
            "2",
            "--executor-param",
            "1:batch:=-1",
        ],
        ros_env,
        timeout=60,
    )
    assert p.returncode == 2
    assert "parameter 'batch' must be an integer in [0, 1000000]; got -1" in p.stderr, p.stderr
    assert _alive(ns) == []


def test_a_run_starts_without_an_executor_that_never_comes_after_start_timeout(ros_env, tmp_path):
    """The learner waits for the executors it was told of, but not forever: after start_timeout
    it starts with the ones there (they pull their work), and the costs are the usual ones."""
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=1,
        updates=5,
        lambda_init=100.0,
        with_optimum=False,
    )
    res = tmp_path / "r.json"
    p = _run(
        [
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--no-record",
            "--remote-executors",
            "1",
            "-p",
            "start_timeout:=2.0",
            "--result",
            str(res),
        ],
        ros_env,
        timeout=60,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "starting with 2/3 subscriber(s) of 'rollouts' after 2 s (start_timeout)" in p.stdout, p.stdout
    assert json.loads(res.read_text())["runs"][0]["costs"] == ref.costs


def test_unknown_variant_is_refused_by_the_launcher_with_the_allowed_values(ros_env):
    p = _run(["--variant", "foo"], ros_env, timeout=60)
    assert p.returncode == 2
    assert "pibb-cma" in p.stderr and "cma-es" in p.stderr and "'foo'" in p.stderr


def test_without_an_executor_the_learner_waits_says_so_and_does_not_spin(ros_env):
    learner = subprocess.Popen(
        [str(find_executable("pi2_learner", "learner"))],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    coord = subprocess.Popen(
        [str(find_executable("pi2_learner", "coordinator"))],
        env=ros_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        time.sleep(2.0)  # start-up
        cpu0 = _cpu_seconds(learner.pid)
        time.sleep(6.0)
        cpu = _cpu_seconds(learner.pid) - cpu0
        assert learner.poll() is None  # still there
    finally:
        for p in (learner, coord):
            p.send_signal(signal.SIGINT)
        out, _ = learner.communicate(timeout=10)
        coord.wait(timeout=10)
    assert "waiting: 1/2 subscriber(s) of 'rollouts'" in out, out
    print(f"the waiting learner used {cpu:.2f} s of CPU in 6 s")
    assert cpu < 1.0  # a busy loop would use about 6 s of CPU in these 6 s (measured idle: ~0.1 s)
    assert learner.returncode == 130


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
