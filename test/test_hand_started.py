"""Nodes started by hand (ros2 run, no launcher): when the learner finishes, the recorder of that
run finalizes its file by itself, without waiting for Ctrl-C; the coordinator and the executor
stay, serving only that run, until they are stopped.  The four commands of docs/howto/run_beside_other_nodes.md
(block nodes-by-hand), each as written, in a temporary copy of the workspace."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from doc_commands import command, workspace

from pi2_recording.reader import iter_raw, read_metadata

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent


def _commands() -> dict[str, str]:
    """The block's commands by executable name (recorder, coordinator, executor, learner)."""
    lines = [line for line in command("nodes-by-hand").splitlines() if line.strip()]
    return {line.split()[0].rsplit("/", 1)[1]: line for line in lines}


def _start(line: str, cwd: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen(
        ["bash", "-c", f"exec {line}"], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def test_the_recorder_finalizes_its_file_when_a_hand_started_learner_finishes(ros_env, tmp_path):
    commands = _commands()
    assert list(commands) == ["recorder", "coordinator", "executor", "learner"]
    assert "updates:=3" in commands["learner"] and "path:=runs/by_hand.mcap" in commands["recorder"]
    cwd = workspace(tmp_path / "ws")
    rec = cwd / "runs" / "by_hand.mcap"
    nodes = {name: _start(commands[name], cwd, ros_env) for name in ("recorder", "coordinator", "executor")}
    learner = _start(commands["learner"], cwd, ros_env)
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
