"""Learning from a demonstration through ROS 2: a demonstration fitted onto a task with a plug-in
cost (config/reach_around_2d.yaml) learns in the pipeline with the in-process runner's costs bit
for bit; the recording holds the demonstration's source and fit error, and is analysed (no J*:
the cost alone) without errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher

from dmp_executor.task import load_task
from pi2_analysis import load_run, plot_costs, plot_trajectory, summary
from pi2_learner.experiment import run_experiment
from pi2_learner.variants import learner_settings

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent


def test_a_run_from_a_fitted_demonstration_learns_through_ros_as_in_process(ros_env, tmp_path):
    t = np.linspace(0.0, 1.0, 121)
    s = t / t[-1]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5  # a minimum-jerk reach straight through the forbidden region
    demo = tmp_path / "reach.csv"
    demo.write_text("time,shoulder,elbow\n" + "".join(f"{a!r},{b!r},{b!r}\n" for a, b in zip(t.tolist(), mj.tolist())))
    task_file = tmp_path / "reach_from_demo.yaml"
    p = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "fit_demo.py"),
            str(demo),
            "--like",
            str(ROOT / "config" / "reach_around_2d.yaml"),
            "--out",
            str(task_file),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    task = load_task(task_file)
    theta = learner_settings(task_file)["theta_init"]
    assert task.cost_name == "terms" and len(theta) == task.n_params

    res, bag = tmp_path / "res.json", tmp_path / "run.mcap"
    p = run_launcher(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_pipeline.py"),
            "--task",
            str(task_file),
            "--updates",
            "6",
            "--seed",
            "2",
            "--result",
            str(res),
            "--record",
            str(bag),
        ],
        ros_env,
        180,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    ros = json.loads(res.read_text())["runs"][0]
    ref = run_experiment(task, "pibb-cma", seed=2, updates=6, lambda_init=100.0, theta_init=theta)
    assert ros["costs"] == ref.costs and ros["final_theta"] == ref.final_theta  # bit for bit
    assert ros["costs"][0] == float(task.evaluate(np.asarray(theta)[None])[1].sum())  # it started from the fit
    assert ref.optimum is None and ros["costs"][-1] < ros["costs"][0]

    run = load_run(bag)
    recorded = run.config["task"]
    assert recorded["task.demo_source"] == f"csv:{demo}"
    assert recorded["task.demo_rms_error"] == task.params["demo_rms_error"]
    assert recorded["task.demo_max_error"] == task.params["demo_max_error"]
    assert run.config["theta_init"] == theta
    assert run.optimum is None
    row = summary([run])[0]
    assert row["optimum"] is None and row["final_over_optimum"] is None and row["final_cost"] == ref.costs[-1]
    assert "region_clearance" in row
    assert plot_costs([run], tmp_path / "costs.png").stat().st_size > 0
    assert plot_trajectory(run, tmp_path / "traj.png").stat().st_size > 0
