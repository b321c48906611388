"""A task's joint limits: the box every movement sent to a robot must stay in.

Each bound is None (no bound) or J values, one per DOF: positions within
[``position_min``, ``position_max``], |q̇| ≤ ``velocity_max``, |q̈| ≤ ``acceleration_max``.
The paper's four tasks have none; a task for a robot gives at least the position limits, or names
its robot model (task.robot_model), whose limits then apply (:meth:`JointLimits.within`: the task
may only narrow them).
Pure numpy: the robot executor checks a rollout with :meth:`JointLimits.violations` before it
is sent, and cost terms penalise a movement beyond them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["JointLimits", "LIMIT_FIELDS"]

LIMIT_FIELDS = ("position_min", "position_max", "velocity_max", "acceleration_max")


def _bound(name: str, value: Any, n_dofs: int) -> np.ndarray | None:
    if value is None or (hasattr(value, "__len__") and len(value) == 0):
        return None
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n_dofs,) or np.isnan(arr).any():
        raise ValueError(f"task.{name} must have {n_dofs} numbers (one per DOF), got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Bounds per DOF (J values each, or None)."""

    n_dofs: int
    position_min: np.ndarray | None = None
    position_max: np.ndarray | None = None
    velocity_max: np.ndarray | None = None
    acceleration_max: np.ndarray | None = None

    @classmethod
    def from_fields(cls, n_dofs: int, fields: Mapping[str, Any]) -> JointLimits:
        """From the task fields of ``LIMIT_FIELDS`` (missing or empty = no bound); ValueError names the field."""
        b = {name: _bound(name, fields.get(name), n_dofs) for name in LIMIT_FIELDS}
        if b["position_min"] is not None and b["position_max"] is not None:
            bad = np.flatnonzero(b["position_min"] >= b["position_max"])
            if bad.size:
                raise ValueError(
                    f"task.position_min must be below task.position_max for every DOF; not for DOF(s) {bad.tolist()}"
                )
        for name in ("velocity_max", "acceleration_max"):
            if b[name] is not None and np.any(b[name] <= 0):
                raise ValueError(f"task.{name} must be > 0 for every DOF, got {b[name].tolist()}")
        return cls(n_dofs=n_dofs, **b)

    def within(
        self,
        position_min: np.ndarray,
        position_max: np.ndarray,
        velocity_max: np.ndarray | None = None,
    ) -> JointLimits:
        """These limits inside a robot model's (J values each, ±inf where the model sets none): every
        bound the tighter of the task's and the model's; a bound neither sets stays None.  ValueError
        when the result leaves a joint no room."""

        def tight(mine, model, pick):
            model = None if model is None else np.asarray(model, dtype=float)
            if model is not None and not np.isfinite(model).any():
                model = None
            if mine is None or model is None:
                out = mine if model is None else model.copy()
            else:
                out = pick(mine, model)
            if out is not None:
                out = np.array(out, dtype=float)
                out.setflags(write=False)
            return out

        lo = tight(self.position_min, position_min, np.maximum)
        hi = tight(self.position_max, position_max, np.minimum)
        if lo is not None and hi is not None and np.any(lo >= hi):
            bad = np.flatnonzero(lo >= hi).tolist()
            raise ValueError(
                f"task.position_min/position_max leave DOF(s) {bad} no room within the robot model's limits"
            )
        return JointLimits(
            n_dofs=self.n_dofs,
            position_min=lo,
            position_max=hi,
            velocity_max=tight(self.velocity_max, velocity_max, np.minimum),
            acceleration_max=self.acceleration_max,
        )

    @property
    def bounded(self) -> bool:
        """True when any bound is set."""
        return any(getattr(self, name) is not None for name in LIMIT_FIELDS)

    def violations(
        self, positions: np.ndarray, velocities: np.ndarray | None = None, accelerations: np.ndarray | None = None
    ) -> np.ndarray:
        """For each of K movements (arrays (K, N, J)): True where any sample is beyond a bound."""
        p = np.asarray(positions, dtype=float)
        bad = np.zeros(p.shape[0], dtype=bool)
        if self.position_min is not None:
            bad |= (p < self.position_min).any(axis=(1, 2))
        if self.position_max is not None:
            bad |= (p > self.position_max).any(axis=(1, 2))
        for values, bound in ((velocities, self.velocity_max), (accelerations, self.acceleration_max)):
            if values is not None and bound is not None:
                bad |= (np.abs(np.asarray(values, dtype=float)) > bound).any(axis=(1, 2))
        return bad

    def to_fields(self) -> dict[str, list[float]]:
        """The bounds that are set, as task fields."""
        return {name: getattr(self, name).tolist() for name in LIMIT_FIELDS if getattr(self, name) is not None}
