"""The 7-DOF example (config/reach_around_7d.yaml) learned on the simulated arm through ROS 2
(run_pipeline.py --robot sim, the commands of docs/tutorials/your_own_robot.md as written): the
Cartesian cost falls by a large factor in a short run, the measured cost of θ = 0 is the in-process
(kinematic) one within the tracking error, the executed hand path is recorded, clears the obstacle and
is drawn beside the planned one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from doc_commands import run, workspace

from dmp_executor.measured_motion import settled_report
from dmp_executor.task import load_task
from pi2_analysis import load_run, plot_hand_path, summary

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / "config" / "reach_around_7d.yaml"


@pytest.mark.slow
def test_reach_around_7d_learns_on_the_simulated_arm(ros_env, tmp_path):
    """The robot tutorial's block arm7-on-the-arm as written, in a temporary copy of the workspace."""
    cwd = workspace(tmp_path / "ws")
    p = run("arm7-on-the-arm", cwd, ros_env, timeout=400)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    rec, res = cwd / "runs" / "arm7.mcap", cwd / "runs" / "arm7.json"  # the result beside the recording
    costs = json.loads(res.read_text())["runs"][0]["costs"]
    assert costs[-1] < costs[0] / 5, costs  # measured on the arm
    task = load_task(TASK)
    kinematic = task.evaluate(np.zeros((1, task.n_params)))[1].sum()
    assert 0.8 < costs[0] / kinematic < 1.5, (costs[0], kinematic)  # θ = 0: measured against integrated
    run_ = load_run(rec)
    executed = run_.executed_trajectory(10)  # the movement, its settle phase, the settled state last
    assert executed is not None and len(executed.times) >= task.n_steps
    report = settled_report(task.constraint_report, executed.positions, task.n_steps)
    assert report["obstacle_clearance"] > 0.0 and report["hand_via_distance"] < 0.05, report
    assert report["hand_goal_distance"] < 0.02, report
    # the result and the analysis give the same measured figures, of what the robot did
    assert json.loads(res.read_text())["runs"][0]["measured_constraints"] == report
    row = summary([run_])[0]
    assert row["measured_hand_goal_distance"] == report["hand_goal_distance"]
    planned = run_.learned_trajectory(10).positions
    assert np.abs(executed.positions[: task.n_steps] - planned).max() < 0.05  # rad: the arm tracks its plan
    png = plot_hand_path(run_, tmp_path / "hand.png")
    assert png.stat().st_size > 20_000
    # the block's analysis command: the hand's path beside the joint-space plot
    assert {"arm7_trajectory.png", "arm7_hand_path.png"} <= {f.name for f in (cwd / "runs" / "arm7").iterdir()}
