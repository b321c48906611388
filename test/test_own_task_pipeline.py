"""Learning from a demonstration through ROS 2, as docs/tutorials/your_own_movement.md shows it (blocks
demo-learn and demo-read, as written, in a temporary copy of the workspace): the fitted task
(config/reach_around_2d_demo.yaml, a plug-in cost) learns in the pipeline with the in-process runner's
costs bit for bit, to the cost the page states; the recording holds the demonstration's source and
fit error, and is analysed (no J*: the cost alone) and drawn without errors; block fit-learned-trajectory
fits the recording's learned trajectory back into config/next.yaml, the next run's start at the cost the
run ended at."""

from __future__ import annotations

import json

import numpy as np
import pytest
from doc_commands import command, run, workspace

from dmp_executor.task import load_task
from pi2_analysis import load_run, summary
from pi2_learner.variants import learner_settings

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_a_run_from_a_fitted_demonstration_learns_through_ros_as_in_process(ros_env, tmp_path):
    cwd = workspace(tmp_path / "ws")
    p = run("demo-learn", cwd, ros_env, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    runs = cwd / "runs"
    ros = json.loads((runs / "demo.json").read_text())["runs"][0]  # beside the recording
    ref = json.loads((runs / "demo_in_process.json").read_text())["runs"][0]
    assert ros["costs"] == ref["costs"] and ros["final_theta"] == ref["final_theta"]  # bit for bit
    task_file = cwd / "config" / "reach_around_2d_demo.yaml"
    task, theta = load_task(task_file), learner_settings(task_file)["theta_init"]
    assert ros["costs"][0] == float(task.evaluate(np.asarray(theta)[None])[1].sum())  # it started from the fit
    assert ros["costs"][-1] == pytest.approx(3.36e6, rel=0.005)  # the page's figure after 300 updates

    recording = load_run(runs / "demo.mcap")
    recorded = recording.config["task"]
    assert recorded["task.demo_source"] == task.params["demo_source"]
    assert recorded["task.demo_rms_error"] == task.params["demo_rms_error"]
    assert recorded["task.demo_max_error"] == task.params["demo_max_error"]
    assert recording.config["theta_init"] == theta and recording.optimum is None
    row = summary([recording])[0]
    assert row["optimum"] is None and row["final_over_optimum"] is None and row["final_cost"] == ref["costs"][-1]
    assert "region_clearance" in row

    p = run("demo-read", cwd, ros_env, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    out = runs / "demo"
    assert (out / "summary.csv").is_file() and (out / "path.png").stat().st_size > 0
    assert list(out.glob("*cost*.png")) and list(out.glob("*trajectory*.png")), sorted(f.name for f in out.iterdir())

    p = run("fit-learned-trajectory", cwd, ros_env, timeout=120)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "runs/demo.mcap" in command("fit-learned-trajectory") and "RMS" in p.stdout, p.stdout
    nxt = cwd / "config" / "next.yaml"
    task = load_task(nxt)
    assert task.params["demo_source"].endswith("demo.mcap:/learned_trajectory[300]")  # the last of U + 1
    assert max(task.params["demo_max_error"]) < 1e-6  # a DMP's own movement, fitted back
    theta = np.asarray(learner_settings(nxt)["theta_init"])
    assert float(task.evaluate(theta[None])[1].sum()) == pytest.approx(ros["costs"][-1], rel=1e-6)
