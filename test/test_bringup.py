"""The node graph of a run (pi2_bringup.graph): which nodes, their parameters, the subscriber counts, the arm."""

from pathlib import Path

import pytest

from dmp_executor.task import load_task
from pi2_bringup.graph import RunConfig, per_node, sim_arm_for
from pi2_bringup.plan import plan_run
from pi2_msgs_py.params import ParamError, parse_assignment

ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / "config" / "discrete_2d.yaml"


def params(spec) -> dict:
    """The ``-p`` values of a node (the last one of a name wins, as in ROS)."""
    args, out = list(spec.ros_args), {}
    for flag, value in zip(args, args[1:]):
        if flag == "-p":
            name, parsed = parse_assignment(value)
            out[name] = parsed
    return out


def build_nodes(config):
    return plan_run(config).node_specs()


def check(config):
    return plan_run(config).check()


def by_name(nodes) -> dict:
    return {n.name: n for n in nodes}


def test_default_graph_is_coordinator_executor_learner_in_start_order():
    nodes = build_nodes(RunConfig(task_file=TASK, run_id="r1"))
    assert [(n.name, n.package, n.executable) for n in nodes] == [
        ("coordinator", "pi2_learner", "coordinator"),
        ("executor", "dmp_executor", "executor"),
        ("learner", "pi2_learner", "learner"),
    ]
    for n in nodes:  # every node knows the task and the run
        assert n.ros_args[:2] == ["--params-file", str(TASK)] and params(n)["run_id"] == "r1"
    learner = params(nodes[-1])
    assert learner["expected_subscribers"] == 2 and learner["watchers"] == 0  # the executor + the coordinator
    assert params(nodes[1])["expected_subscribers"] == 1  # the coordinator on rollout_costs
    assert "lambda_init" not in learner  # the task file's


@pytest.mark.parametrize("intermediate", [False, True])
@pytest.mark.parametrize("extra", [0, 2])
def test_subscriber_arithmetic(tmp_path, intermediate, extra):
    config = RunConfig(
        task_file=TASK,
        run_id="r1",
        executors=3,
        remote_executors=2,
        record=tmp_path / "run.mcap",
        record_intermediate=intermediate,
        extra_subscribers=extra,
    )
    nodes = by_name(build_nodes(config))
    assert nodes["recorder"].stop_last and list(nodes)[0] == "recorder"
    assert params(nodes["recorder"])["record_intermediate"] is intermediate
    assert params(nodes["recorder"])["wait_for_executed"] is False
    learner = params(nodes["learner"])
    # rollouts: 3 + 2 executors, the coordinator, the recorder and the extra subscribers
    assert learner["expected_subscribers"] == 3 + 2 + 1 + 1 + extra
    assert learner["watchers"] == 1 + extra
    for i in range(3):  # rollout_costs: the coordinator, the extra subscribers, the recorder if intermediate
        assert params(nodes[f"executor_{i}"])["expected_subscribers"] == 1 + extra + int(intermediate)
        assert not nodes[f"executor_{i}"].essential


def test_per_node_options_reach_only_their_node():
    assert per_node(1, ["latency:=0.1", "1:seed:=3", "0:seed:=4"]) == ["latency:=0.1", "seed:=3"]
    nodes = by_name(
        build_nodes(RunConfig(task_file=TASK, run_id="r1", executors=2, executor_params=["0:latency:=0.01"]))
    )
    assert params(nodes["executor_0"])["latency"] == 0.01 and "latency" not in params(nodes["executor_1"])


def test_sim_robots_get_an_arm_each_in_its_namespace():
    task = load_task(TASK)
    model, start = sim_arm_for(task)
    assert model == "arm_2dof"  # by the task's number of joints
    assert list(start) == [float(x) for x in task.dmp.start]
    config = RunConfig(
        task_file=TASK,
        run_id="r1",
        executors=0,
        robot="sim",
        robots=2,
        sim_model=model,
        initial_positions=start,
        real_time_factor=1.0,
        sim_params=["1:latency:=0.2"],
    )
    nodes = by_name(build_nodes(config))
    assert set(nodes) == {"coordinator", "sim_arm_0", "robot_executor_0", "sim_arm_1", "robot_executor_1", "learner"}
    for i in range(2):
        arm, ex = nodes[f"sim_arm_{i}"], params(nodes[f"robot_executor_{i}"])
        assert arm.sub_namespace == f"arm{i}" and params(arm)["model"] == "arm_2dof"
        assert ex["controller"] == f"arm{i}/joint_trajectory_controller"
        assert ex["joint_states_topic"] == f"arm{i}/joint_states" and ex["executor_id"] == f"robot_executor_{i}"
        assert ex["start_delay"] == 0.1  # the arm's clock runs on
    assert "latency" in params(nodes["sim_arm_1"]) and "latency" not in params(nodes["sim_arm_0"])
    assert params(nodes["learner"])["expected_subscribers"] == 2 + 1


def test_external_robots_take_the_index_into_their_topic_names():
    config = RunConfig(
        task_file=TASK,
        run_id="r1",
        executors=0,
        robot="external",
        robots=2,
        robot_executor={"controller": "arm{i}/jtc"},
    )
    nodes = by_name(build_nodes(config))
    assert "sim_arm_0" not in nodes
    assert params(nodes["robot_executor_1"])["controller"] == "arm1/jtc"


def test_sim_arm_without_the_tasks_joints_is_refused():
    task = load_task(ROOT / "config" / "discrete_3d.yaml")
    with pytest.raises(ValueError, match="has no joint"):
        sim_arm_for(task, "arm_2dof")


def test_check_refuses_a_learner_option_the_variant_does_not_take():
    check(RunConfig(task_file=TASK, run_id="r1", variant="pi2", learner_params=["h:=5.0"]))
    with pytest.raises(ParamError, match="decay"):
        check(RunConfig(task_file=TASK, run_id="r1", variant="pi2", learner_params=["decay:=0.5"]))
    with pytest.raises(ParamError, match="lambda_init"):
        check(RunConfig(task_file=TASK, run_id="r1", learner_params=["lamda_init:=10.0"]))


def test_the_robot_executor_and_its_arm_meet_on_the_contracts_topic_names():
    """The robot executor's topics (its parameters, from the graph) resolved at the run's root are the
    arm's own (relative names in its namespace arm<i>), all from pi2_msgs_py.topics."""
    from pi2_msgs_py import topics as t

    assert t.CONTROLLER_TRAJECTORY.under("arm0/jtc/") == "arm0/jtc/joint_trajectory"
    assert t.CONTROLLER_TRAJECTORY.under("") == "joint_trajectory"
    config = RunConfig(task_file=TASK, run_id="r1", executors=0, robot="sim", robots=2, sim_model="arm_2dof")
    nodes = by_name(build_nodes(config))
    for i in range(2):
        ex, ns = params(nodes[f"robot_executor_{i}"]), nodes[f"sim_arm_{i}"].sub_namespace
        arm_controller = params(nodes[f"sim_arm_{i}"]).get("controller", t.DEFAULT_CONTROLLER)
        arm_topic = f"{ns}/{t.CONTROLLER_TRAJECTORY.under(arm_controller)}"
        assert t.CONTROLLER_TRAJECTORY.under(ex["controller"]) == arm_topic
        assert ex["joint_states_topic"] == f"{ns}/{t.JOINT_STATES.name}"
        assert ex["reset_service"] == f"{ns}/{t.RESET_SIMULATION}"
