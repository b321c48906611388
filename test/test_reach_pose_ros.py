"""The pose example (config/reach_pose_6d.yaml) learned on the simulated 6-joint arm through ROS 2, by the
command of docs/howto/reach_a_pose.md: the launcher solves the pose once and every node uses that joint
goal (the recording's task holds it), and the executed motion of the last iteration ends at the tool's
pose, passes the via-point and clears the box."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher
from doc_commands import command

from dmp_executor.task import load_task
from pi2_analysis import load_run

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / "config" / "reach_pose_6d.yaml"


@pytest.mark.slow
def test_reach_pose_6d_learns_on_the_simulated_arm(ros_env, tmp_path):
    for name in ("config", "scripts", "src"):
        (tmp_path / name).symlink_to(ROOT / name)
    p = run_launcher(["bash", "-c", f"cd {tmp_path} && exec {command('reach_pose_on_sim').strip()}"], ros_env, 600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    task = load_task(TASK)
    assert f"goal pose of 'tool' at task.goal = {task.params['goal']!r}" in p.stdout
    result = json.loads((tmp_path / "runs" / "reach_pose_6d_sim.json").read_text())["runs"][0]
    assert result["solved_pose"]["goal"]["joints"] == task.params["goal"]
    run = load_run(tmp_path / "runs" / "reach_pose_6d_sim.mcap")
    assert run.task.params["goal"] == task.params["goal"]  # the joint goal the nodes used, recorded
    executed = run.executed_trajectory(run.updates_done)
    assert executed is not None
    report = task.constraint_report(executed.positions)
    assert report["hand_goal_distance"] < 0.01 and report["hand_orientation_error"] < 0.05, report
    assert report["obstacle_clearance"] > 0.0 and report["hand_via_distance"] < 0.02, report
    assert result["costs"][-1] < result["costs"][0] / 20
    assert np.isfinite(result["robot_time"])
