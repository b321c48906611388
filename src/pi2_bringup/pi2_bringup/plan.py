"""One run's plan (no rclpy): a :class:`~pi2_bringup.graph.RunConfig` in, the nodes of the run out,
each with its parameters as its struct (:mod:`pi2_msgs_py.param_struct`), checked once before any
process starts (:meth:`RunPlan.check`), then started by :class:`pi2_bringup.launcher.Launcher`
(:meth:`RunPlan.node_specs`).

The nodes, in start order: a recorder (unless ``record`` is None), the coordinator, ``executors``
kinematic executors, per robot i (``robot`` = sim or external) a simulated arm in namespace
``arm<i>`` (sim only) and a robot executor that drives it, and last the learner.  Every node that
knows the task gets the task file, the run id and the task's solved joints; ``params_files`` go to
every node; the user's ``NAME:=VALUE`` options (``I:NAME:=VALUE``: node I only) come last.

The subscriber counts are derived from the nodes planned: the learner starts once
``expected_subscribers`` nodes subscribe to rollouts (every executor of the plan, the remote ones,
the coordinator, and the watchers: the recorder and ``extra_subscribers``); each executor waits for
the coordinator, the extra subscribers and a recorder that records intermediate topics on
rollout_costs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from dmp_executor.executor_params import ExecutorParams, RobotExecutorParams
from pi2_learner.node_params import CoordinatorParams, LearnerParams
from pi2_learner.options import resolve_options
from pi2_learner.variants import LEARNER_OPTIONS
from pi2_msgs_py import topics as t
from pi2_msgs_py.param_struct import ParamStruct
from pi2_msgs_py.params import ParamError, parse_assignment
from pi2_recording.recorder_params import RecorderParams
from sim_robot.sim_params import SimArmParams

from .graph import RunConfig, per_node
from .launcher import NodeSpec
from .preflight import check_node_args

__all__ = ["PlannedNode", "RunPlan", "plan_run"]


@dataclass(frozen=True)
class PlannedNode:
    """One node of a run: what it is, its parameters as its struct (the values the plan sets), the
    params files and ``task.*`` values it gets, and the user's own ``NAME:=VALUE`` for it."""

    name: str
    package: str
    executable: str
    params: ParamStruct
    files: tuple[str, ...] = ()  # --params-file, in order (the task file first)
    task_args: tuple[str, ...] = ()  # task.NAME:=VALUE the plan sets (the model, the solved joints)
    user_args: tuple[str, ...] = ()  # the user's NAME:=VALUE, after the plan's (later wins, as in ROS)
    essential: bool = True
    stop_last: bool = False
    sub_namespace: str = ""
    executor: bool = False

    def value(self, name: str):
        """Parameter ``name`` as the node gets it from the plan and the user's NAME:=VALUE (not its params files)."""
        given = [v for n, v in map(parse_assignment, self.user_args) if n == name]
        return given[-1] if given else getattr(self.params, name)

    def ros_args(self) -> list[str]:
        args: list[str] = []
        for path in self.files:
            args += ["--params-file", path]
        args += self.params.to_ros_args()
        for assignment in (*self.task_args, *self.user_args):
            args += ["-p", assignment]
        return args

    def spec(self) -> NodeSpec:
        """The node's process, as the launcher starts it."""
        return NodeSpec(
            self.name,
            self.package,
            self.executable,
            self.ros_args(),
            essential=self.essential,
            stop_last=self.stop_last,
            sub_namespace=self.sub_namespace,
            executor=self.executor,
        )


@dataclass(frozen=True)
class RunPlan:
    """The nodes of one run, in start order, and what the launcher needs beside them."""

    nodes: tuple[PlannedNode, ...]
    remote_executors: int = 0

    def node(self, name: str) -> PlannedNode:
        return next(n for n in self.nodes if n.name == name)

    def of(self, executable: str) -> tuple[PlannedNode, ...]:
        """The nodes of one kind ('executor', 'robot_executor', …), in start order."""
        return tuple(n for n in self.nodes if n.executable == executable)

    def check(self) -> RunPlan:
        """Every node's parameters checked as the node will get them (ParamError naming the parameter, the
        value and what is allowed; a learner option the variant does not take is refused); the plan."""
        for n in self.nodes:
            user = [parse_assignment(a)[0] for a in n.user_args]
            check_node_args(n.package, n.executable, n.name, n.ros_args(), user_params=[*n.params.given_names, *user])
        for arm, robot in zip(self.of("sim_arm"), self.of("robot_executor")):
            noisy = arm.value("joint_state_noise_velocity")
            if noisy and robot.value("reset_service_rest") == "exact":
                raise ParamError(
                    f"{arm.name}'s joint_state_noise_velocity is {noisy:g}: no joint state it publishes is at rest "
                    f"exactly, so {robot.name}'s reset_service_rest must be tolerance (--robot-param "
                    "reset_service_rest:=tolerance); got exact"
                )
        return self

    def node_specs(self) -> list[NodeSpec]:
        return [n.spec() for n in self.nodes]


def plan_run(config: RunConfig) -> RunPlan:
    """The plan of the run ``config`` describes (see the module docstring); ParamError for a value the
    plan sets that its node refuses, ValueError for a preset or option the variant does not take."""
    files = (str(config.task_file), *map(str, config.params_files))
    task_args = (f"task.robot_model:={config.robot_model}",) if config.robot_model else ()
    task_args += tuple(config.solved_joints)  # the pose's joints as solved here: no node solves them again
    task_node = {"files": files, "task_args": task_args}
    nodes: list[PlannedNode] = []
    if config.record:
        recorder = RecorderParams.from_given(
            {
                "path": str(config.record),
                "run_id": config.run_id,
                "record_trajectories": config.record_trajectories,
                "record_intermediate": config.record_intermediate,
                "wait_for_executed": config.robot_count > 0,
                "overwrite": config.overwrite,
                "stop_when_done": False,  # the launcher stops it last, after every node's last message
            }
        )
        nodes.append(PlannedNode("recorder", "pi2_recording", "recorder", recorder, stop_last=True))
    coordinator = CoordinatorParams.from_given({"run_id": config.run_id})
    nodes.append(
        PlannedNode(
            "coordinator", "pi2_learner", "coordinator", coordinator, **task_node, user_args=config.coordinator_params
        )
    )
    executor = {"run_id": config.run_id, "publish_trajectories": config.publish_trajectories}
    for i in range(config.executors):
        name = "executor" if config.executors == 1 else f"executor_{i}"
        # not essential: the coordinator hands a dead executor's rollouts to another (retry_timeout)
        nodes.append(
            PlannedNode(
                name,
                "dmp_executor",
                "executor",
                ExecutorParams.from_given(executor),
                **task_node,
                user_args=tuple(per_node(i, config.executor_params)),
                essential=False,
                executor=True,
            )
        )
    nodes += _robot_nodes(config, executor, task_node)
    nodes = _with_subscriber_counts(nodes, config)
    nodes.append(
        PlannedNode(
            "learner",
            "pi2_learner",
            "learner",
            _learner_params(config, nodes),
            **task_node,
            user_args=_user_args(config),
        )
    )
    return RunPlan(tuple(nodes), config.remote_executors)


def _with_subscriber_counts(nodes: list[PlannedNode], config: RunConfig) -> list[PlannedNode]:
    """Each executor's rollout_costs subscribers: the coordinator, the extra subscribers, and a recorder
    that records rollout_costs (record_intermediate)."""
    on_costs = sum(n.executable == "coordinator" for n in nodes) + config.extra_subscribers
    on_costs += sum(n.params.record_intermediate for n in nodes if isinstance(n.params, RecorderParams))
    return [replace(n, params=n.params.with_values(expected_subscribers=on_costs)) if n.executor else n for n in nodes]


def _watchers(nodes: Sequence[PlannedNode], config: RunConfig) -> int:
    """Nodes that must see every message: the recorder and the extra subscribers."""
    return sum(isinstance(n.params, RecorderParams) for n in nodes) + config.extra_subscribers


def _user_args(config: RunConfig) -> tuple[str, ...]:
    """The user's ``-p`` for the learner that are not learner options (those are resolved with the
    preset's, :func:`_learner_params`)."""
    return tuple(p for p in config.learner_params if parse_assignment(p)[0] not in LEARNER_OPTIONS)


def _learner_params(config: RunConfig, nodes: Sequence[PlannedNode]) -> LearnerParams:
    """The learner's: the run's, the subscriber counts of ``nodes`` (and the remote executors), and the
    options of the preset and the command line (:func:`pi2_learner.options.resolve_options`; the task
    file's are the node's own, from its params files)."""
    watchers = _watchers(nodes, config)
    values = {
        "variant": config.variant,
        **config.learner,
        "run_id": config.run_id,
        "expected_subscribers": sum(n.executor for n in nodes)
        + config.remote_executors
        + sum(n.executable == "coordinator" for n in nodes)
        + watchers,
        "watchers": watchers,
        "result_file": str(config.result_file),
        "overwrite": config.overwrite,
    }
    if config.checkpoint:
        values.update(checkpoint=str(config.checkpoint), resume=config.resume)
    given = dict(parse_assignment(p) for p in config.learner_params)
    try:
        options = resolve_options(
            config.variant,
            preset=config.preset,
            command_line={k: v for k, v in given.items() if k in LEARNER_OPTIONS},
        )
    except ValueError as exc:
        if str(exc).startswith("--preset"):
            raise ParamError(str(exc)) from None
        raise ParamError(str(exc).replace("option ", "parameter ", 1)) from None
    return LearnerParams.from_given({**values, **options})


def _robot_nodes(config: RunConfig, executor: dict, task_node: dict) -> list[PlannedNode]:
    """robot "sim": per robot i a sim_arm in namespace arm<i> and a robot executor that drives it;
    "external": the robot executors only, for robots already running ({i} in the names)."""
    nodes = []
    for i in range(config.robot_count):
        name = "robot_executor" if config.robots == 1 else f"robot_executor_{i}"
        if config.robot == "sim":
            ns = f"arm{i}"
            arm = {
                "model": config.sim_model,
                "real_time_factor": float(config.real_time_factor),
                "meshes": config.sim_meshes,
            }
            if config.initial_positions:
                arm["initial_positions"] = list(config.initial_positions)
            if config.sim_joints:
                arm["joints"] = list(config.sim_joints)
            arm_name = "sim_arm" if config.robots == 1 else f"sim_arm_{i}"
            nodes.append(
                PlannedNode(
                    arm_name,
                    "sim_robot",
                    "sim_arm",
                    SimArmParams.from_given(arm, convert=True),
                    user_args=tuple(per_node(i, config.sim_params)),
                    essential=False,
                    sub_namespace=ns,
                )
            )
            topics = {  # the arm's, in its namespace
                "controller": f"{ns}/{t.DEFAULT_CONTROLLER}",
                "joint_states_topic": t.JOINT_STATES.under(ns),
                "reset_service": f"{ns}/{t.RESET_SIMULATION}",
            }
        else:
            topics = dict(config.robot_executor)
        robot = {**executor, "executor_id": name}
        if config.robot == "sim" and config.real_time_factor > 0:  # the arm's clock runs on: start a little
            robot["start_delay"] = 0.1  # ahead so that the trajectory arrives before its stamp
        robot.update({k: v.replace("{i}", str(i)) if isinstance(v, str) else v for k, v in topics.items() if v != ""})
        # not essential: the coordinator hands a dead robot's rollouts to another (retry_timeout)
        nodes.append(
            PlannedNode(
                name,
                "dmp_executor",
                "robot_executor",
                RobotExecutorParams.from_given(robot),
                **task_node,
                user_args=tuple(per_node(i, config.robot_params)),
                essential=False,
                executor=True,
            )
        )
    return nodes
