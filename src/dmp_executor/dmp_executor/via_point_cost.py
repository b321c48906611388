"""The paper's eq. (1): a discrete movement that passes through a via-point at time t_v.

    C(τ_{k,i}) = 0.5 Q_e q̈_iᵀ q̈_i + 0.5 R_e θᵀθ                        (t_i ≠ t_v)
    C(τ_{k,i}) = 0.5 Q_e q̈_iᵀ q̈_i + 0.5 R_e θᵀθ + P_viapoint            (t_i = t_v)
    P_viapoint = 10^10 (q_i − q_v)ᵀ (q_i − q_v)

t_v must be one of the sample times t_i = (i + 1)·T/N (within half a step).  θ is the parameter
vector executed at step i (for per-step exploration, θ_{k,i}).
"""

from __future__ import annotations

import numpy as np

from .cost_terms import PAPER_WEIGHTS, control_and_acceleration_cost, sum_of_squares
from .transformation_system import Rollouts, _vector

__all__ = ["ViaPointCost"]


class ViaPointCost:
    """Per-step cost of eq. (1); calling it gives a (K, N) matrix.  A :class:`~dmp_executor.cost_plugins.Cost`.

    As the plug-in ``via_point`` (the paper's discrete tasks) it reads the task fields
    ``task.via_point``, ``task.via_time``, ``task.q_e``, ``task.r_e`` and ``task.penalty``.
    """

    PARAMS = ()
    TASK_FIELDS = ("via_point", "via_time", "q_e", "r_e", "penalty")
    KINDS = ("discrete",)

    @classmethod
    def from_task(cls, context) -> ViaPointCost:
        f = context.fields
        return cls(
            via_point=f["via_point"],
            via_time=f["via_time"],
            times=context.times,
            q_e=f["q_e"],
            r_e=f["r_e"],
            penalty=f["penalty"],
            n_dofs=context.n_dofs,
        )

    def __init__(
        self,
        *,
        via_point,
        via_time: float,
        times: np.ndarray,
        q_e: float = PAPER_WEIGHTS.q_e,
        r_e: float = PAPER_WEIGHTS.r_e,
        penalty: float = PAPER_WEIGHTS.penalty,
        n_dofs: int | None = None,
    ) -> None:
        self.via_point = _vector("via_point", via_point, n_dofs)
        times = np.asarray(times, dtype=float)
        dt = times[1] - times[0]
        i = int(np.argmin(np.abs(times - float(via_time))))
        if abs(times[i] - float(via_time)) > 0.5 * dt + 1e-12:
            raise ValueError(
                f"via_time must lie within the movement's sample times [{times[0]:g}, {times[-1]:g}] s, "
                f"got {via_time!r}"
            )
        self.via_time = float(via_time)
        self.via_index = i
        self.q_e, self.r_e, self.penalty = float(q_e), float(r_e), float(penalty)

    def __call__(self, rollouts: Rollouts, theta) -> np.ndarray:
        cost = control_and_acceleration_cost(rollouts.accelerations, theta, q_e=self.q_e, r_e=self.r_e)
        miss = rollouts.positions[:, self.via_index, :] - self.via_point
        cost[:, self.via_index] += self.penalty * sum_of_squares(miss)
        return cost

    def via_point_distance(self, positions: np.ndarray) -> np.ndarray:
        """‖q(t_v) − q_v‖ for positions (K, N, J) → (K,)."""
        return np.sqrt(sum_of_squares(positions[:, self.via_index, :] - self.via_point))

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """Of one movement (N, J): ``via_point_distance`` ‖q(t_v) − q_v‖."""
        q = np.asarray(positions, dtype=float)[None]
        return {"via_point_distance": float(self.via_point_distance(q)[0])}
