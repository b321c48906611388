"""The exact optimum J* of a task, for judging how far a learner is from the best possible cost.

The noiseless cost of a constant θ is C(θ) = Σ_i C(τ_i): the trajectory is affine in θ and every
term of eqs. (1)/(2) is a convex quadratic (or a squared hinge) of it, so C is convex and its
minimum is found exactly.  The problem separates per DOF (each term is a sum over DOFs), so each
DOF is a D-dimensional weighted least-squares problem.  Rows, per DOF j:

    √(0.5 Q_e) · q̈_i(θ_j)                   for every step i
    √(0.5 R_e N) · θ_j                       (the θᵀθ term at each of the N steps)
    √P · (q_i(θ_j) − target)                 via-point / phase-0 / phase-π steps, and for the
                                             rhythmic limits every step beyond them (active set)

The active set of the rhythmic limits is found by the usual iteration (solve, re-collect the
steps beyond the limits, repeat until it no longer changes), which terminates on these convex
piecewise-quadratic problems.  Least squares is solved with QR (``lstsq``), not the normal
equations: the 1e10 penalty rows would square the condition number.

J* is known only for these built-in convex costs (``via_point``, ``amplitude``); for any other
cost :func:`known_optimum` is None and :func:`exact_optimum` raises :class:`NoExactOptimum`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .amplitude_cost import AmplitudeCost
from .task import Task
from .via_point_cost import ViaPointCost

__all__ = ["Optimum", "NoExactOptimum", "exact_optimum", "has_exact_optimum", "known_optimum"]


class NoExactOptimum(ValueError):
    """The task's cost is not one whose optimum this module can compute."""


def has_exact_optimum(task: Task) -> bool:
    """True for the paper's costs (eq. 1 on a discrete, eq. 2 on a rhythmic task) with a fixed goal."""
    return task.goal_learning is None and (
        (task.kind == "discrete" and type(task.cost) is ViaPointCost)
        or (task.kind == "rhythmic" and type(task.cost) is AmplitudeCost)
    )


@dataclass(frozen=True)
class Optimum:
    theta: np.ndarray  # (P,)
    cost: float  # J* = C(θ*), computed with the task's own cost function
    active_set_iterations: int


def _solve_dof(task: Task, j: int, max_iter: int = 100) -> tuple[np.ndarray, int]:
    dmp, cost = task.dmp, task.cost
    N = dmp.n_steps
    s = dmp.scale[j]
    free = dmp.free_motion[:, :, j]  # (3, N)
    Pq = s * dmp.response[0]  # (N, D) position per unit θ
    Pa = s * dmp.response[2]
    base_a = np.sqrt(0.5 * cost.q_e)
    A0 = [base_a * Pa, np.sqrt(0.5 * cost.r_e * N) * np.eye(dmp.n_kernels)]
    b0 = [-base_a * free[2], np.zeros(dmp.n_kernels)]
    sp = np.sqrt(cost.penalty)

    def solve(rows_idx, targets):
        A = np.vstack(A0 + [sp * Pq[rows_idx]])
        b = np.concatenate(b0 + [sp * (targets - free[0][rows_idx])])
        return np.linalg.lstsq(A, b, rcond=None)[0]

    if isinstance(cost, ViaPointCost):
        i = cost.via_index
        return solve(np.array([i]), np.array([cost.via_point[j]])), 1
    qmax, qmin = cost.q_max[j], cost.q_min[j]
    at_max, at_min = cost._at_max, cost._at_min
    above = np.zeros(N, bool)
    below = np.zeros(N, bool)
    for it in range(1, max_iter + 1):
        up_rows = np.flatnonzero(at_max | above)
        lo_rows = np.flatnonzero(at_min | below)
        theta = solve(
            np.concatenate([up_rows, lo_rows]),
            np.concatenate([np.full(up_rows.size, qmax), np.full(lo_rows.size, qmin)]),
        )
        q = free[0] + Pq @ theta
        new_above, new_below = q > qmax, q < qmin
        if np.array_equal(new_above, above) and np.array_equal(new_below, below):
            return theta, it
        above, below = new_above, new_below
    raise RuntimeError(f"exact_optimum: the active set of DOF {j} did not settle in {max_iter} iterations")


def exact_optimum(task: Task) -> Optimum:
    """θ* and J* of ``task`` for a θ constant over the movement (what the noiseless rollout runs)."""
    if not has_exact_optimum(task):
        raise NoExactOptimum(
            f"J* is known only for the costs via_point (eq. 1) and amplitude (eq. 2); "
            f"task {task.name!r} has cost {task.cost_name!r}"
        )
    parts, iters = [], 0
    for j in range(task.dmp.n_dofs):
        th, it = _solve_dof(task, j)
        parts.append(th)
        iters = max(iters, it)
    theta = np.concatenate(parts)
    _, c = task.evaluate(theta[None])
    return Optimum(theta=theta, cost=float(c.sum()), active_set_iterations=iters)


def known_optimum(task: Task) -> float | None:
    """J* of ``task`` where it is known (the paper's costs), else None."""
    return exact_optimum(task).cost if has_exact_optimum(task) else None
