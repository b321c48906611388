"""Task-space terms of the cost ``terms``: the robot's "hand" (a named site or body of the task's robot
model) in Cartesian space, p(q) by the model's forward kinematics (:mod:`robot_model.kinematics`) from
the joint positions the executor gives (simulated or measured), ṗ = J(q) q̇ from the velocities.

Per step i (every weight w ≥ 0; a term with w = 0 is left out; distances in metres, the world frame
of the model):

    + w_hgoal ‖p(t_N) − x_g‖²                    at the last step only        the hand's goal
    + w_hvia  ‖p(t_v) − x_v‖²                    at the step of t_v only       the hand's via-point
    + w_obs Σ_f max(0, m_obs − d(p_f))²          every step                    the forbidden region
    + w_speed max(0, ‖ṗ‖ − (v_max − m_speed))²   every step                    the hand's speed bound

and on the hand's orientation R(q) (its rotation matrix; a tool axis a in the hand's frame points along
u = R·a in the world):

    + w_ori   φ(t_N)²                             at the last step only        the goal orientation
    + w_vori  φ(t_v)²                             at the step of t_v only       the via-point orientation
    + w_cone  max(0, ∠(u, d_c) − (α − m_cone))²   every step                    the tool axis in a cone

φ is the angle (rad) to the asked orientation: of R_gᵀ·R for a quaternion R_g = R(w), or ∠(u, d) for a
direction d the tool axis must point along (the twist about it free); ∠(u, v) = atan2(‖u × v‖, u·v).
The hand's goal position and orientation default to the task's pose goal (task.goal_position,
task.goal_quaternion / goal_direction, task.tool_axis) when the hand is task.pose_frame.

d is the signed distance to the region (a sphere ‖p − c‖ − r, or an axis-aligned box), negative
inside; the points p_f are the hand, the frames of ``obstacle_frames`` and, with
``obstacle_link_points`` = n > 0, n points evenly spaced on each segment between consecutive ones
(the chain obstacle_frames…, hand in the order given: the links between them).  Each rollout's
numbers come from elementwise operations and fixed-order sums: batch-independent.
"""

from __future__ import annotations

import numpy as np

from .cost_plugins import CostContext, CostError, CostParam
from .cost_terms import box_distance, clearance_hinge, sphere_distance, sum_of_squares
from .transformation_system import Rollouts

__all__ = [
    "TaskSpaceTerms",
    "TASK_SPACE_PARAMS",
    "REGION_SHAPES",
    "angle_between",
    "quaternion_matrix",
    "rotation_angle_to",
    "tool_axis_world",
]

_BIG = 1e300
REGION_SHAPES = ("sphere", "box")


def _w(name: str, what: str) -> CostParam:
    return CostParam(name, float, 0.0, f"weight of {what} (0: off)", 0.0, _BIG)


TASK_SPACE_PARAMS: tuple[CostParam, ...] = (
    CostParam("hand_frame", str, "", "the hand: a site or body of task.robot_model (task-space terms need it)"),
    _w("hand_goal_weight", "‖p(T) − x_g‖², the hand at the end (m²)"),
    CostParam("hand_goal", list, None, "x_g, the hand's goal position (x, y, z) in m"),
    _w("hand_via_weight", "‖p(t_v) − x_v‖², the hand at the via-point time (m²)"),
    CostParam("hand_via_point", list, None, "x_v, the hand's via-point (x, y, z) in m"),
    CostParam("hand_via_time", float, 0.0, "t_v, the hand's via-point time (s), a sample time", 0.0, _BIG),
    _w("obstacle_weight", "Σ_f max(0, margin − d_f)², the hand (and obstacle_frames) in the forbidden region"),
    CostParam("obstacle_shape", str, "sphere", "the forbidden region: sphere or box (axis-aligned)"),
    CostParam("obstacle_center", list, None, "the region's centre (x, y, z) in m"),
    CostParam("obstacle_radius", float, 0.0, "sphere: its radius (m)", 0.0, _BIG),
    CostParam("obstacle_half_size", list, None, "box: its half sizes (x, y, z) in m, > 0"),
    CostParam("obstacle_margin", float, 0.0, "the hinge starts this far (m) outside the region", 0.0, _BIG),
    CostParam(
        "obstacle_frames",
        str,
        "",
        "other sites or bodies that must avoid the region, comma-separated, along the chain towards the hand",
    ),
    CostParam(
        "obstacle_link_points",
        int,
        0,
        "points checked on each segment between consecutive obstacle frames and the hand (0: the frames only)",
        0,
        1000,
    ),
    _w("hand_orientation_weight", "φ(T)², the hand's angle to its goal orientation at the end (rad²)"),
    CostParam("hand_goal_quaternion", list, None, "the hand's goal orientation, a quaternion (w, x, y, z)"),
    CostParam("hand_goal_direction", list, None, "instead: the world direction the tool axis points at the end"),
    CostParam(
        "hand_tool_axis",
        list,
        None,
        "the tool axis (x, y, z) in the hand's frame (default: task.tool_axis, else z)",
    ),
    _w("hand_via_orientation_weight", "φ(t_v)², the hand's angle to its via orientation at hand_via_time (rad²)"),
    CostParam("hand_via_quaternion", list, None, "the hand's orientation at t_v, a quaternion (w, x, y, z)"),
    CostParam("hand_via_direction", list, None, "instead: the world direction the tool axis points at t_v"),
    _w("tool_cone_weight", "max(0, ∠(R·a, d_c) − (angle − margin))², the tool axis within a cone, every step"),
    CostParam("tool_cone_direction", list, None, "d_c, the cone's axis (x, y, z) in the world"),
    CostParam("tool_cone_angle", float, 0.0, "α, the cone's half angle (rad)", 0.0, 3.2),
    CostParam("tool_cone_margin", float, 0.0, "the cone's hinge starts this much (rad) inside α", 0.0, 3.2),
    _w("hand_speed_weight", "max(0, ‖ṗ‖ − (hand_speed_max − margin))², the hand's speed bound"),
    CostParam("hand_speed_max", float, 0.0, "the hand's speed bound (m/s)", 0.0, _BIG),
    CostParam("hand_speed_margin", float, 0.0, "the speed hinge starts this far below the bound (m/s)", 0.0, _BIG),
)
_WEIGHTS = (
    "hand_goal_weight",
    "hand_via_weight",
    "obstacle_weight",
    "hand_speed_weight",
    "hand_orientation_weight",
    "hand_via_orientation_weight",
    "tool_cone_weight",
)


def _unit(p: dict, name: str, n: int, need: str) -> np.ndarray:
    value = p.get(name)
    arr = np.asarray(value, dtype=float) if value is not None else None
    if arr is None or arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) < 1e-9:
        raise CostError(
            f"cost 'terms': task.cost_params.{name} must be {n} numbers, not all zero ({need}), got {value!r}"
        )
    return arr / np.linalg.norm(arr)


def quaternion_matrix(w: np.ndarray) -> np.ndarray:
    """R(w) of a unit quaternion w = (w, x, y, z) (MuJoCo's convention)."""
    a, b, c, d = w
    return np.array(
        [
            [1 - 2 * (c * c + d * d), 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), 1 - 2 * (b * b + d * d), 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), 1 - 2 * (b * b + c * c)],
        ]
    )


def tool_axis_world(rot: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """u = R·a, (..., 3) for rotations (..., 3, 3), by fixed-order sums."""
    return rot[..., :, 0] * axis[0] + rot[..., :, 1] * axis[1] + rot[..., :, 2] * axis[2]


def angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """∠(u, v) = atan2(‖u × v‖, u·v) over the last axis (u (..., 3), v (3,)), elementwise."""
    cx = u[..., 1] * v[2] - u[..., 2] * v[1]
    cy = u[..., 2] * v[0] - u[..., 0] * v[2]
    cz = u[..., 0] * v[1] - u[..., 1] * v[0]
    dot = u[..., 0] * v[0] + u[..., 1] * v[1] + u[..., 2] * v[2]
    return np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), dot)


def rotation_angle_to(rot: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The angle of R_gᵀ·R for rotations R (..., 3, 3) and one R_g (3, 3), elementwise (atan2 of the
    half norm of the skew part and the half trace less one: accurate near 0 and π)."""
    m = [[None] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(3):  # (R_gᵀ R)_ij = Σ_k R_g[k, i] R[k, j]
            m[i][j] = goal[0, i] * rot[..., 0, j] + goal[1, i] * rot[..., 1, j] + goal[2, i] * rot[..., 2, j]
    sx, sy, sz = m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]
    return np.arctan2(0.5 * np.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (m[0][0] + m[1][1] + m[2][2] - 1.0))


def _point(p: dict, name: str) -> np.ndarray:
    value = p.get(name)
    weight = {"hand_goal": "hand_goal_weight", "hand_via_point": "hand_via_weight"}.get(name, "obstacle_weight")
    if value is None:
        raise CostError(f"cost 'terms': task.cost_params.{weight} > 0 needs task.cost_params.{name} (x, y, z in m)")
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise CostError(f"cost 'terms': task.cost_params.{name} must have 3 values (x, y, z in m), got {list(value)}")
    return arr


def _region(p: dict) -> tuple:
    """The forbidden region (shape, center, size, margin): a sphere's radius or a box's half sizes."""
    shape = p["obstacle_shape"]
    if shape not in REGION_SHAPES:
        raise CostError(
            f"cost 'terms': task.cost_params.obstacle_shape must be one of {', '.join(REGION_SHAPES)}, got {shape!r}"
        )
    center = _point(p, "obstacle_center")
    if shape == "sphere":
        if p["obstacle_radius"] <= 0:
            raise CostError("cost 'terms': a sphere needs task.cost_params.obstacle_radius > 0 (m)")
        size = float(p["obstacle_radius"])
    else:
        size = _point(p, "obstacle_half_size")
        if np.any(size <= 0):
            raise CostError(f"cost 'terms': task.cost_params.obstacle_half_size must be > 0, got {size.tolist()}")
    return (shape, center, size, float(p["obstacle_margin"]))


def _with_pose_defaults(p: dict, fields: dict, hand: str) -> dict:
    """The cost parameters with the task's pose goal as the default of the hand's goal position and
    orientation when the task's pose is the hand's (an orientation of the cost's own wins), and the
    task's tool axis as the hand's."""
    if bool(fields.get("pose_frame")) and fields.get("pose_frame") == hand:
        for key, field in (
            ("hand_goal", "goal_position"),
            ("hand_goal_quaternion", "goal_quaternion"),
            ("hand_goal_direction", "goal_direction"),
            ("hand_tool_axis", "tool_axis"),
        ):
            if p.get(key) is None and fields.get(field) is not None:
                if (
                    key != "hand_goal"
                    and key != "hand_tool_axis"
                    and (p.get("hand_goal_quaternion") is not None or p.get("hand_goal_direction") is not None)
                ):
                    continue  # an orientation of the cost's own wins
                p = {**p, key: list(fields[field])}
    if p.get("hand_tool_axis") is None and fields.get("tool_axis") is not None:
        p = {**p, "hand_tool_axis": list(fields["tool_axis"])}
    return p


def _via_step(times: np.ndarray, via_time: float) -> int:
    """The step of ``times`` at the via time (within half a step of it)."""
    dt = times[1] - times[0]
    i = int(np.argmin(np.abs(times - via_time)))
    if abs(times[i] - via_time) > 0.5 * dt + 1e-12:
        raise CostError(
            f"cost 'terms': task.cost_params.hand_via_time must lie within the sample times "
            f"[{times[0]:g}, {times[-1]:g}] s, got {via_time!r}"
        )
    return i


class TaskSpaceTerms:
    """The task-space terms above, built once from the cost context (its ``robot``: the task's robot
    description, ``robot.model`` a MuJoCo model, ``robot.joint_names`` the task's joints)."""

    def __init__(self, context: CostContext, p: dict) -> None:
        from robot_model.kinematics import ForwardKinematics, KinematicsError

        self.weights = {k: float(p[k]) for k in _WEIGHTS}
        robot = getattr(context, "robot", None)
        if robot is None:
            raise CostError(
                "cost 'terms': the task-space terms (" + ", ".join(k for k in _WEIGHTS if self.weights[k] > 0) + ") "
                "need the robot's model: set task.robot_model (an MJCF or URDF file)"
            )
        hand = p["hand_frame"].strip()
        if not hand:
            raise CostError("cost 'terms': the task-space terms need task.cost_params.hand_frame (a site or body)")
        others: list[str] = []
        self.region = _region(p) if self.weights["obstacle_weight"] > 0 else None
        if self.region is not None:
            others = [n.strip() for n in p["obstacle_frames"].split(",") if n.strip()]
        self.n_link_points = int(p["obstacle_link_points"]) if self.region is not None else 0
        self.frames = (hand, *others)
        try:
            self.kinematics = ForwardKinematics(
                robot.model, tuple(robot.joint_names), self.frames, qpos=getattr(robot, "qpos", None)
            )
        except KinematicsError as exc:
            which = "hand_frame" if hand in str(exc).split(";")[0] else "obstacle_frames"
            raise CostError(f"cost 'terms': task.cost_params.{which}: {exc}") from None
        if tuple(robot.joint_names) != tuple(context.joint_names):
            raise CostError(
                f"cost 'terms': the robot model's task joints {list(robot.joint_names)} are not the task's "
                f"joints {list(context.joint_names)}"
            )
        times = context.times
        fields = getattr(context, "fields", {}) or {}
        p = _with_pose_defaults(p, fields, hand)
        self.tool_axis = (
            _unit(p, "hand_tool_axis", 3, "a direction in the hand's frame")
            if p.get("hand_tool_axis") is not None
            else np.array([0.0, 0.0, 1.0])
        )
        self.orientation_goal = self._orientation(p, "hand_orientation_weight", "hand_goal")
        self.via_orientation = None
        self.cone = None
        if self.weights["tool_cone_weight"] > 0:
            if p["tool_cone_angle"] <= 0:
                raise CostError("cost 'terms': tool_cone_weight > 0 needs task.cost_params.tool_cone_angle > 0 (rad)")
            self.cone = (
                _unit(p, "tool_cone_direction", 3, "the cone's axis in the world"),
                float(p["tool_cone_angle"]),
                float(p["tool_cone_margin"]),
            )
        self.goal = _point(p, "hand_goal") if self.weights["hand_goal_weight"] > 0 else None
        self.via = None
        if self.weights["hand_via_weight"] > 0:
            i = _via_step(times, p["hand_via_time"])
            self.via = (i, _point(p, "hand_via_point"))
        if self.weights["hand_via_orientation_weight"] > 0:
            i = _via_step(times, p["hand_via_time"])
            self.via_orientation = (i, self._orientation(p, "hand_via_orientation_weight", "hand_via"))
        self.needs_rotations = any(x is not None for x in (self.orientation_goal, self.via_orientation, self.cone))
        self.speed = None
        if self.weights["hand_speed_weight"] > 0:
            if p["hand_speed_max"] <= 0:
                raise CostError("cost 'terms': hand_speed_weight > 0 needs task.cost_params.hand_speed_max > 0 (m/s)")
            self.speed = (float(p["hand_speed_max"]), float(p["hand_speed_margin"]))

    def _orientation(self, p: dict, weight: str, prefix: str):
        """("quaternion", R_g) or ("direction", d) of ``prefix``_quaternion / _direction; None when the
        weight is 0; CostError when the weight asks for an orientation that is not (or twice) given."""
        if self.weights[weight] <= 0:
            return None
        quat, direction = p.get(f"{prefix}_quaternion"), p.get(f"{prefix}_direction")
        if (quat is None) == (direction is None):
            raise CostError(
                f"cost 'terms': task.cost_params.{weight} > 0 needs one of task.cost_params.{prefix}_quaternion "
                f"(w, x, y, z) or task.cost_params.{prefix}_direction (x, y, z)"
                + (", not both" if quat is not None else "")
            )
        if quat is not None:
            return ("quaternion", quaternion_matrix(_unit(p, f"{prefix}_quaternion", 4, "a rotation")))
        return ("direction", _unit(p, f"{prefix}_direction", 3, "a direction in the world"))

    def orientation_angle(self, rot: np.ndarray, target) -> np.ndarray:
        """φ of rotations (..., 3, 3) to a target ("quaternion", R_g) or ("direction", d), elementwise."""
        kind, value = target
        if kind == "quaternion":
            return rotation_angle_to(rot, value)
        return angle_between(tool_axis_world(rot, self.tool_axis), value)

    def cone_angle(self, rot: np.ndarray) -> np.ndarray:
        """∠(R·a, d_c) of rotations (..., 3, 3)."""
        return angle_between(tool_axis_world(rot, self.tool_axis), self.cone[0])

    @property
    def active(self) -> bool:
        return any(w > 0 for w in self.weights.values())

    def hand_path(self, positions: np.ndarray) -> np.ndarray:
        """p(q) of the hand, (..., 3) for joint positions (..., J)."""
        return self.kinematics.positions(positions)[..., 0, :]

    def _points(self, frames: np.ndarray) -> np.ndarray:
        """The points the region must keep out: the frames (…, F, 3) and the link points between them."""
        if self.n_link_points == 0 or frames.shape[-2] < 2:
            return frames
        chain = np.concatenate([frames[..., 1:, :], frames[..., :1, :]], axis=-2)  # others…, hand
        s = np.arange(1, self.n_link_points + 1) / (self.n_link_points + 1)
        a, b = chain[..., :-1, None, :], chain[..., 1:, None, :]
        links = a + s[:, None] * (b - a)  # (..., F - 1, n, 3)
        return np.concatenate([frames, links.reshape(links.shape[:-3] + (-1, 3))], axis=-2)

    def distances(self, positions: np.ndarray) -> np.ndarray:
        """Signed distances (..., P) of the checked points to the region (< 0: inside)."""
        shape, center, size, _ = self.region
        points = self._points(self.kinematics.positions(positions))
        return sphere_distance(points, center, size) if shape == "sphere" else box_distance(points, center, size)

    def __call__(self, rollouts: Rollouts) -> np.ndarray:
        """The task-space part of S, (K, N)."""
        q, w = rollouts.positions, self.weights
        rot = None
        if self.speed is not None:
            frames, velocity = self.kinematics.positions_and_velocities(q, rollouts.velocities)
        elif self.needs_rotations:
            frames, rotations = self.kinematics.poses(q)
            rot, velocity = rotations[..., 0, :, :], None
        else:
            frames, velocity = self.kinematics.positions(q), None
        if self.needs_rotations and rot is None:
            rot = self.kinematics.poses(q)[1][..., 0, :, :]
        hand = frames[..., 0, :]
        cost = np.zeros(q.shape[:2])
        if self.region is not None:
            shape, center, size, margin = self.region
            points = self._points(frames)
            d = sphere_distance(points, center, size) if shape == "sphere" else box_distance(points, center, size)
            hinge = clearance_hinge(d, margin)
            acc = hinge[..., 0]
            for f in range(1, hinge.shape[-1]):  # fixed-order sum over the points
                acc = acc + hinge[..., f]
            cost += w["obstacle_weight"] * acc
        if self.speed is not None:
            bound, margin = self.speed
            over = np.maximum(np.sqrt(sum_of_squares(velocity[..., 0, :])) - (bound - margin), 0.0)
            cost += w["hand_speed_weight"] * (over * over)
        if self.via is not None:
            i, point = self.via
            cost[:, i] += w["hand_via_weight"] * sum_of_squares(hand[:, i] - point)
        if self.goal is not None:
            cost[:, -1] += w["hand_goal_weight"] * sum_of_squares(hand[:, -1] - self.goal)
        if self.cone is not None:
            _, angle, margin = self.cone
            over = np.maximum(self.cone_angle(rot) - (angle - margin), 0.0)
            cost += w["tool_cone_weight"] * (over * over)
        if self.via_orientation is not None:
            i, target = self.via_orientation
            phi = self.orientation_angle(rot[:, i], target)
            cost[:, i] += w["hand_via_orientation_weight"] * (phi * phi)
        if self.orientation_goal is not None:
            phi = self.orientation_angle(rot[:, -1], self.orientation_goal)
            cost[:, -1] += w["hand_orientation_weight"] * (phi * phi)
        return cost

    def running(self, rollouts: Rollouts) -> np.ndarray:
        """The terms of every step (the forbidden region, the speed bound), (K, M) for any M steps: the
        motion after T of a measured movement (:meth:`WeightedTerms.settle_cost`)."""
        q, w = rollouts.positions, self.weights
        cost = np.zeros(q.shape[:2])
        if self.region is None and self.speed is None:
            return cost
        if self.speed is not None:
            frames, velocity = self.kinematics.positions_and_velocities(q, rollouts.velocities)
        else:
            frames, velocity = self.kinematics.positions(q), None
        if self.region is not None:
            shape, center, size, margin = self.region
            points = self._points(frames)
            d = sphere_distance(points, center, size) if shape == "sphere" else box_distance(points, center, size)
            hinge = clearance_hinge(d, margin)
            acc = hinge[..., 0]
            for f in range(1, hinge.shape[-1]):
                acc = acc + hinge[..., f]
            cost += w["obstacle_weight"] * acc
        if self.speed is not None:
            bound, margin = self.speed
            over = np.maximum(np.sqrt(sum_of_squares(velocity[..., 0, :])) - (bound - margin), 0.0)
            cost += w["hand_speed_weight"] * (over * over)
        return cost

    def report(self, positions: np.ndarray, times: np.ndarray) -> dict[str, float]:
        """Of one movement (N, J): the hand's distances to its goal and via-point (m), the region's
        clearance min d (m, < 0: inside), the hand's angles to its goal and via orientations and the
        tool axis's largest angle to the cone's axis (rad), and the hand's peak speed (m/s, by differences)."""
        hand = self.hand_path(positions)
        out: dict[str, float] = {}
        if self.goal is not None:
            out["hand_goal_distance"] = float(np.sqrt(sum_of_squares(hand[-1] - self.goal)))
        if self.via is not None:
            out["hand_via_distance"] = float(np.sqrt(sum_of_squares(hand[self.via[0]] - self.via[1])))
        if self.region is not None:
            out["obstacle_clearance"] = float(self.distances(positions).min())
        if self.needs_rotations:
            rot = self.kinematics.poses(positions)[1][:, 0]
            if self.orientation_goal is not None:
                out["hand_orientation_error"] = float(self.orientation_angle(rot[-1], self.orientation_goal))
            if self.via_orientation is not None:
                i, target = self.via_orientation
                out["hand_via_orientation_error"] = float(self.orientation_angle(rot[i], target))
            if self.cone is not None:
                out["tool_cone_peak_angle"] = float(self.cone_angle(rot).max())
        if self.speed is not None:
            out["hand_peak_speed"] = float(np.sqrt(sum_of_squares(np.gradient(hand, times, axis=0))).max())
        return out
