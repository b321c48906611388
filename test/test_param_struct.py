"""A node's parameters as one typed value (pi2_msgs_py.param_struct), the one resolution of learner
options (pi2_learner.options) and the run's plan built of them (pi2_bringup.plan)."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dmp_executor.executor_params import RobotExecutorParams, robot_settings
from dmp_executor.robot_execution import RobotSettings
from pi2_bringup.graph import RunConfig
from pi2_bringup.plan import plan_run
from pi2_bringup.preflight import NODE_STRUCTS
from pi2_learner.node_params import LearnerParams
from pi2_learner.options import resolve_options
from pi2_msgs_py.param_struct import ros_value_text
from pi2_msgs_py.params import CommandLine, ParamError, parse_value

ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / "config" / "discrete_2d.yaml"


def test_every_field_carries_its_spec_and_the_table_is_the_structs():
    for struct in NODE_STRUCTS.values():
        fields = dataclasses.fields(struct)
        assert [f.name for f in fields] == list(struct.SPECS)
        assert all(f.metadata["spec"] is struct.SPECS[f.name] for f in fields)
        assert struct.defaults().as_dict() == {n: s.default for n, s in struct.SPECS.items()}


@pytest.mark.parametrize(
    "value", [1e-5, 0.1, 1e16, 100.0, 3, True, False, "", "123", "a,b", "null", "arm0/jtc", [0.1, 2.5e-7], ["a", "b"]]
)
def test_a_value_written_for_the_command_line_reads_back_the_same(value):
    assert parse_value(ros_value_text(value)) == value


def test_to_ros_args_passes_what_is_set_and_the_node_reads_it_back():
    params = LearnerParams.from_given({"lambda_init": 1e-5, "theta_init": [0.5, -1e20], "run_id": "r1", "updates": 7})
    args = params.to_ros_args()
    assert args == [
        "-p",
        "updates:=7",
        "-p",
        "lambda_init:=1.0e-5",
        "-p",
        "theta_init:=[0.5, -1.0e+20]",
        "-p",
        "run_id:=r1",
    ]
    given = CommandLine.parse(args, ros_args_only=True).given("learner")
    assert LearnerParams.from_given(given.values) == params
    assert params.h == LearnerParams.SPECS["h"].default and params.given_names == {
        "lambda_init",
        "theta_init",
        "run_id",
        "updates",
    }


def test_from_given_refuses_as_the_node_does():
    with pytest.raises(ParamError, match=r"parameter 'n_rollouts' must be an integer in \[2, 1000000\]; got 1"):
        LearnerParams.from_given({"n_rollouts": 1})
    with pytest.raises(ParamError, match="unknown parameter 'lamda_init' of the learner.*did you mean 'lambda_init'"):
        LearnerParams.from_given({"lamda_init": 3.0})


def test_the_robot_sessions_settings_are_built_from_the_struct():
    params = RobotExecutorParams.from_given({"goal_time_tolerance": 3.5, "max_attempts": 4, "settle_time": 0.5})
    settings = robot_settings(params, joint_states_topic="/x/joint_states", exact_reset=False)
    assert settings == dataclasses.replace(
        RobotSettings(),
        joint_states_topic="/x/joint_states",
        exact_reset=False,
        goal_time=3.5,
        max_attempts=4,
        settle_time=0.5,
    )
    assert robot_settings(RobotExecutorParams.defaults(), joint_states_topic="joint_states") == RobotSettings()


def test_learner_options_resolve_task_file_then_preset_then_command_line(tmp_path):
    task = tmp_path / "k20.yaml"
    doc = yaml.safe_load(TASK.read_text())
    doc["/**"]["ros__parameters"].update(n_rollouts=20, eigenvalue_floor=0.5)
    task.write_text(yaml.safe_dump(doc))
    assert resolve_options("pibb", task_file=TASK) == {"lambda_init": 100.0}
    assert resolve_options("pibb", task_file=task) == {"lambda_init": 100.0, "n_rollouts": 20}  # no floor for pibb
    opts = resolve_options("pibb-cma", task_file=task, preset="robot", command_line={"h": 5.0})
    assert opts == {
        "lambda_init": 100.0,
        "n_rollouts": 20,
        "eigenvalue_floor": 0.5,
        "covariance_learning_rate": 0.3,
        "h": 5.0,
        "trajectory_model": True,
    }
    assert resolve_options("pibb-cma", task_file=task, command_line={"n_rollouts": 30})["n_rollouts"] == 30
    with pytest.raises(ValueError, match="option 'decay' is an option of pibb only"):
        resolve_options("pi2", task_file=task, command_line={"decay": 0.5})
    with pytest.raises(ValueError, match="--preset robot: option 'covariance_learning_rate'"):
        resolve_options("cma-es", preset="robot")


def test_run_experiment_honours_a_task_files_k(tmp_path):
    task = tmp_path / "k10.yaml"
    doc = yaml.safe_load(TASK.read_text())
    doc["/**"]["ros__parameters"]["n_rollouts"] = 10
    task.write_text(yaml.safe_dump(doc))
    out = tmp_path / "r.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "run_experiment.py"), "--task", str(task), "--updates", "2"]
    p = subprocess.run([*cmd, "--quiet", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(out.read_text())["runs"][0]["n_rollouts"] == 10


def test_the_plan_derives_the_subscriber_counts_and_is_checked_once(tmp_path):
    config = RunConfig(
        task_file=TASK,
        run_id="r1",
        executors=2,
        remote_executors=1,
        record=tmp_path / "run.mcap",
        record_intermediate=True,
        extra_subscribers=1,
        preset="robot",
        learner={"updates": 3, "lambda_init": 10.0},
        learner_params=("h:=5.0", "progress_seconds:=2.0"),
    )
    plan = plan_run(config).check()
    learner = plan.node("learner").params
    assert learner.expected_subscribers == 2 + 1 + 1 + 2 and learner.watchers == 2  # + coordinator + recorder, extra
    assert learner.n_rollouts == 20 and learner.h == 5.0 and learner.lambda_init == 10.0  # preset < command line
    assert [n.params.expected_subscribers for n in plan.of("executor")] == [3, 3]  # coordinator, extra, recorder
    assert "progress_seconds:=2.0" in plan.node("learner").ros_args()  # not an option: passed as given
    with pytest.raises(ParamError, match="parameter 'decay' is an option of pibb only, not of variant 'pibb-cma'"):
        plan_run(dataclasses.replace(config, learner_params=("decay:=0.5",)))
