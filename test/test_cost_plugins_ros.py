"""Cost plug-ins as ROS parameters: the cost's own schema drives the task.cost_params.* declarations
(so -p and --params-file work), and a bad cost makes a node exit 2 at start, naming the cost."""

from __future__ import annotations

import subprocess
import textwrap
from pathlib import Path

import pytest

from pi2_bringup.launcher import find_executable

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
REACH = str(ROOT / "config" / "reach_around_2d.yaml")
D2 = str(ROOT / "config" / "discrete_2d.yaml")


def _declared(args):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from dmp_executor.task_params import declare_task
    from pi2_msgs_py.params import CommandLine

    ctx = Context()
    argv = ["x", "--ros-args", *args]
    rclpy.init(context=ctx, args=argv)
    try:
        node = Node("cost_params_probe", context=ctx)
        try:
            task = declare_task(node, CommandLine.parse(argv).given(node.get_name()))
            described = (
                node.describe_parameter("task.cost_params.region_center").description
                if node.has_parameter("task.cost_params.region_center")
                else None
            )
            return task, described
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_cost_params_are_declared_from_the_cost_schema_and_take_params_file_and_p():
    task, described = _declared(["--params-file", REACH, "-p", "task.cost_params.goal_weight:=5.0"])
    assert task.cost_name == "terms"
    assert task.cost.weights["goal_weight"] == 5.0  # -p over the file
    assert task.cost.weights["region_weight"] == 1e8  # the file
    assert task.cost.region[0].tolist() == [0.55, 0.45]
    assert described.startswith("cost terms: centre c of the forbidden region")
    # the paper's task: the cost declares no parameters of its own
    task, described = _declared(["--params-file", D2])
    assert task.cost_name == "via_point" and described is None


def test_an_undeclared_cost_parameter_is_refused():
    from pi2_msgs_py.ros_io import StartupError

    with pytest.raises(
        StartupError,
        match=r"task\.cost_params\.goal_wieght are not task fields .* cost 'terms' "
        r"\(its cost parameters: .*task\.cost_params\.goal_weight",
    ):
        _declared(["--params-file", REACH, "-p", "task.cost_params.goal_wieght:=5.0"])


NAN_COST = """
import numpy as np

class NanCost:
    def __init__(self, context):
        pass

    def __call__(self, rollouts, theta):
        return np.full(rollouts.positions.shape[:2], np.nan)
"""


@pytest.mark.parametrize(
    "node, args, words",
    [
        (
            "executor",
            ["--params-file", D2, "-p", "task.cost:=no_such_pkg.costs:Reach"],
            ["task.cost 'no_such_pkg.costs:Reach'", "cannot import module 'no_such_pkg.costs'"],
        ),
        (
            "learner",
            ["--params-file", REACH, "-p", "task.cost_params.region_radius:=[0.1]"],
            ["task.cost_params.region_radius must have 2 values"],
        ),
        (
            "executor",
            ["--params-file", REACH, "-p", "task.cost_params.speed:=1.0"],
            ["task.cost_params.speed", "goal_weight"],
        ),
        (
            "coordinator",
            ["--params-file", D2, "-p", "task.cost:=nan_cost:NanCost"],
            ["cost 'nan_cost:NanCost' returned 100 NaN or inf value(s)"],
        ),
    ],
)
def test_a_node_refuses_a_bad_cost_at_start(node, args, words, ros_env, tmp_path):
    (tmp_path / "nan_cost.py").write_text(textwrap.dedent(NAN_COST))
    env = dict(ros_env, PYTHONPATH=f"{tmp_path}:{ros_env.get('PYTHONPATH', '')}")
    pkg = "dmp_executor" if node == "executor" else "pi2_learner"
    p = subprocess.run(
        [str(find_executable(pkg, node)), "--ros-args", *args], env=env, capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)


def test_the_launcher_refuses_a_bad_cost_before_any_node_starts(ros_env, tmp_path):
    import sys

    bad = tmp_path / "bad_cost.yaml"
    bad.write_text(Path(REACH).read_text().replace("cost: terms", "cost: my_missing_pkg.costs:Reach"))
    p = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_pipeline.py"),
            "--task",
            str(bad),
            "--updates",
            "2",
            "--no-record",
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "task.cost 'my_missing_pkg.costs:Reach': cannot import module 'my_missing_pkg.costs'" in p.stderr
    assert "Traceback" not in p.stderr and "run:" not in p.stdout  # nothing was started
