"""The complete cost plug-in example of docs/tutorials/your_own_movement.md, run as written: the class
and the task file (blocks cost-example-class, cost-example-task) into ~/pi2_costs (HOME: a temporary
directory), then its commands (cost-example-commands), in process, through ROS 2 and the analysis; the
two runs give the same costs."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from doc_commands import command

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent


def test_the_cost_example_runs_as_written(ros_env, tmp_path):
    home = tmp_path / "home"
    (home / "pi2_costs").mkdir(parents=True)
    (home / "pi2_costs" / "my_costs.py").write_text(command("cost-example-class"))
    (home / "pi2_costs" / "my_task.yaml").write_text(command("cost-example-task"))
    commands = command("cost-example-commands")
    env = {k: v for k, v in ros_env.items() if k not in ("PYTHONPATH", "PI2_ROOT")}
    env["HOME"] = str(home)
    p = subprocess.run(
        ["bash", "-c", "set -euo pipefail\n" + commands],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    out = home / "pi2_costs"
    in_process = json.loads((out / "in_process.json").read_text())["runs"][0]
    assert in_process["costs"][-1] < 0.5 * in_process["costs"][0]  # it learns
    ros = json.loads((out / "mine.json").read_text())["runs"][0]  # beside the recording
    assert ros["costs"] == in_process["costs"] and ros["task"] == "my_reach"
    assert list((out / "mine").glob("*.csv")), p.stdout[-2000:]  # the analysis read the recording
    assert "Traceback" not in p.stdout + p.stderr
    assert not os.environ.get("PYTHONPATH", "").endswith("pi2_costs")
    assert re.search(r"my_reach\s+pibb-cma", p.stdout)  # the summary table names the task
