"""The cost ``terms``: the terms users expect, combined by weights in the task file.

Per step i (q, q̇, q̈ of rollout k at t_i; every weight w ≥ 0, a term with w = 0 is left out):

    S_i = 0.5 w_acc q̈ᵀq̈ + 0.5 w_ctrl θᵀθ                         smoothness and control (eq. 1's form)
        + w_pos Σ_j h(q_j;  q_min,j + m_pos, q_max,j − m_pos)       joint position limits
        + w_vel Σ_j h(|q̇_j|; −∞, q̇_max,j − m_vel)                  joint speed limits
        + w_accl Σ_j h(|q̈_j|; −∞, q̈_max,j − m_accl)                joint acceleration limits
        + w_reg max(0, 1 + m_reg − ‖(q − c) / r‖)²                   a forbidden region (ellipsoid)
        + w_via ‖q − q_v‖²                  at the step of t_v only    a via-point
        + w_goal ‖q − g‖²                   at the last step only      the goal at the end

plus the task-space terms on the robot's hand (a Cartesian goal, via-point, forbidden sphere or box,
speed bound: :mod:`dmp_executor.task_space_terms`, by the forward kinematics of ``task.robot_model``),
with the squared hinge h(v; lo, hi) = max(0, v − hi)² + max(0, lo − v)² (zero inside the margin).
The limits are the task's own (``task.position_min`` …, :class:`~dmp_executor.joint_limits.JointLimits`):
a limit weight without the limit in the task is refused.  Each term is a function of
:mod:`dmp_executor.cost_terms`; J* is not computed for this cost.
"""

from __future__ import annotations

import numpy as np

from .cost_plugins import CostContext, CostError, CostParam
from .cost_terms import (
    PAPER_WEIGHTS,
    box_hinge,
    control_and_acceleration_cost,
    magnitude_hinge,
    normalised_distance,
    region_hinge,
    sum_of_squares,
)
from .task_space_terms import TASK_SPACE_PARAMS, TaskSpaceTerms
from .transformation_system import Rollouts

__all__ = ["WeightedTerms"]

_BIG = 1e300


def _w(name: str, default: float, what: str) -> CostParam:
    return CostParam(name, float, default, f"weight of {what} (0: off)", 0.0, _BIG)


class WeightedTerms:
    """Weighted sum of the terms above; calling it gives a (K, N) matrix.
    A :class:`~dmp_executor.cost_plugins.Cost`."""

    TASK_FIELDS = ()
    KINDS = ("discrete", "rhythmic")

    PARAMS = (
        _w("acceleration_weight", PAPER_WEIGHTS.q_e, "the smoothness term 0.5·q̈ᵀq̈ (the paper's Q_e)"),
        _w("control_weight", PAPER_WEIGHTS.r_e, "the control term 0.5·θᵀθ (the paper's R_e)"),
        _w("position_limit_weight", 0.0, "the squared hinge beyond task.position_min/max (less the margin)"),
        CostParam("position_margin", float, 0.0, "the position hinge starts this far inside the limits", 0.0, _BIG),
        _w("velocity_limit_weight", 0.0, "the squared hinge of |q̇| beyond task.velocity_max (less the margin)"),
        CostParam("velocity_margin", float, 0.0, "the speed hinge starts this far below the limit", 0.0, _BIG),
        _w("acceleration_limit_weight", 0.0, "the squared hinge of |q̈| beyond task.acceleration_max"),
        CostParam(
            "acceleration_margin", float, 0.0, "the acceleration hinge starts this far below the limit", 0.0, _BIG
        ),
        _w("region_weight", 0.0, "the forbidden region: max(0, 1 + margin − ‖(q − c)/r‖)²"),
        CostParam("region_center", list, None, "centre c of the forbidden region, J values"),
        CostParam("region_radius", list, None, "semi-axes r of the forbidden region (an ellipsoid), J values > 0"),
        CostParam("region_margin", float, 0.0, "relative margin around the region (0.1: 10 % larger)", 0.0, _BIG),
        _w("via_weight", 0.0, "‖q(t_v) − q_v‖² at the via-point time"),
        CostParam("via_point", list, None, "via-point q_v, J values"),
        CostParam("via_time", float, 0.0, "via-point time t_v (s), a sample time", 0.0, _BIG),
        _w("goal_weight", 0.0, "‖q(T) − g‖² at the last step"),
        CostParam("goal", list, None, "g of the goal term, J values (default: the discrete task's goal)"),
        *TASK_SPACE_PARAMS,
    )

    def __init__(self, context: CostContext, **p) -> None:
        J, times, lim = context.n_dofs, context.times, context.limits
        self.task_space = None
        if any(p[q.name] > 0 for q in TASK_SPACE_PARAMS if q.name.endswith("_weight")):
            self.task_space = TaskSpaceTerms(context, p)
        self.times = times
        self.weights = {
            k: float(p[k]) for k in p if k.endswith("_weight") and not k.startswith(("hand_", "obstacle_", "tool_"))
        }
        self.acceleration_weight, self.control_weight = p["acceleration_weight"], p["control_weight"]
        self.margins = {k: p[f"{k}_margin"] for k in ("position", "velocity", "acceleration")}
        self.limits = lim

        def vec(name: str, default=None) -> np.ndarray:
            value = p.get(name, default)
            if value is None:
                raise CostError(
                    f"cost 'terms': {name.rsplit('_', 1)[0]}_weight > 0 needs task.cost_params.{name} ({J} values)"
                )
            arr = np.asarray(value, dtype=float)
            if arr.shape != (J,):
                raise CostError(
                    f"cost 'terms': task.cost_params.{name} must have {J} values (one per DOF), got {list(value)}"
                )
            return arr

        for kind, bounds in (
            ("position", (lim.position_min, lim.position_max)),
            ("velocity", (lim.velocity_max,)),
            ("acceleration", (lim.acceleration_max,)),
        ):
            if p[f"{kind}_limit_weight"] > 0 and all(b is None for b in bounds):
                need = "task.position_min/position_max" if kind == "position" else f"task.{kind}_max"
                raise CostError(f"cost 'terms': task.cost_params.{kind}_limit_weight > 0 needs {need}")
        self.region = None
        if p["region_weight"] > 0:
            c, r = vec("region_center"), vec("region_radius")
            if np.any(r <= 0):
                raise CostError(f"cost 'terms': task.cost_params.region_radius must be > 0, got {r.tolist()}")
            self.region = (c, r, p["region_margin"])
        self.via = None
        if p["via_weight"] > 0:
            dt = times[1] - times[0]
            i = int(np.argmin(np.abs(times - p["via_time"])))
            if abs(times[i] - p["via_time"]) > 0.5 * dt + 1e-12:
                raise CostError(
                    f"cost 'terms': task.cost_params.via_time must lie within the sample times "
                    f"[{times[0]:g}, {times[-1]:g}] s, got {p['via_time']!r}"
                )
            self.via = (i, vec("via_point"))
        self.goal = None
        if p["goal_weight"] > 0:
            default = context.fields.get("goal")
            self.goal = vec("goal", default)

    def __call__(self, rollouts: Rollouts, theta) -> np.ndarray:
        q, w = rollouts.positions, self.weights
        cost = control_and_acceleration_cost(
            rollouts.accelerations, theta, q_e=self.acceleration_weight, r_e=self.control_weight
        )
        self._add_hinges(rollouts, cost)
        if self.via is not None:
            i, point = self.via
            cost[:, i] += w["via_weight"] * sum_of_squares(q[:, i, :] - point)
        if self.goal is not None:
            cost[:, -1] += w["goal_weight"] * sum_of_squares(q[:, -1, :] - self.goal)
        if self.task_space is not None:
            cost += self.task_space(rollouts)
        return cost

    def _add_hinges(self, rollouts: Rollouts, cost: np.ndarray) -> None:
        """cost (K, N) += the joint-limit hinges and the region's, per step."""
        q, w, lim, m = rollouts.positions, self.weights, self.limits, self.margins
        if w["position_limit_weight"] > 0:
            cost += w["position_limit_weight"] * box_hinge(q, lim.position_min, lim.position_max, m["position"])
        if w["velocity_limit_weight"] > 0:
            cost += w["velocity_limit_weight"] * magnitude_hinge(rollouts.velocities, lim.velocity_max, m["velocity"])
        if w["acceleration_limit_weight"] > 0:
            cost += w["acceleration_limit_weight"] * magnitude_hinge(
                rollouts.accelerations, lim.acceleration_max, m["acceleration"]
            )
        if self.region is not None:
            cost += w["region_weight"] * region_hinge(q, *self.region)

    def settle_cost(self, rollouts: Rollouts) -> np.ndarray:
        """The motion after T of measured movements (K, M steps): the running terms of S (smoothness,
        limit hinges, region, the hand's obstacle and speed bound; no control term: θ acts up to T)
        summed over the M steps in step order, (K,).  The terminal terms are evaluated at the settled
        state, by :func:`dmp_executor.measured_motion.settled_cost`."""
        from .measured_motion import step_sum

        q = rollouts.positions
        cost = control_and_acceleration_cost(
            rollouts.accelerations, np.zeros((q.shape[0], 1)), q_e=self.acceleration_weight, r_e=0.0
        )
        self._add_hinges(rollouts, cost)
        if self.task_space is not None:
            cost += self.task_space.running(rollouts)
        return step_sum(cost)

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """Of one movement (N, J): the active terms' distances (goal, via-point), the region's
        clearance min ‖(q − c)/r‖ − 1 (< 0: inside) and the largest position-limit excursion."""
        q = np.asarray(positions, dtype=float)[None]
        out: dict[str, float] = {}  # the task's own terms first (a summary's headline), the limits last
        if self.task_space is not None:
            out.update(self.task_space.report(q[0], self.times))
        if self.goal is not None:
            out["goal_distance"] = float(np.sqrt(sum_of_squares(q[:, -1] - self.goal))[0])
        if self.via is not None:
            out["via_point_distance"] = float(np.sqrt(sum_of_squares(q[:, self.via[0]] - self.via[1]))[0])
        if self.region is not None:
            c, r, _ = self.region
            out["region_clearance"] = float(normalised_distance(q, c, r).min() - 1.0)
        if self.limits.bounded:
            over = 0.0
            if self.limits.position_max is not None:
                over = max(over, float(np.max(q - self.limits.position_max)))
            if self.limits.position_min is not None:
                over = max(over, float(np.max(self.limits.position_min - q)))
            out["limit_violation"] = max(over, 0.0)
        return out
