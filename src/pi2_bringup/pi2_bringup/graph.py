"""A run's options, typed (no rclpy): :class:`RunConfig`, what ``scripts/run_pipeline.py`` maps its command
line to, and what comes from the task's robot (:func:`sim_arm_for`, :func:`task_robot`).  The nodes of a
run are planned from it by :func:`pi2_bringup.plan.plan_run`.

``NAME:=VALUE`` options go to every node of their kind, ``I:NAME:=VALUE`` to node I (0-based) only
(:func:`per_node`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmp_executor.pose_goals import joint_values_text
from dmp_executor.task import Task
from pi2_learner.variants import DEFAULT_VARIANT
from sim_robot.simulator import ArmSimulator, SimulatorError

__all__ = [
    "RunConfig",
    "ROBOT_KINDS",
    "SIM_ARMS",
    "sim_arm_for",
    "task_robot",
    "solved_joints",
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
    # the learner's parameters the command line sets, by name (updates, seed, lambda_init …: LearnerParams);
    # the others are the node's defaults or its params files' (lambda_init: the task file's)
    learner: Mapping[str, Any] = field(default_factory=dict)
    executors: int = 1  # kinematic executors started here
    remote_executors: int = 0  # executors started elsewhere that the learner waits for
    robot: str = "none"  # one of ROBOT_KINDS
    robots: int = 0  # robots (each with a robot executor) with robot != "none"
    publish_trajectories: str = "all"
    params_files: Sequence[Path] = ()  # more params files for every node
    learner_params: Sequence[str] = ()  # NAME:=VALUE for the learner
    preset: str | None = None  # a named set of learner options (pi2_learner.presets); learner_params override it
    extra_subscribers: int = 0  # nodes of the user's own that must see every message
    record: Path | None = None  # the recorder's MCAP file (None: no recorder)
    record_trajectories: bool = False
    record_intermediate: bool = False
    executor_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    coordinator_params: Sequence[str] = ()
    sim_model: str = ""  # robot == "sim": the arm's model (sim_arm_for)
    initial_positions: Sequence[float] = ()  # robot == "sim": the arm's start (sim_arm_for)
    sim_joints: Sequence[str] = ()  # robot == "sim": the joints its controller drives (the task's)
    sim_meshes: str = "error"  # robot == "sim": a missing URDF collision mesh (the task's robot_meshes)
    robot_model: str = ""  # the task's robot model, absolute, for the task nodes (wherever they start)
    solved_joints: Sequence[str] = ()  # task.start/goal:=[...] solved once from the task's pose (task_robot)
    real_time_factor: float = 0.0
    sim_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    robot_params: Sequence[str] = ()  # NAME:=VALUE or I:NAME:=VALUE
    # robot == "external": the robot executors' parameters the command line sets, by name (controller,
    # joint_states_topic, reset_service: RobotExecutorParams; {i}: the robot's index); a simulated arm's own
    robot_executor: Mapping[str, Any] = field(default_factory=dict)
    checkpoint: Path | None = None
    resume: bool = False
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


def sim_arm_for(task: Task, model: str | None = None) -> tuple[str, tuple[float, ...]]:
    """The simulated arm of ``task``: ``model`` (default: the task's robot_model, else by its number of
    joints, SIM_ARMS) and its initial positions (the task's start for its joints, the model's reference
    pose for the others).  ValueError when the model lacks a joint of the task or does
    not suit the controller."""
    model = model or task.params.get("robot_model") or SIM_ARMS.get(task.dmp.n_dofs, "")
    try:
        arm = ArmSimulator(model, joints=task.joint_names, meshes=task.params.get("robot_meshes") or "error")
    except SimulatorError as exc:
        raise ValueError(f"--sim-model {model!r} (task {task.name}): {exc}") from None
    start = dict(zip(task.joint_names, task.dmp.start))
    initial = [float(start.get(n, q)) for n, q in zip(arm.joint_names, arm.initial_positions)]
    return model, tuple(initial)


def task_robot(task: Task) -> dict[str, Any]:
    """The RunConfig fields that come from the task's robot: its model file (absolute), the joints the
    simulated arm drives, and what to do with a missing mesh."""
    return {
        "robot_model": task.params.get("robot_model", ""),
        "sim_joints": tuple(task.joint_names),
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
    """The NAME:=VALUE assignments of node ``i`` among NAME:=VALUE (every node) and I:NAME:=VALUE (node I
    only) options."""
    out = []
    for extra in extras:
        index, sep, rest = extra.partition(":")
        if sep and index.isdigit() and not rest.startswith("="):
            if int(index) == i:
                out.append(rest)
        else:
            out.append(extra)
    return out
