"""Parameters refused before anything starts (issue 12 §1): one table per node (pi2_msgs_py/params.py,
node_params.py, executor_params.py) that the nodes declare and the launcher checks against; the same
message from both; unknown names refused with the nearest; an integer accepted for a double; the
learner's options checked per variant; nothing started and no file made when the launcher refuses."""

from __future__ import annotations

import math
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from conftest import run_launcher

from dmp_executor.executor_params import EXECUTOR_PARAMS
from pi2_bringup.launcher import find_executable
from pi2_bringup.preflight import check_node_args
from pi2_learner.node_params import COORDINATOR_PARAMS, LEARNER_PARAMS
from pi2_msgs_py.params import (
    CommandLine,
    ParamError,
    ParamSpec,
    check_value,
    nearest,
    parse_value,
    read_params_files,
)
from pi2_recording.recorder_params import RECORDER_PARAMS

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
D2 = str(ROOT / "config" / "discrete_2d.yaml")
R2 = str(ROOT / "config" / "rhythmic_2d.yaml")


# -- the table's checks (pure) ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "spec,value,message",
    [
        (
            ParamSpec("lambda_init", "double", 1.0, "", 0.0, 1e300, low_open=True),
            -1,
            "parameter 'lambda_init' must be a number > 0; got -1",
        ),
        (
            ParamSpec("lambda_init", "double", 1.0, "", 0.0, 1e300, low_open=True),
            0.0,
            "parameter 'lambda_init' must be a number > 0; got 0.0",
        ),
        (
            ParamSpec("latency", "double", 0.0, "", 0.0, 3600.0),
            -1,
            "parameter 'latency' must be a number in [0, 3600]; got -1",
        ),
        (ParamSpec("n", "integer", 2, "", 2, 10), 1.5, "parameter 'n' must be an integer in [2, 10]; got 1.5"),
        (ParamSpec("n", "integer", 2, "", 2), True, "parameter 'n' must be an integer >= 2; got True"),
        (ParamSpec("v", "string", "a", "", choices=("a", "b")), "c", "parameter 'v' must be one of a, b; got 'c'"),
        (
            ParamSpec("v", "string", "", "", pattern="[a-z]{0,3}", pattern_text="up to 3 letters"),
            "abcd",
            "parameter 'v' must be up to 3 letters; got 'abcd'",
        ),
        (ParamSpec("flag", "bool", False, ""), "yes", "parameter 'flag' must be true or false; got 'yes'"),
        (ParamSpec("theta", "double_array", None, ""), ["x"], "parameter 'theta' must be a list of numbers; got ['x']"),
    ],
)
def test_a_bad_value_names_the_parameter_the_value_and_what_is_allowed(spec, value, message):
    with pytest.raises(ParamError) as info:
        check_value(spec, value)
    assert str(info.value) == message


def test_an_integer_is_a_number_for_a_double_parameter():
    spec = ParamSpec("lambda_init", "double", 1.0, "", 0.0, 1e300, low_open=True)
    assert check_value(spec, 5) == 5.0 and isinstance(check_value(spec, 5), float)
    assert check_value(ParamSpec("t", "double_array", None, ""), [0, 1.5]) == [0.0, 1.5]


def test_one_checker_reads_ros_values_strictly_and_python_values_by_conversion():
    """check_value is the checker of every schema (ROS parameters, learner options, task fields,
    cost parameters): as ROS gives values it refuses 5.0 for an integer and an array for a list;
    converting (a task file read in Python) it takes them; each caller words the refusal its way."""
    import numpy as np

    n = ParamSpec("n", int, None, "", 1, 10)  # a Python type is stored as its name
    assert n.type == "integer" and n.kind == "an integer"
    with pytest.raises(ParamError, match=r"parameter 'n' must be an integer in \[1, 10\]; got 5.0"):
        check_value(n, 5.0)
    assert check_value(n, 5.0, convert=True) == 5 and isinstance(check_value(n, np.int64(5), convert=True), int)
    with pytest.raises(ParamError, match="got 11"):
        check_value(n, 11, convert=True)
    assert check_value(n, 11, convert=True, ranges=False) == 11
    xs = ParamSpec("xs", list, None, "", finite=True)
    assert check_value(xs, np.array([1, 2]), convert=True) == [1.0, 2.0]
    with pytest.raises(ParamError):
        check_value(xs, np.array([1, 2]))
    reasons = []
    for value in ("a", [1.0, float("inf")]):
        with pytest.raises(KeyError):
            check_value(xs, value, convert=True, fail=lambda spec, v, why: reasons.append(why) or KeyError(why))
    assert reasons == ["type", "finite"]
    for spec, value in ((xs, [1.0, float("inf")]), (ParamSpec("x", float, None, "", finite=True), float("-inf"))):
        with pytest.raises(ParamError):  # as ROS gives them too
            check_value(spec, value)
    from pi2_msgs_py.params import integer_at_least, positive

    assert positive("h", 2) == 2.0 and integer_at_least("K", 4.0, 2) == 4
    for bad, words in (("x", "a number > 0"), (0, "a finite number > 0"), (float("inf"), "a finite number > 0")):
        with pytest.raises(ValueError, match=f"^h must be {words}, got {bad!r}$"):
            positive("h", bad)
    with pytest.raises(ValueError, match="^K must be an integer >= 2, got 1.5$"):
        integer_at_least("K", 1.5, 2)


def test_command_line_values_are_read_as_ros_reads_them():
    assert parse_value("5") == 5 and parse_value("5.0") == 5.0 and parse_value("-1") == -1
    assert parse_value("true") is True and parse_value("[1.0, 2]") == [1.0, 2]
    assert parse_value("runs/x.mcap") == "runs/x.mcap" and parse_value("") == ""
    line = CommandLine.parse(["--params-file", "a.yaml", "-r", "__node:=x", "-p", "h:=5"], ros_args_only=True)
    assert line.params_files == ["a.yaml"] and line.assignments == [("h", 5)] and line.node_name == "x"
    # a process's argv: only what follows --ros-args (up to --) is ROS's
    line = CommandLine.parse(["prog", "-p", "a:=1", "--ros-args", "-p", "b:=2", "--", "-p", "c:=3"])
    assert line.assignments == [("b", 2)]


def test_nearest_known_name():
    assert nearest("lamda_init", LEARNER_PARAMS) == "lambda_init"
    assert nearest("latencyy", EXECUTOR_PARAMS) == "latency"
    assert nearest("zzzz", LEARNER_PARAMS) is None


def test_params_files_give_each_node_its_sections(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "/**:\n  ros__parameters: {h: 1.0, task: {n_steps: 50}}\n"
        "learner:\n  ros__parameters: {h: 2.0}\nexecutor:\n  ros__parameters: {latency: 0.5}\n"
    )
    assert read_params_files([f], "learner") == {"h": 2.0, "task.n_steps": 50}
    assert read_params_files([f], "executor") == {"h": 1.0, "task.n_steps": 50, "latency": 0.5}
    with pytest.raises(ParamError, match="does not exist"):
        read_params_files([tmp_path / "none.yaml"], "learner")


# -- the launcher's check (pure) -------------------------------------------------------------------
def _learner(*args, user=()):
    return check_node_args("pi2_learner", "learner", "learner", ["--params-file", D2, *args], user_params=user)


def test_unknown_names_are_refused_with_the_nearest_known_one(tmp_path):
    with pytest.raises(ParamError, match=r"unknown parameter 'lamda_init' of the learner .*did you mean 'lambda_init'"):
        _learner("-p", "lamda_init:=10")
    with pytest.raises(ParamError, match=r"unknown parameter 'latencyy' of the executor .*did you mean 'latency'"):
        check_node_args("dmp_executor", "executor", "executor", ["-p", "latencyy:=0.1"])
    f = tmp_path / "mine.yaml"
    f.write_text("/**:\n  ros__parameters: {eigenvalue_flor: 0.01}\n")
    with pytest.raises(ParamError, match=r"mine.yaml: unknown parameter 'eigenvalue_flor'.*'eigenvalue_floor'"):
        _learner("--params-file", str(f))
    # a name another node declares is fine in a shared params file (the executor has no lambda_init)
    check_node_args("dmp_executor", "executor", "executor", ["--params-file", D2])


def test_task_fields_are_checked_by_building_the_task():
    with pytest.raises(ParamError, match="task.via_pont"):
        _learner("-p", "task.via_pont:=[0.1, 0.2]")
    with pytest.raises(ParamError, match="via_point"):
        _learner("-p", "task.via_point:=[0.1]")


def test_the_learner_options_are_checked_against_the_variant():
    with pytest.raises(ParamError, match=r"parameter 'decay' is an option of pibb only, not of variant 'pibb-cma'"):
        _learner("-p", "decay:=0.5", user=["decay"])
    assert _learner("-p", "variant:=pibb", "-p", "decay:=0.5", user=["variant", "decay"]).decay == 0.5
    # the rhythmic task file's eigenvalue floor is a setting for the CMA variants: PI^BB runs with it
    check_node_args(
        "pi2_learner", "learner", "learner", ["--params-file", R2, "-p", "variant:=pibb"], user_params=["variant"]
    )
    with pytest.raises(ParamError, match="n_rollouts .* >= 4 for cma-es"):
        _learner("-p", "variant:=cma-es", "-p", "n_rollouts:=3")
    with pytest.raises(ParamError, match="theta_init must have P = J·D = 20"):
        _learner("-p", "theta_init:=[1.0, 2.0]")


# -- nodes and launcher, for real ------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.parametrize(
    "node,node_args,launcher_args",
    [
        ("learner", ["-p", "lambda_init:=-1"], ["-p", "lambda_init:=-1"]),
        ("learner", ["-p", "n_rollouts:=1"], ["-p", "n_rollouts:=1"]),
        ("learner", ["-p", "variant:=pibb-cma", "-p", "decay:=0.5"], ["--variant", "pibb-cma", "-p", "decay:=0.5"]),
        ("executor", ["-p", "latency:=-1"], ["--executor-param", "latency:=-1"]),
        ("coordinator", ["-p", "retry_timeout:=0"], ["--coordinator-param", "retry_timeout:=0"]),
    ],
)
def test_a_node_by_hand_and_the_launcher_say_the_same(node, node_args, launcher_args, ros_env, tmp_path):
    pkg = "dmp_executor" if node == "executor" else "pi2_learner"
    by_hand = subprocess.run(
        [str(find_executable(pkg, node)), "--ros-args", "--params-file", D2, *node_args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert by_hand.returncode == 2, by_hand.stderr
    record = tmp_path / "run.mcap"
    ns = f"same_{uuid.uuid4().hex[:8]}"
    launched = run_launcher(
        RUN + ["--task", "discrete_2d", "--updates", "3", "--record", str(record), "--namespace", ns, *launcher_args],
        ros_env,
        timeout=60,
    )
    assert launched.returncode == 2
    assert launched.stderr.strip() == by_hand.stderr.strip()
    assert "Traceback" not in launched.stderr + by_hand.stderr
    assert "run:" not in launched.stdout and not record.exists() and list(tmp_path.iterdir()) == []
    assert subprocess.run(["pgrep", "-f", ns], capture_output=True).stdout == b""


@pytest.mark.ros
def test_the_launcher_refuses_a_misspelled_name_and_lists_task_names(ros_env):
    p = run_launcher(RUN + ["--no-record", "-p", "lamda_init:=10"], ros_env, timeout=60)
    assert p.returncode == 2 and "did you mean 'lambda_init'?" in p.stderr and "run:" not in p.stdout
    p = run_launcher(RUN + ["--no-record", "--task", "discrete3d"], ros_env, timeout=60)
    assert p.returncode == 2
    assert "'discrete3d' is neither one of discrete_2d, discrete_3d, rhythmic_2d, rhythmic_3d" in p.stderr


@pytest.mark.ros
def test_a_node_that_fails_for_another_reason_is_not_reported_as_refusing_its_parameters(ros_env):
    code = (
        "import sys; from pi2_msgs_py.ros_io import run_node\n"
        "def make(_command_line):\n    raise RuntimeError('no robot here')\n"
        "sys.exit(run_node(make, ['x']))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=ros_env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 1
    assert p.stderr.strip() == "error: could not create the node: RuntimeError: no robot here"


@pytest.mark.ros
def test_an_integer_literal_is_taken_for_a_double_by_the_node_itself(ros_env, tmp_path):
    """The learner accepts -p lambda_init:=5 (an INTEGER to rclpy) and runs with λ_init = 5.0."""
    res = tmp_path / "r.json"
    p = run_launcher(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            "2",
            "--no-record",
            "--result",
            str(res),
            "-p",
            "lambda_init:=5",
            "--executor-param",
            "latency:=0",
        ],
        ros_env,
        timeout=90,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    import json

    assert json.loads(res.read_text())["runs"][0]["lambda_init"] == 5.0


@pytest.mark.ros
def test_every_node_declares_what_its_table_says(tmp_path):
    """The six nodes' declared parameters (names, defaults, ranges, choices) are their tables'."""
    import rclpy
    from rcl_interfaces.msg import ParameterType

    from dmp_executor.executor_node import ExecutorNode
    from dmp_executor.executor_params import ROBOT_EXECUTOR_PARAMS
    from dmp_executor.robot_executor_node import RobotExecutorNode
    from pi2_learner.coordinator_node import CoordinatorNode
    from pi2_learner.learner_node import LearnerNode
    from pi2_recording.recorder_node import RecorderNode
    from sim_robot.sim_arm_node import SimArmNode
    from sim_robot.sim_params import SIM_ARM_PARAMS

    cases = [
        (LearnerNode, LEARNER_PARAMS),
        (ExecutorNode, EXECUTOR_PARAMS),
        (CoordinatorNode, COORDINATOR_PARAMS),
        (RecorderNode, RECORDER_PARAMS),
        (RobotExecutorNode, ROBOT_EXECUTOR_PARAMS),
        (SimArmNode, SIM_ARM_PARAMS),
    ]
    argv = ["x", "--ros-args", "-p", f"path:={tmp_path / 'r.mcap'}"]
    rclpy.init(args=argv)
    try:
        for cls, table in cases:
            node = cls(CommandLine.parse(argv if cls is RecorderNode else ["x"]))  # path: the recorder's only
            try:
                names = {n for n in node._parameters if not n.startswith("task.")}
                names -= {"use_sim_time", "start_type_description_service"}  # rclpy's own
                assert names == set(table), cls.__name__
                for name, spec in table.items():
                    d = node.describe_parameter(name)
                    if spec.default is not None and name != "path":
                        assert node.get_parameter(name).value == spec.default, (cls.__name__, name)
                    if spec.choices:
                        assert ", ".join(spec.choices) in d.additional_constraints, (cls.__name__, name)
                    if spec.type == "integer" and spec.low is not None:
                        assert d.integer_range[0].from_value == spec.low, (cls.__name__, name)
                        assert d.type in (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_NOT_SET)
                    if spec.type == "double" and spec.low is not None:
                        r = d.floating_point_range[0]
                        # ROS ranges are closed: an open end is declared as the nearest double inside;
                        # no upper end (a number >= low) as the largest one ROS takes
                        high = spec.high if spec.high is not None else 1e308
                        if spec.high is not None and spec.high_open:
                            high = math.nextafter(spec.high, -math.inf)
                        assert r.from_value == pytest.approx(spec.low, abs=1e-9) and r.to_value == high, (
                            cls.__name__,
                            name,
                        )
            finally:
                if hasattr(node, "on_shutdown"):
                    node.on_shutdown()
                node.destroy_node()
    finally:
        rclpy.try_shutdown()


@pytest.mark.parametrize("x", [1e4, 2.5e-3, 1e10, 123456.789, 0.1, -3e7, 7.0])
def test_yaml_number_is_read_back_by_yaml_as_that_float(x):
    import yaml

    from pi2_msgs_py.params import yaml_number

    assert yaml.safe_load(yaml_number(x)) == x and isinstance(yaml.safe_load(yaml_number(x)), float)
    assert yaml_number(1e4) == "1.0e+4"
