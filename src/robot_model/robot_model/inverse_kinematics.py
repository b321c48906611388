"""Inverse kinematics of a task's robot: the task joints q (J,) that put a named frame (site or body) at
a pose, within the joint limits, by ``mink`` (differential IK on the MuJoCo model, a QP per step with
the limits as constraints, solved by daqp).  No ROS import.

Notation: the frame's world position p(q) and rotation R(q) (columns: the frame's axes in the world).
A :class:`Pose` asks for p = x and, optionally, either R = R(w) (a unit quaternion w = (w, x, y, z))
or R·a = d (a tool axis a in the frame pointing along the world direction d; the twist about d is
free).  Residuals: ‖p − x‖ (m) and the angle of Rᵀ·R(w) (rad), or the angle between R·a and d.

The solve is deterministic: damped steps from the seed (the task's start, or a given configuration)
until the residuals are below the tolerances; if the seed's descent stalls (a local minimum against a
limit), from a fixed sequence of restarts (a generator seeded with 0, uniform within the limits; ±π
for an unlimited hinge, ±1 m for an unlimited slide) — the first that reaches wins, so a reachable pose
near the seed gives the solution nearest the seed.  Every joint of the model that is not a task joint
is held at ``qpos`` (default the model's ``qpos0``) by mink's DoF freezing constraint; the task's
limits tighter than the model's are applied by narrowing the ranges of a copy of the model.  The
result is clipped into the limits and its residuals are recomputed from MuJoCo's forward kinematics
of the clipped q.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

__all__ = [
    "IkError",
    "IkResult",
    "Pose",
    "solve_pose",
    "pose_residuals",
    "frame_pose",
    "axis_angle_between",
    "rotation_angle",
]

_RESTARTS = 12
_ITERATIONS = 300
_DT = 1.0  # mink's step: Δq = v·dt; the task's gain 1 asks for the whole error each step (damped)
_LIMIT_ATOL = 1e-6  # a joint this near a bound is reported as at its limit
_UNLIMITED = {int(mujoco.mjtJoint.mjJNT_HINGE): math.pi, int(mujoco.mjtJoint.mjJNT_SLIDE): 1.0}


class IkError(ValueError):
    """A pose that cannot be asked for (bad values, a frame the model lacks)."""


@dataclass(frozen=True)
class Pose:
    """The frame's goal: ``position`` (3,) in m; ``quaternion`` (4,) w, x, y, z, or ``direction`` (3,)
    in the world with ``tool_axis`` (3,) in the frame; neither: the position alone."""

    frame: str
    position: np.ndarray
    quaternion: np.ndarray | None = None
    direction: np.ndarray | None = None
    tool_axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        def vec(name, n, unit):
            v = getattr(self, name)
            if v is None:
                return
            a = np.asarray(v, dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise IkError(f"{name} must be {n} finite numbers, got {v!r}")
            if unit:
                norm = float(np.linalg.norm(a))
                if norm < 1e-9:
                    raise IkError(f"{name} must not be zero, got {list(map(float, a))}")
                a = a / norm
            object.__setattr__(self, name, a)

        vec("position", 3, False)
        vec("quaternion", 4, True)
        vec("direction", 3, True)
        vec("tool_axis", 3, True)
        if self.quaternion is not None and self.direction is not None:
            raise IkError("give the orientation as a quaternion or as a tool direction, not both")

    @property
    def orientation(self) -> str:
        """ "quaternion", "direction" or "none"."""
        return "quaternion" if self.quaternion is not None else "direction" if self.direction is not None else "none"

    def describe(self) -> str:
        text = f"position {_fmt(self.position)} m"
        if self.quaternion is not None:
            text += f", quaternion (w, x, y, z) {_fmt(self.quaternion)}"
        elif self.direction is not None:
            text += f", tool axis {_fmt(self.tool_axis)} along {_fmt(self.direction)}"
        return text


@dataclass(frozen=True)
class IkResult:
    """``q`` (J,) the task joints; ``position_error`` (m) and ``orientation_error`` (rad, 0 when the pose
    asks for none); ``reached``: both within the tolerances; ``at_limits``: the task joints at a bound;
    ``restarts``: the restart that reached (0: the seed's descent), or all tried when none did."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    reached: bool
    at_limits: tuple[str, ...]
    restarts: int

    def describe(self) -> str:
        return f"residual {self.position_error:.3g} m, {self.orientation_error:.3g} rad"


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in v) + ")"


def rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """The angle (rad) of the rotation r_aᵀ·r_b, robust near 0 and π."""
    m = r_a.T @ r_b
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return float(math.atan2(0.5 * np.linalg.norm(axis), 0.5 * (np.trace(m) - 1.0)))


def axis_angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """The angle (rad) between two vectors, atan2(‖u×v‖, u·v)."""
    return float(math.atan2(np.linalg.norm(np.cross(u, v)), float(np.dot(u, v))))


def _frame_type(model: mujoco.MjModel, name: str) -> tuple[str, int]:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if sid >= 0:
        return "site", sid
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid > 0:
        return "body", bid
    raise IkError(f"the model has no frame (site or body) {name!r}")


def frame_pose(model: mujoco.MjModel, data: mujoco.MjData, kind: str, fid: int) -> tuple[np.ndarray, np.ndarray]:
    """The frame's world position and rotation matrix after ``mj_kinematics`` on ``data``."""
    if kind == "site":
        return data.site_xpos[fid].copy(), data.site_xmat[fid].reshape(3, 3).copy()
    return data.xpos[fid].copy(), data.xmat[fid].reshape(3, 3).copy()


def _residuals(pose: Pose, p: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    pos = float(np.linalg.norm(p - pose.position))
    if pose.quaternion is not None:
        goal = np.empty(9)
        mujoco.mju_quat2Mat(goal, pose.quaternion)
        return pos, rotation_angle(goal.reshape(3, 3), r)
    if pose.direction is not None:
        return pos, axis_angle_between(r @ pose.tool_axis, pose.direction)
    return pos, 0.0


def pose_residuals(
    model: mujoco.MjModel, joint_names: Sequence[str], pose: Pose, q: Sequence[float], qpos: np.ndarray | None = None
) -> tuple[float, float]:
    """The residuals (m, rad) of ``pose`` at the task joints ``q`` (the other joints at ``qpos``, default
    ``qpos0``), by MuJoCo's forward kinematics."""
    kind, fid = _frame_type(model, pose.frame)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0 if qpos is None else qpos
    data.qpos[model.jnt_qposadr[ids]] = np.asarray(q, dtype=float)
    mujoco.mj_kinematics(model, data)
    return _residuals(pose, *frame_pose(model, data, kind, fid))


def _minimal_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The rotation of least angle that takes unit u to unit v (about u×v; a fixed perpendicular at π)."""
    c = float(np.dot(u, v))
    axis = np.cross(u, v)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(u, [0.0, 1.0, 0.0])
        axis, s, c = perp / np.linalg.norm(perp), 0.0, -1.0
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        return np.eye(3) + 2.0 * k @ k
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]) / s
    return np.eye(3) + s * k + (1.0 - c) * k @ k


def _rotation(quaternion) -> np.ndarray:
    """The rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, quaternion)
    return rot.reshape(3, 3)


def _task_joints(
    model: mujoco.MjModel,
    joint_names: Sequence[str],
    position_min: Sequence[float] | None,
    position_max: Sequence[float] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The task joints' ids and their limits (J,): the model's ranges within ``position_min`` and
    ``position_max`` (±inf: unlimited); IkError for a joint the model lacks or empty limits."""
    joint_ids = []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0 or int(model.jnt_type[jid]) not in _UNLIMITED:
            raise IkError(f"the model has no hinge or slide joint {name!r}")
        joint_ids.append(jid)
    ids = np.array(joint_ids, dtype=int)
    lo = np.array(model.jnt_range[ids, 0], dtype=float)
    hi = np.array(model.jnt_range[ids, 1], dtype=float)
    limited = model.jnt_limited[ids].astype(bool)
    lo[~limited], hi[~limited] = -np.inf, np.inf
    if position_min is not None:
        lo = np.maximum(lo, np.asarray(position_min, dtype=float))
    if position_max is not None:
        hi = np.minimum(hi, np.asarray(position_max, dtype=float))
    if np.any(lo > hi):
        raise IkError("the joint limits are empty (position_min > position_max)")
    return ids, lo, hi


def _bounded(model: mujoco.MjModel, ids: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> mujoco.MjModel:
    """The limits mink enforces: a copy of the model with the task's ranges on the task joints."""
    bounded = copy.copy(model)
    for k, jid in enumerate(ids):
        if np.isfinite(lo[k]) or np.isfinite(hi[k]):
            bounded.jnt_limited[jid] = 1
            bounded.jnt_range[jid] = [lo[k] if np.isfinite(lo[k]) else -mujoco.mjMAXVAL,
                                      hi[k] if np.isfinite(hi[k]) else mujoco.mjMAXVAL]  # fmt: skip
    return bounded


def solve_pose(
    model: mujoco.MjModel,
    joint_names: Sequence[str],
    pose: Pose,
    seed: Sequence[float],
    *,
    position_min: Sequence[float] | None = None,
    position_max: Sequence[float] | None = None,
    qpos: np.ndarray | None = None,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
) -> IkResult:
    """The task joints ``joint_names`` that put ``pose.frame`` at ``pose``, within the model's ranges and
    ``position_min``/``position_max`` (J,; ±inf or None: the model's), from ``seed`` (J,, clipped into
    the limits); the other joints held at ``qpos``.  Never raises for an unreachable pose: the result
    says ``reached`` False with the best residuals found."""
    import mink  # the IK library: only where a pose is solved

    kind, fid = _frame_type(model, pose.frame)
    ids, lo, hi = _task_joints(model, joint_names, position_min, position_max)
    n = len(ids)
    bounded = _bounded(model, ids, lo, hi)
    qadr = model.jnt_qposadr[ids]
    full = np.array(model.qpos0 if qpos is None else qpos, dtype=float)
    task_dofs = set(int(d) for d in model.jnt_dofadr[ids])
    frozen = [d for d in range(model.nv) if d not in task_dofs]
    constraints = [mink.DofFreezingTask(bounded, dof_indices=frozen)] if frozen else []
    limits = [mink.ConfigurationLimit(bounded, gain=1.0)]  # a step may end on a bound
    frame_task = mink.FrameTask(pose.frame, kind, position_cost=1.0, orientation_cost=1.0, lm_damping=1e-6)
    data = mujoco.MjData(model)
    goal_rot = _rotation(pose.quaternion) if pose.quaternion is not None else None

    def evaluate(q: np.ndarray) -> tuple[float, float]:
        data.qpos[:] = full
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        return _residuals(pose, *frame_pose(model, data, kind, fid))

    def descend(q0: np.ndarray) -> np.ndarray:
        start = full.copy()
        start[qadr] = q0
        configuration = mink.Configuration(bounded, start)
        best, best_err = q0.copy(), math.inf
        for _ in range(_ITERATIONS):
            p, r = frame_pose(model, configuration.data, kind, fid)
            if goal_rot is not None:
                target = goal_rot
            elif pose.direction is not None:  # the least tilt that points the axis; the twist stays
                target = _minimal_rotation(r @ pose.tool_axis, pose.direction) @ r
            else:  # position only: the rotation stays where it is
                target = r
            frame_task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(target), pose.position))
            e_pos, e_rot = _residuals(pose, p, r)
            err = e_pos + 0.1 * e_rot
            if err < best_err - 1e-15:
                best, best_err = configuration.q[qadr].copy(), err
            if e_pos <= 0.01 * position_tolerance and e_rot <= 0.01 * orientation_tolerance:
                break
            try:
                v = mink.solve_ik(configuration, [frame_task], _DT, "daqp", damping=1e-8, limits=limits,
                                  constraints=constraints)  # fmt: skip
            except mink.NoSolutionFound:
                break
            if not np.all(np.isfinite(v)) or np.max(np.abs(v)) < 1e-12:
                break
            configuration.integrate_inplace(v, _DT)
        return best

    def finish(q: np.ndarray, restarts: int) -> IkResult:
        q = np.clip(q, lo, hi)
        e_pos, e_rot = evaluate(q)
        at = tuple(
            joint_names[k]
            for k in range(n)
            if (np.isfinite(lo[k]) and q[k] - lo[k] <= _LIMIT_ATOL)
            or (np.isfinite(hi[k]) and hi[k] - q[k] <= _LIMIT_ATOL)
        )
        ok = e_pos <= position_tolerance and e_rot <= orientation_tolerance
        return IkResult(q, e_pos, e_rot, ok, at, restarts)

    q_seed = np.clip(np.asarray(seed, dtype=float), lo, hi)
    if q_seed.shape != (n,):
        raise IkError(f"the seed must have {n} values (one per task joint), got {len(q_seed)}")
    best = finish(descend(q_seed), 0)
    if best.reached:
        return best
    rng = np.random.default_rng(0)
    spans = np.array([_UNLIMITED[int(model.jnt_type[j])] for j in ids])
    a = np.where(np.isfinite(lo), lo, q_seed - spans)
    b = np.where(np.isfinite(hi), hi, q_seed + spans)
    for i in range(1, _RESTARTS + 1):
        result = finish(descend(a + rng.random(n) * (b - a)), i)
        if result.reached:
            return result
        if (result.position_error, result.orientation_error) < (best.position_error, best.orientation_error):
            best = result
    return dataclasses.replace(best, restarts=_RESTARTS)
