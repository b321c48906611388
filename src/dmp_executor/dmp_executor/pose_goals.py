"""A discrete task's start or goal given as a pose of the hand (``task.pose_frame`` at
``task.goal_position`` and, optionally, ``task.goal_quaternion`` or ``task.goal_direction`` for
``task.tool_axis``; likewise ``task.start_*``), turned into the DMP's joint start y0 and goal g by
inverse kinematics on the task's robot model (:mod:`robot_model.inverse_kinematics`), within the
model's and the task's joint limits.

The start is solved first (seeded from ``task.ik_seed``, else the model's reference configuration),
then the goal (seeded from ``task.ik_seed``, else the start).  A pose whose joint values are given too
(``task.goal`` beside ``task.goal_position``: a recorded task, or the launcher passing the joints it
solved once to every node) is not solved again: the given joints are checked to put the frame at the
pose within the tolerances.  The residuals [m, rad] go into ``task.goal_ik_residual`` /
``task.start_ik_residual``, so the task a run records holds the joints that were used and how well
they meet the pose.  TaskError (exit 2 before any node starts) for a pose not reached, naming the
frame, the pose, the residual and the joints at their limits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .task_schema import TaskError, TaskField, task_field

__all__ = [
    "IK_TOLERANCES",
    "POSE_TASK_FIELDS",
    "POSE_FIELD_NAMES",
    "solve_pose_fields",
    "solved_pose",
    "pose_log_lines",
    "joint_values_text",
]


#: the largest residuals (m, rad) of a solved pose unless task.ik_position_tolerance / ik_orientation_tolerance say
IK_TOLERANCES = (1e-4, 1e-3)
#: A start or goal as the hand's pose instead of joints (dmp_executor/pose_goals.py: inverse kinematics); the
#: last two are set when a pose is solved (the residuals of the joints used).
POSE_TASK_FIELDS: tuple[TaskField, ...] = (
    task_field(
        "pose_frame",
        str,
        "discrete: the frame (a site or body of task.robot_model) whose pose goal_position/start_position give",
        ("discrete",),
    ),
    task_field(
        "goal_position", list, "discrete: the frame's goal position (x, y, z) in m, instead of task.goal", ("discrete",)
    ),
    task_field(
        "goal_quaternion", list, "discrete: the frame's goal orientation, a quaternion (w, x, y, z)", ("discrete",)
    ),
    task_field(
        "goal_direction",
        list,
        "discrete: the world direction (x, y, z) task.tool_axis points at the goal (instead of a quaternion)",
        ("discrete",),
    ),
    task_field(
        "start_position",
        list,
        "discrete: the frame's start position (x, y, z) in m, instead of task.start",
        ("discrete",),
    ),
    task_field(
        "start_quaternion", list, "discrete: the frame's start orientation, a quaternion (w, x, y, z)", ("discrete",)
    ),
    task_field(
        "start_direction", list, "discrete: the world direction task.tool_axis points at the start", ("discrete",)
    ),
    task_field(
        "tool_axis", list, "discrete: the tool's axis (x, y, z) in the pose frame (default: its z axis)", ("discrete",)
    ),
    task_field(
        "ik_seed",
        list,
        "discrete: J values the inverse kinematics starts from (default: task.start for the goal, the "
        "model's reference configuration for a start pose)",
        ("discrete",),
    ),
    task_field(
        "ik_position_tolerance",
        float,
        f"discrete: the largest position residual (m) of a solved pose (default {IK_TOLERANCES[0]:g})",
        ("discrete",),
        low=1e-12,
        high=1.0,
    ),
    task_field(
        "ik_orientation_tolerance",
        float,
        f"discrete: the largest orientation residual (rad) of a solved pose (default {IK_TOLERANCES[1]:g})",
        ("discrete",),
        low=1e-12,
        high=3.2,
    ),
    task_field(
        "goal_ik_residual",
        list,
        "discrete: the goal pose's residual [m, rad] at task.goal (set when solved)",
        ("discrete",),
    ),
    task_field(
        "start_ik_residual",
        list,
        "discrete: the start pose's residual [m, rad] at task.start (set when solved)",
        ("discrete",),
    ),
)
POSE_FIELD_NAMES = tuple(f.name for f in POSE_TASK_FIELDS if not f.name.endswith("_ik_residual"))


def _error(message: str) -> TaskError:
    return TaskError(message)


def joint_values_text(values) -> str:
    """J values as a ``-p`` list that YAML reads back to the same doubles."""
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def _pose(f: dict[str, Any], end: str, frame: str):
    from robot_model.inverse_kinematics import IkError, Pose

    try:
        return Pose(
            frame,
            f[f"{end}_position"],
            quaternion=f.get(f"{end}_quaternion"),
            direction=f.get(f"{end}_direction"),
            tool_axis=f.get("tool_axis") if f.get("tool_axis") is not None else np.array([0.0, 0.0, 1.0]),
        )
    except IkError as exc:
        raise _error(f"task.{end}_position/{end}_quaternion/{end}_direction/tool_axis: {exc}") from None


def solve_pose_fields(f: dict[str, Any], robot, limits) -> None:
    """Set ``f["start"]``/``f["goal"]`` (and their residuals) from the pose fields of ``f`` (the checked
    task fields), or check the given joints against the pose; nothing when no pose field is given."""
    f.pop("goal_ik_residual", None)
    f.pop("start_ik_residual", None)
    given = [n for n in POSE_FIELD_NAMES if f.get(n) is not None]
    if not given:
        return
    for end in ("start", "goal"):
        for key in (f"{end}_quaternion", f"{end}_direction"):
            if f.get(key) is not None and f.get(f"{end}_position") is None:
                raise _error(f"task.{key} needs task.{end}_position (the frame's {end} position, x, y, z in m)")
    ends = [e for e in ("start", "goal") if f.get(f"{e}_position") is not None]
    if not ends:
        raise _error(f"task.{given[0]} needs a pose: task.goal_position (and/or task.start_position)")
    if robot is None:
        raise _error(f"task.{ends[0]}_position (a pose) needs the robot's model: set task.robot_model")
    frame = str(f.get("pose_frame") or "").strip()
    if not frame:
        raise _error(
            f"task.{ends[0]}_position needs task.pose_frame, a frame of robot model {robot.source}: "
            f"{', '.join(robot.frame_names) or 'none'}"
        )
    from robot_model.description import DescriptionError
    from robot_model.inverse_kinematics import pose_residuals, solve_pose

    try:
        robot.frame(frame)
    except DescriptionError as exc:
        raise _error(f"task.pose_frame: {exc}") from None
    tol_p = float(f.get("ik_position_tolerance") or IK_TOLERANCES[0])
    tol_r = float(f.get("ik_orientation_tolerance") or IK_TOLERANCES[1])
    lo = limits.position_min if limits is not None else None
    hi = limits.position_max if limits is not None else None
    names = list(robot.joint_names)
    for end in ends:
        pose = _pose(f, end, frame)
        if f.get(end) is not None:  # joints given beside the pose: they must meet it
            e_pos, e_rot = pose_residuals(robot.model, names, pose, f[end])
            if e_pos > tol_p or e_rot > tol_r:
                raise _error(
                    f"task.{end} {joint_values_text(f[end])} does not put frame {frame!r} at the pose of "
                    f"task.{end}_position ({pose.describe()}): residual {e_pos:.3g} m, {e_rot:.3g} rad (tolerance "
                    f"{tol_p:g} m, {tol_r:g} rad); leave task.{end} out to solve the pose by inverse kinematics"
                )
        else:
            if f.get("ik_seed") is not None:
                seed = np.asarray(f["ik_seed"], dtype=float)
            elif end == "goal" and f.get("start") is not None:
                seed = np.asarray(f["start"], dtype=float)
            else:
                seed = np.array(robot.model.qpos0[robot.qpos_adr], dtype=float)
            result = solve_pose(
                robot.model,
                names,
                pose,
                seed,
                position_min=lo,
                position_max=hi,
                position_tolerance=tol_p,
                orientation_tolerance=tol_r,
            )
            if not result.reached:
                q = result.q
                at = [
                    f"{n} = {q[names.index(n)]:.4g} (limits [{_bound(lo, hi, names.index(n))}])"
                    for n in result.at_limits
                ]
                raise _error(
                    f"task.{end}_position: frame {frame!r} cannot be put at the pose ({pose.describe()}) within "
                    f"the joint limits: the best residual found is {result.position_error:.4g} m, "
                    f"{result.orientation_error:.4g} rad (tolerance {tol_p:g} m, {tol_r:g} rad; from the seed "
                    f"and {result.restarts} restarts); joints at their limits: {'; '.join(at) or 'none'}"
                )
            f[end] = [float(x) for x in result.q]
            e_pos, e_rot = result.position_error, result.orientation_error
        f[f"{end}_ik_residual"] = [float(e_pos), float(e_rot)]


def _bound(lo, hi, j: int) -> str:
    a = lo[j] if lo is not None else -np.inf
    b = hi[j] if hi is not None else np.inf
    return f"{a:.4g}, {b:.4g}"


def pose_log_lines(params: dict[str, Any]) -> list[str]:
    """One line per solved pose of a task's fields (``Task.params``): the frame, the joints, the residual."""
    out = []
    for end in ("start", "goal"):
        residual = params.get(f"{end}_ik_residual")
        if residual is None:
            continue
        out.append(
            f"task {params.get('name', '?')}: {end} pose of {params.get('pose_frame')!r} at task.{end} = "
            f"{joint_values_text(params[end])} (residual {residual[0]:.3g} m, {residual[1]:.3g} rad)"
        )
    return out


def solved_pose(params: dict[str, Any]) -> dict[str, Any] | None:
    """The solved ends of a task's fields (``Task.params``) for a result file: the frame, per end its
    joints and residual [m, rad]; None when the task gives no pose."""
    ends = {
        end: {"joints": list(params[end]), "residual": list(params[f"{end}_ik_residual"])}
        for end in ("start", "goal")
        if params.get(f"{end}_ik_residual") is not None
    }
    return {"frame": params.get("pose_frame"), **ends} if ends else None
