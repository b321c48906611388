"""The node graph of one learning run (no rclpy): a :class:`RunConfig` in, the :class:`NodeSpec` list out.

The nodes of a run, in start order: a recorder (unless ``record`` is None), the coordinator,
``executors`` kinematic executors, per robot i (``robot`` = sim or external) a simulated arm in
namespace ``arm<i>`` (sim only) and a robot executor that drives it, and last the learner.  Every
node that knows the task gets the task file and the run id; ``params_files`` go to every node.

The subscriber arithmetic: the learner starts once ``expected_subscribers`` nodes subscribe to
rollouts (every executor, local, robot or remote, the coordinator, and the watchers: the recorder
and ``extra_subscribers``); each executor waits for ``1 + on_costs`` subscribers of rollout_costs
(the coordinator, the extra subscribers, and the recorder with ``record_intermediate``).

``NAME:=VALUE`` options go to every node of their kind, ``I:NAME:=VALUE`` to node I (0-based) only.
The launcher (:mod:`pi2_learner.launcher`) starts the list; :func:`check` refuses a bad parameter of
any node before anything starts (:mod:`pi2_learner.preflight`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from dmp_executor.pose_goals import joint_values_text
from dmp_executor.task import Task
from pi2_learner.launcher import NodeSpec
from pi2_learner.preflight import check_nodes
from pi2_learner.variants import DEFAULT_VARIANT
from pi2_msgs_py import topics as t
from pi2_msgs_py.params import parse_assignment
from sim_robot.simulator import ArmSimulator, SimulatorError

__all__ = [
    "RunConfig",
    "ROBOT_KINDS",
    "SIM_ARMS",
    "build_nodes",
    "robot_nodes",
    "sim_arm_for",
    "task_robot",
    "solved_joints",
    "check",
    "per_node",
]

ROBOT_KINDS = ("none", "sim", "external")
SIM_ARMS = {2: "arm_2dof", 3: "arm_3dof"}  # the simulated arm for a task of this many joints


@dataclass
class RunConfig:
    """What a run is made of (the launcher's options, typed); the defaults are run_pipeline.py's."""

    task_file: Path
    run_id: str
    result_file: Path = Path("result.json")
    variant: str = DEFAULT_VARIANT
    updates: int = 1000
    seed: int = 1
    lambda_init: float | None = None  # None: the task file's
    executors: int = 1  # kinematic executors started here
    remote_executors: int = 0  # executors started elsewhere that the learner waits for
    robot: str = "none"  # one of ROBOT_KINDS
    robots: int = 0  # robots (each with a robot executor) with robot != "none"
    publish_trajectories: str = "all"
    params_files: Sequence[Path] = ()  # more params files for every node
    learner_params: Sequence[str] = ()  # NAME:=VALUE for the learner
    extra_subscribers: int = 0  # nodes of the user's own that must see every message
    record: Path | None = None  # the recorder's MCAP file (None: no recorder)
    record_trajectories: bool = False
    record_intermediate: bool = False
    executor_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    coordinator_params: Sequence[str] = ()
    sim_model: str = ""  # robot == "sim": the arm's model (sim_arm_for)
    initial_positions: str = ""  # robot == "sim": the arm's start, a "[q0, q1, ...]" list (sim_arm_for)
    sim_joints: str = ""  # robot == "sim": the joints its controller drives (the task's), a "[a, b]" list
    sim_meshes: str = "error"  # robot == "sim": a missing URDF collision mesh (the task's robot_meshes)
    robot_model: str = ""  # the task's robot model, absolute, for the task nodes (wherever they start)
    solved_joints: Sequence[str] = ()  # task.start/goal:=[...] solved once from the task's pose (task_robot)
    real_time_factor: float = 0.0
    sim_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    robot_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    controller: str = t.DEFAULT_CONTROLLER  # robot == "external" ({i}: the robot's index)
    joint_states_topic: str = t.JOINT_STATES.name
    reset_service: str = ""
    checkpoint: Path | None = None
    resume: bool = False
    progress_every: int = 50
    overwrite: bool = False  # replace the recording, the result and a new checkpoint if they exist

    @property
    def robot_count(self) -> int:
        """The robots actually started or driven (0 with robot "none")."""
        return self.robots if self.robot != "none" else 0

    @property
    def on_rollouts(self) -> int:
        """Watchers that must see every rollout: the extra subscribers and the recorder."""
        return self.extra_subscribers + (1 if self.record else 0)

    @property
    def on_costs(self) -> int:
        """Subscribers of rollout_costs beside the coordinator."""
        return self.extra_subscribers + (int(self.record_intermediate) if self.record else 0)


def sim_arm_for(task: Task, model: str | None = None) -> tuple[str, str]:
    """The simulated arm of ``task``: ``model`` (default: the task's robot_model, else by its number of
    joints, SIM_ARMS) and its initial positions (the task's start for its joints, the model's reference
    pose for the others) as a ``-p`` list.  ValueError when the model lacks a joint of the task or does
    not suit the controller."""
    model = model or task.params.get("robot_model") or SIM_ARMS.get(task.dmp.n_dofs, "")
    try:
        arm = ArmSimulator(model, joints=task.joint_names, meshes=task.params.get("robot_meshes") or "error")
    except SimulatorError as exc:
        raise ValueError(f"--sim-model {model!r} (task {task.name}): {exc}") from None
    start = dict(zip(task.joint_names, task.dmp.start))
    initial = [float(start.get(n, q)) for n, q in zip(arm.joint_names, arm.initial_positions)]
    return model, "[" + ", ".join(map(repr, initial)) + "]"


def task_robot(task: Task) -> dict[str, str]:
    """The RunConfig fields that come from the task's robot: its model file (absolute), the joints the
    simulated arm drives, and what to do with a missing mesh."""
    return {
        "robot_model": task.params.get("robot_model", ""),
        "sim_joints": "[" + ", ".join(task.joint_names) + "]",
        "sim_meshes": task.params.get("robot_meshes") or "error",
        "solved_joints": solved_joints(task),
    }


def solved_joints(task: Task) -> tuple[str, ...]:
    """``task.start:=[...]`` / ``task.goal:=[...]`` for the ends the task gives as a pose: the joints the
    launcher's inverse kinematics found, passed to every task node so that all use the same ones."""
    return tuple(
        f"task.{end}:={joint_values_text(task.params[end])}"
        for end in ("start", "goal")
        if task.params.get(f"{end}_ik_residual") is not None
    )


def per_node(i: int, extras: Sequence[str]) -> list[str]:
    """``-p`` arguments of the NAME:=VALUE (every node) and I:NAME:=VALUE (node I only) options."""
    out = []
    for extra in extras:
        index, sep, rest = extra.partition(":")
        if sep and index.isdigit() and not rest.startswith("="):
            if int(index) == i:
                out += ["-p", rest]
        else:
            out += ["-p", extra]
    return out


def _flag(value: bool) -> str:
    return str(value).lower()


def build_nodes(config: RunConfig) -> list[NodeSpec]:
    """The nodes of the run ``config`` describes, in start order (see the module docstring)."""
    common = ["--params-file", str(config.task_file), "-p", f"run_id:={config.run_id}"]
    for extra in config.params_files:
        common += ["--params-file", str(extra)]
    if config.robot_model:  # resolved against the task file: the same model for nodes started anywhere
        common += ["-p", f"task.robot_model:={config.robot_model}"]
    for joints in config.solved_joints:  # the pose's joints as solved here: no node solves them again
        common += ["-p", joints]
    nodes = []
    if config.record:
        recorder = [
            "-p",
            f"path:={config.record}",
            "-p",
            f"run_id:={config.run_id}",
            "-p",
            f"record_trajectories:={_flag(config.record_trajectories)}",
            "-p",
            f"record_intermediate:={_flag(config.record_intermediate)}",
            "-p",
            f"wait_for_executed:={_flag(config.robot_count > 0)}",
            "-p",
            f"overwrite:={_flag(config.overwrite)}",
            "-p",
            "stop_when_done:=false",  # the launcher stops it last, after every node's last message
        ]
        nodes.append(NodeSpec("recorder", "pi2_recording", "recorder", recorder, stop_last=True))
    coord = list(common)
    for extra in config.coordinator_params:
        coord += ["-p", extra]
    nodes.append(NodeSpec("coordinator", "pi2_learner", "coordinator", coord))
    for i in range(config.executors):
        name = "executor" if config.executors == 1 else f"executor_{i}"
        ex = list(common) + [
            "-p",
            f"publish_trajectories:={config.publish_trajectories}",
            "-p",
            f"expected_subscribers:={1 + config.on_costs}",
        ]
        # not essential: the coordinator hands a dead executor's rollouts to another (retry_timeout)
        nodes.append(
            NodeSpec(
                name,
                "dmp_executor",
                "executor",
                ex + per_node(i, config.executor_params),
                essential=False,
                executor=True,
            )
        )
    nodes += robot_nodes(config, common)
    expected = config.executors + config.robot_count + config.remote_executors + 1 + config.on_rollouts
    learner = list(common) + [
        "-p",
        f"variant:={config.variant}",
        "-p",
        f"updates:={config.updates}",
        "-p",
        f"seed:={config.seed}",
        "-p",
        f"expected_subscribers:={expected}",
        "-p",
        f"watchers:={config.on_rollouts}",
        "-p",
        f"result_file:={config.result_file}",
        "-p",
        f"progress_every:={config.progress_every}",
        "-p",
        f"overwrite:={_flag(config.overwrite)}",
    ]
    if config.lambda_init is not None:
        learner += ["-p", f"lambda_init:={float(config.lambda_init)!r}"]
    if config.checkpoint:
        learner += ["-p", f"checkpoint:={config.checkpoint}", "-p", f"resume:={_flag(config.resume)}"]
    for p in config.learner_params:
        learner += ["-p", p]
    nodes.append(NodeSpec("learner", "pi2_learner", "learner", learner))
    return nodes


def robot_nodes(config: RunConfig, common: Sequence[str]) -> list[NodeSpec]:
    """robot "sim": per robot i a sim_arm in namespace arm<i> and a robot executor that drives it;
    "external": the robot executors only, for robots already running ({i} in the names)."""
    nodes = []
    for i in range(config.robot_count):
        name = "robot_executor" if config.robots == 1 else f"robot_executor_{i}"
        if config.robot == "sim":
            ns = f"arm{i}"
            arm = [
                "-p",
                f"model:={config.sim_model}",
                "-p",
                f"real_time_factor:={float(config.real_time_factor)!r}",
                "-p",
                f"initial_positions:={config.initial_positions}",
                "-p",
                f"meshes:={config.sim_meshes}",
            ]
            if config.sim_joints:
                arm += ["-p", f"joints:={config.sim_joints}"]
            arm += per_node(i, config.sim_params)
            arm_name = "sim_arm" if config.robots == 1 else f"sim_arm_{i}"
            nodes.append(NodeSpec(arm_name, "sim_robot", "sim_arm", arm, essential=False, sub_namespace=ns))
            topics = {
                "controller": f"{ns}/{t.DEFAULT_CONTROLLER}",
                "joint_states_topic": t.JOINT_STATES.under(ns),
                "reset_service": f"{ns}/{t.RESET_SIMULATION}",
            }
        else:
            topics = {
                "controller": config.controller,
                "joint_states_topic": config.joint_states_topic,
                "reset_service": config.reset_service,
            }
        ex = list(common) + [
            "-p",
            f"publish_trajectories:={config.publish_trajectories}",
            "-p",
            f"expected_subscribers:={1 + config.on_costs}",
            "-p",
            f"executor_id:={name}",
        ]
        if config.robot == "sim" and config.real_time_factor > 0:  # the arm's clock runs on: start a little
            ex += ["-p", "start_delay:=0.1"]  # ahead so that the trajectory arrives before its stamp
        for key, value in topics.items():
            if value:  # empty: the node's default (no reset service); "-p name:=" is no override rule
                ex += ["-p", f"{key}:={value.replace('{i}', str(i))}"]
        # not essential: the coordinator hands a dead robot's rollouts to another (retry_timeout)
        nodes.append(
            NodeSpec(
                name,
                "dmp_executor",
                "robot_executor",
                ex + per_node(i, config.robot_params),
                essential=False,
                executor=True,
            )
        )
    return nodes


def check(config: RunConfig) -> list[NodeSpec]:
    """The nodes of ``config``, each node's parameters checked (ParamError naming the parameter, the
    value and what is allowed); a learner option the variant does not take is refused."""
    nodes = build_nodes(config)
    check_nodes(nodes, {"learner": [parse_assignment(p)[0] for p in config.learner_params]})
    return nodes
