"""A task's joint limits: the box every movement sent to a robot must stay in.

Each bound is None (no bound) or J values, one per DOF: positions within
[``position_min``, ``position_max``], |q̇| ≤ ``velocity_max``, |q̈| ≤ ``acceleration_max``.
The paper's four tasks have none; a task for a robot gives at least the position limits, or names
its robot model (task.robot_model), whose limits then apply (:meth:`JointLimits.within`: the task
may only narrow them).
Pure numpy: the robot executor checks a rollout with :meth:`JointLimits.violations` before it
is sent, and cost terms penalise a movement beyond them.

A rollout beyond the limits is never sent; its cost is the planned cost plus the graded penalty of
:meth:`JointLimits.penalty`, at step n (time t_n, step Δt = T/N)::

    c_lim(n) = w · Δt · Σ_j [ e^q_j(n) / s_j + e^v_j(n) / q̇max_j + e^a_j(n) / q̈max_j ]

with the excesses e^q = max(0, q − q_max) + max(0, q_min − q), e^v = max(0, |q̇| − q̇max),
e^a = max(0, |q̈| − q̈max) (a term without its bound is 0), s_j = q_max,j − q_min,j when joint j is
bounded on both sides and 1 (the joint's unit: rad or m) otherwise, and w = ``task.limit_penalty``
(default :data:`LIMIT_PENALTY`).  Summed over n it is w times the time integral of the relative
excess: 0 at the limit (continuous there), growing with how far and how long a movement leaves it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["JointLimits", "LIMIT_FIELDS", "LIMIT_PENALTY", "Excursion", "LimitLog"]

LIMIT_FIELDS = ("position_min", "position_max", "velocity_max", "acceleration_max")
#: w of the graded penalty of a rollout beyond the limits (task.limit_penalty when the task sets none)
LIMIT_PENALTY = 1e8


@dataclass(frozen=True)
class Excursion:
    """The worst excess of one movement: joint ``joint`` (index), ``kind`` (position, velocity or
    acceleration), its value beyond ``limit`` by ``amount`` (> 0) at time ``time`` (s); ``duration``:
    how long (s) any joint was beyond any bound; ``joints``: how many joints were."""

    joint: int
    kind: str
    value: float
    limit: float
    amount: float
    time: float
    duration: float
    joints: int

    def describe(self, joint_names=None) -> str:
        """One line: the joint, the limit, the amount and the time."""
        name = joint_names[self.joint] if joint_names is not None else f"joint {self.joint}"
        symbol = {"position": "q", "velocity": "q̇", "acceleration": "q̈"}[self.kind]
        if self.kind == "position":
            side = "position_max" if self.value > self.limit else "position_min"
            what = f"{symbol} = {self.value:.4g} beyond {side} {self.limit:.4g} by {self.amount:.3g}"
        else:
            bound = abs(self.limit)
            what = (
                f"|{symbol}| = {abs(self.value):.4g} beyond {self.kind}_max {bound:.4g} by {self.amount:.3g} "
                f"({100 * self.amount / bound:.0f} %)"
            )
        others = f", {self.joints} joints" if self.joints > 1 else ""
        return f"{name} {what} at t = {self.time:.3g} s (beyond for {self.duration:.3g} s{others})"


class LimitLog:
    """Rate-limits the lines of rollouts not sent: the first ``burst`` lines are said, then at most one
    per ``interval`` s (wall time, passed in); a line after a silence says how many were left out."""

    def __init__(self, interval: float = 10.0, burst: int = 3) -> None:
        self.interval, self.burst = float(interval), int(burst)
        self.said = 0
        self.suppressed = 0
        self._last: float | None = None

    def line(self, text: str, now: float) -> str | None:
        """``text`` to say now (with the count of the lines left out since the last one), or None."""
        if self.said >= self.burst and self._last is not None and now - self._last < self.interval:
            self.suppressed += 1
            return None
        if self.suppressed:
            text += f" ({self.suppressed} more such line(s) left out in the last {now - self._last:.0f} s)"
        self.said, self.suppressed, self._last = self.said + 1, 0, now
        return text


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

    def _excess(self, positions, velocities=None, accelerations=None):
        """(kind, excess (K, N, J), scale (J,), bound (J,) or None per side) for every bound that is set."""
        p = np.asarray(positions, dtype=float)
        out = []
        if self.position_min is not None or self.position_max is not None:
            scale = np.ones(self.n_dofs)
            if self.position_min is not None and self.position_max is not None:
                span = self.position_max - self.position_min
                scale = np.where(np.isfinite(span), span, 1.0)
            e = np.zeros_like(p)
            if self.position_max is not None:
                e += np.maximum(p - self.position_max, 0.0)
            if self.position_min is not None:
                e += np.maximum(self.position_min - p, 0.0)
            out.append(("position", e, scale, p))
        for kind, values, bound in (
            ("velocity", velocities, self.velocity_max),
            ("acceleration", accelerations, self.acceleration_max),
        ):
            if values is not None and bound is not None:
                v = np.asarray(values, dtype=float)
                out.append((kind, np.maximum(np.abs(v) - bound, 0.0), bound, v))
        return out

    def penalty(self, rollouts, dt: float, weight: float = LIMIT_PENALTY) -> np.ndarray:
        """The graded penalty c_lim (K, N) of K movements (``rollouts``: positions, velocities,
        accelerations (K, N, J)) at step ``dt`` (the module docstring's formula): 0 within the limits."""
        p = np.asarray(rollouts.positions, dtype=float)
        total = np.zeros(p.shape[:2])
        for _kind, e, scale, _v in self._excess(p, rollouts.velocities, rollouts.accelerations):
            total += (e / scale).sum(axis=2)
        return float(weight) * float(dt) * total

    def worst(self, rollouts, times) -> Excursion | None:
        """The largest relative excess of movement 0 of ``rollouts`` (None: within the limits)."""
        parts = self._excess(rollouts.positions[:1], rollouts.velocities[:1], rollouts.accelerations[:1])
        best, beyond = None, None
        for kind, e, scale, v in parts:
            rel = e[0] / scale
            beyond = (rel > 0) if beyond is None else beyond | (rel > 0)
            n, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
            if rel[n, j] > 0 and (best is None or rel[n, j] > best[0]):
                value = float(v[0, n, j])
                if kind == "position":
                    over_max = self.position_max is not None and value > self.position_max[j]
                    limit = float(self.position_max[j] if over_max else self.position_min[j])
                else:
                    bound = self.velocity_max if kind == "velocity" else self.acceleration_max
                    limit = float(np.sign(value) * bound[j])
                best = (rel[n, j], kind, int(j), int(n), value, limit, float(e[0, n, j]))
        if best is None:
            return None
        times = np.asarray(times, dtype=float)
        dt = float(times[1] - times[0]) if times.size > 1 else float(times[0])
        _, kind, j, n, value, limit, amount = best
        return Excursion(
            joint=j,
            kind=kind,
            value=value,
            limit=limit,
            amount=amount,
            time=float(times[n]),
            duration=float(beyond.any(axis=1).sum() * dt),
            joints=int(beyond.any(axis=0).sum()),
        )

    def unbounded_speed(self) -> list[int]:
        """The joints (indices) with no finite velocity limit."""
        if self.velocity_max is None:
            return list(range(self.n_dofs))
        return np.flatnonzero(~np.isfinite(self.velocity_max)).tolist()

    def to_fields(self) -> dict[str, list[float]]:
        """The bounds that are set, as task fields."""
        return {name: getattr(self, name).tolist() for name in LIMIT_FIELDS if getattr(self, name) is not None}
