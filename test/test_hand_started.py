"""Nodes started by hand (ros2 run, no launcher): when the learner finishes, the recorder of that
run finalizes its file by itself, without waiting for Ctrl-C; the coordinator and the executor
stay, serving only that run, until they are stopped (README, "Starting the nodes by hand")."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest

from pi2_learner.launcher import find_executable
from pi2_recording.reader import iter_raw, read_metadata

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
TASK = str(ROOT / "config" / "discrete_2d.yaml")


def _start(package, exe, *params, env):
    cmd = [str(find_executable(package, exe)), "--ros-args", "--params-file", TASK]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_the_recorder_finalizes_its_file_when_a_hand_started_learner_finishes(ros_env, tmp_path):
    rec = tmp_path / "by_hand.mcap"
    nodes = {
        "recorder": _start("pi2_recording", "recorder", f"path:={rec}", env=ros_env),
        "coordinator": _start("pi2_learner", "coordinator", env=ros_env),
        "executor": _start("dmp_executor", "executor", env=ros_env),
    }
    learner = _start("pi2_learner", "learner", "updates:=3", "expected_subscribers:=3", "watchers:=1", env=ros_env)
    try:
        out, _ = learner.communicate(timeout=90)
        assert learner.returncode == 0, out
        ended = time.monotonic()
        rec_out, _ = nodes["recorder"].communicate(timeout=20)  # no signal: it ends by itself
        print(f"the recorder ended {time.monotonic() - ended:.1f} s after the learner")
        assert nodes["recorder"].returncode == 0, rec_out
        assert "finalizing the recording" in rec_out
        meta = read_metadata(rec)["pi2_run"]  # finalized (the summary is there)
        assert meta["end"] == "completed" and meta["run_id"] in out
        progress = list(iter_raw(rec, topics=["progress"]))
        assert len(progress) == 4  # updates 0..2 and the final evaluation
        for name in ("coordinator", "executor"):  # they stay, serving that run, until stopped
            assert nodes[name].poll() is None, name
    finally:
        for p in [learner, *nodes.values()]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in [learner, *nodes.values()]:
            try:
                p.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.communicate()
    assert all(p.returncode in (0, 130) for p in nodes.values())
