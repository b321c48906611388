"""The paper's eq. (2): a rhythmic movement with a prescribed amplitude.

As printed, eq. (2)'s conditions overlap ("q_min < q < q_max or φ ≠ 0 or φ ≠ π" holds always).
This module reads them as the paper's text describes them — phase-indexed via-points at the
maximum and minimum, and limits never to be crossed — per DOF j:

    C(τ_{k,i}) = 0.5 Q_e q̈_iᵀ q̈_i + 0.5 R_e θᵀθ + Σ_j [ P_max,j + P_min,j ]
    P_max,j = 10^10 (q_j − q_max,j)²   if φ_i is a phase-0 step  or  q_j > q_max,j   (else 0)
    P_min,j = 10^10 (q_j − q_min,j)²   if φ_i is a phase-π step  or  q_j < q_min,j   (else 0)
    q_max = g + A/2,  q_min = g − A/2

so the maximum is at phase 0, the minimum at phase π, and the movement never leaves
[q_min, q_max].  Both terms are convex in q, so the cost stays convex in θ.  The sample grid
rarely hits φ ≡ 0 or π exactly: a phase-0 (π) step is the sample nearest to each time the phase
passes 0 (π) mod 2π, kept when it is within half a step of it.  With the paper's ω = 6π,
N = 100 over 1 s: phase 0 at t = 0.33, 0.67, 1.00 s, phase π at t = 0.17, 0.50, 0.83 s.
"""

from __future__ import annotations

import numpy as np

from .cost_terms import PAPER_WEIGHTS, control_and_acceleration_cost
from .transformation_system import Rollouts, _vector

__all__ = ["AmplitudeCost", "phase_steps"]


def phase_steps(phase: np.ndarray, target: float) -> np.ndarray:
    """Indices of the samples nearest to each crossing of ``target`` (mod 2π) by an increasing phase."""
    phase = np.asarray(phase, dtype=float)
    half = 0.5 * float(np.max(np.diff(phase)))
    first = np.ceil((phase[0] - half - target) / (2 * np.pi))
    last = np.floor((phase[-1] + half - target) / (2 * np.pi))
    out = []
    for m in np.arange(first, last + 1):
        c = target + 2 * np.pi * m
        i = int(np.argmin(np.abs(phase - c)))
        if abs(phase[i] - c) <= half + 1e-12:
            out.append(i)
    return np.array(sorted(set(out)), dtype=int)


class AmplitudeCost:
    """Per-step cost of eq. (2); calling it gives a (K, N) matrix.  A :class:`~dmp_executor.cost_plugins.Cost`.

    As the plug-in ``amplitude`` (the paper's rhythmic tasks) it reads the task fields
    ``task.baseline``, ``task.amplitude``, ``task.q_e``, ``task.r_e`` and ``task.penalty``.
    """

    PARAMS = ()
    TASK_FIELDS = ("amplitude", "q_e", "r_e", "penalty")
    KINDS = ("rhythmic",)

    @classmethod
    def from_task(cls, context) -> AmplitudeCost:
        f = context.fields
        return cls(
            baseline=f["baseline"],
            amplitude=f["amplitude"],
            phases=context.dmp.phase(context.times),
            q_e=f["q_e"],
            r_e=f["r_e"],
            penalty=f["penalty"],
            n_dofs=context.n_dofs,
        )

    def __init__(
        self,
        *,
        baseline,
        amplitude,
        phases: np.ndarray,
        q_e: float = PAPER_WEIGHTS.q_e,
        r_e: float = PAPER_WEIGHTS.r_e,
        penalty: float = PAPER_WEIGHTS.penalty,
        n_dofs: int | None = None,
    ) -> None:
        self.baseline = _vector("baseline", baseline, n_dofs)
        self.amplitude = _vector("amplitude", amplitude, self.baseline.size)
        if np.any(self.amplitude <= 0):
            raise ValueError(f"amplitude must be > 0 in every DOF, got {self.amplitude.tolist()}")
        self.q_max = self.baseline + 0.5 * self.amplitude
        self.q_min = self.baseline - 0.5 * self.amplitude
        self.max_steps = phase_steps(phases, 0.0)
        self.min_steps = phase_steps(phases, np.pi)
        n = len(phases)
        self._at_max = np.zeros(n, dtype=bool)
        self._at_max[self.max_steps] = True
        self._at_min = np.zeros(n, dtype=bool)
        self._at_min[self.min_steps] = True
        self.q_e, self.r_e, self.penalty = float(q_e), float(r_e), float(penalty)

    def penalties(self, positions: np.ndarray) -> np.ndarray:
        """Σ_j P_max,j + P_min,j at every step: (K, N) from positions (K, N, J)."""
        total = None
        for j in range(positions.shape[-1]):
            q = positions[..., j]
            up, lo = q - self.q_max[j], q - self.q_min[j]
            p = np.where(self._at_max | (up > 0), up * up, 0.0)
            p = p + np.where(self._at_min | (lo < 0), lo * lo, 0.0)
            total = p if total is None else total + p
        return self.penalty * total

    def __call__(self, rollouts: Rollouts, theta) -> np.ndarray:
        cost = control_and_acceleration_cost(rollouts.accelerations, theta, q_e=self.q_e, r_e=self.r_e)
        return cost + self.penalties(rollouts.positions)

    def limit_violation(self, positions: np.ndarray) -> np.ndarray:
        """Largest excursion beyond [q_min, q_max] over steps and DOFs, (K,); 0 when kept."""
        over = np.maximum(positions - self.q_max, 0.0)
        under = np.maximum(self.q_min - positions, 0.0)
        return np.maximum(over, under).max(axis=(1, 2))

    def extremum_error(self, positions: np.ndarray) -> np.ndarray:
        """Largest |q − q_max| at phase-0 steps and |q − q_min| at phase-π steps, (K,)."""
        e1 = np.abs(positions[:, self.max_steps, :] - self.q_max).max(axis=(1, 2))
        e2 = np.abs(positions[:, self.min_steps, :] - self.q_min).max(axis=(1, 2))
        return np.maximum(e1, e2)

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """Of one movement (N, J): ``limit_violation`` and ``extremum_error`` (see above)."""
        q = np.asarray(positions, dtype=float)[None]
        return {
            "limit_violation": float(self.limit_violation(q)[0]),
            "extremum_error": float(self.extremum_error(q)[0]),
        }
