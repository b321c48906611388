"""The check of every node's parameters before any process of a run starts (no rclpy), for
:meth:`pi2_bringup.plan.RunPlan.check`.

Each node's ``--ros-args`` (``--params-file`` files and ``-p NAME:=VALUE``) are read as ROS 2 would
give them to that node and checked against the node's table, the one its declarations use
(:data:`NODE_STRUCTS`: :mod:`pi2_learner.node_params`, :mod:`dmp_executor.executor_params` …), so the messages are the
nodes' own.  The ``task.*`` parameters are checked by building the task (``Task.from_params``), the
learner's options by building the learner.  A ``-p`` name the node does not know is refused with
the nearest known one; a params-file name that no node knows likewise (a params file is shared by
all nodes, so a name of another node is fine).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from dmp_executor.executor_params import ExecutorParams, RobotExecutorParams
from dmp_executor.task import Task, TaskError, robot_model_base
from pi2_learner.learning_run import goal_learner_for_task, learner_for_task
from pi2_learner.node_params import CoordinatorParams, LearnerParams, learner_options
from pi2_msgs_py.param_struct import ParamStruct
from pi2_msgs_py.params import CommandLine, ParamError, ParamSpec, unknown_message
from pi2_recording.recorder_params import RecorderParams
from sim_robot.sim_params import SimArmParams, simulator_options
from sim_robot.simulator import ArmSimulator, SimulatorError

__all__ = ["NODE_STRUCTS", "NODE_TABLES", "TASK_NODES", "check_node_args", "check_nodes"]

#: every node's parameters, by (package, executable): its struct, and the struct's table
NODE_STRUCTS: dict[tuple[str, str], type[ParamStruct]] = {
    ("pi2_learner", "learner"): LearnerParams,
    ("pi2_learner", "coordinator"): CoordinatorParams,
    ("pi2_recording", "recorder"): RecorderParams,
    ("dmp_executor", "executor"): ExecutorParams,
    ("dmp_executor", "robot_executor"): RobotExecutorParams,
    ("sim_robot", "sim_arm"): SimArmParams,
}
NODE_TABLES: dict[tuple[str, str], Mapping[str, ParamSpec]] = {k: s.SPECS for k, s in NODE_STRUCTS.items()}
TASK_NODES = {
    ("pi2_learner", "learner"),
    ("pi2_learner", "coordinator"),
    ("dmp_executor", "executor"),
    ("dmp_executor", "robot_executor"),
}
_ALL_NAMES = {name for table in NODE_TABLES.values() for name in table}


def check_node_args(
    package: str, executable: str, node: str, ros_args: Sequence[str], *, user_params: Iterable[str] = ()
) -> ParamStruct | None:
    """Check the parameters node ``node`` (an ``executable`` of ``package``) will get from
    ``ros_args``; ParamError with the node's message.  ``user_params`` are the names given with ``-p``
    (a learner option the variant does not take is refused among them).  Returns the node's struct
    (None for a node of no known table)."""
    struct = NODE_STRUCTS.get((package, executable))
    if struct is None:
        return None
    table = struct.SPECS
    command_line = CommandLine.parse(ros_args, ros_args_only=True)
    files = command_line.params_files
    given = command_line.given(node)
    values: dict[str, Any] = {}
    task: dict[str, Any] = {}
    where = f"{node} ({package}/{executable})"
    takes_task = (package, executable) in TASK_NODES
    known = list(table) + (["task.<field>"] if takes_task else [])
    for name in given.values:
        if name.startswith("task.") and (takes_task or name not in given.assigned):
            task[name] = given.values[name]
        elif name in table:
            values[name] = given.values[name]
        elif name in given.assigned:
            raise ParamError(unknown_message(name, where, known))
        elif name in given.specific:  # a section of this node's own: its names must be the node's
            raise ParamError(f"params file {given.specific[name]}: {unknown_message(name, where, known)}")
        elif name not in _ALL_NAMES:
            raise ParamError(f"params file {', '.join(files)}: {unknown_message(name, 'nodes', _ALL_NAMES)}")
    if not takes_task:
        task = {}
    params = struct.from_given(values)
    built = None
    if (package, executable) in TASK_NODES and task:
        try:
            built = Task.from_params(task, base_dir=robot_model_base(files, task.get("task.robot_model")))
        except TaskError as exc:
            raise ParamError(str(exc)) from None
    if (package, executable) == ("pi2_learner", "learner"):
        _check_learner(params, built, set(user_params))
    if (package, executable) == ("sim_robot", "sim_arm"):
        _check_sim_arm(params, where)
    return params


def _check_sim_arm(params: SimArmParams, where: str) -> None:
    """The simulator as the node would build it: the model loads, its joints and actuators suit the controller."""
    try:
        ArmSimulator(**simulator_options(params))
    except SimulatorError as exc:
        raise ParamError(
            f"{where}: parameter 'model'/'joints'/'command_interface'/'initial_positions': {exc}"
        ) from None


def _check_learner(params: LearnerParams, task: Task | None, user_params: set[str]) -> None:
    """The learner as the node would build it: the variant's options, θ_init's size, K for cma-es."""
    try:
        options = learner_options(params, user_params)
    except ValueError as exc:
        raise ParamError(str(exc)) from None
    if task is None:  # the node's default task: nothing more to check here
        return
    try:
        goal_learner_for_task(task, learner_for_task(task, params.variant, **options), None)
    except ValueError as exc:
        raise ParamError(str(exc)) from None


def check_nodes(specs: Sequence[Any], user_params: Mapping[str, Iterable[str]] | None = None) -> None:
    """Check every :class:`~pi2_bringup.launcher.NodeSpec` (``user_params``: node name → the names the
    user gave it with ``-p``); ParamError naming the node's parameter, the value and what is allowed."""
    for spec in specs:
        check_node_args(
            spec.package, spec.executable, spec.name, spec.ros_args, user_params=(user_params or {}).get(spec.name, ())
        )
