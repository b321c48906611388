"""Convergence of a cost curve c_0 … c_U (c_u: the noiseless cost after u updates).

The paper: "either a 95 % or greater decrease from the initial value, or a less than 1 %
difference between consecutive iterations".  Read literally, the second criterion fires at the
first flat step even before learning has started; here it is the first update from which every
later consecutive change stays below 1 % (a curve that settles).  The convergence update is the
earlier of the two.  ``within`` gives the first update within a factor of the optimum J*.

Rollouts as the measure (what a robot pays): :func:`rollouts_at` u is the rollouts executed until
c_u is known, u·K + 1 (the K rollouts of each of the u updates, then θ_u's noiseless rollout; with
reuse the K are all new: a reused rollout is never executed again), so a learner's curve can be set
against another's with another K (pycma at its own population size) or on a robot (× the seconds a
rollout takes there, movement plus reset; measured on a robot: :mod:`.robot_time`).

The reference of "within 1 %": J* where the task has one (``dmp_executor.optimum``), else the best
(lowest) noiseless cost recorded in the run (:func:`reference`): for a plug-in cost or a robot's
measured costs, "1 % of the best cost known" (only as good as the run itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Convergence",
    "convergence",
    "first_within",
    "rollouts_at",
    "rollouts_axis",
    "reference",
    "REFERENCE_OPTIMUM",
    "REFERENCE_BEST",
    "sent",
    "sent_convergence",
]

REFERENCE_OPTIMUM = "J*"
REFERENCE_BEST = "best recorded"


@dataclass(frozen=True)
class Convergence:
    decrease_95: int | None  # first u with c_u <= 0.05 c_0
    settled_1pct: int | None  # first u from which |c_v − c_{v−1}| < 1 % c_{v−1} for all v ≥ u
    update: int | None  # the earlier of the two (None: not converged)


def convergence(costs, *, decrease: float = 0.95, change: float = 0.01) -> Convergence:
    c = np.asarray(costs, dtype=float)
    hit = np.flatnonzero(c <= (1.0 - decrease) * c[0])
    d95 = int(hit[0]) if hit.size else None
    settled = None
    if c.size > 1:
        rel = np.abs(np.diff(c)) / np.maximum(np.abs(c[:-1]), 1e-300)
        bad = np.flatnonzero(rel >= change)  # rel[v-1] is the change into update v
        first = int(bad[-1]) + 2 if bad.size else 1
        settled = first if first < c.size else None
    both = [u for u in (d95, settled) if u is not None]
    return Convergence(d95, settled, min(both) if both else None)


def first_within(costs, optimum: float, tolerance: float) -> int | None:
    """First u with c_u ≤ (1 + tolerance)·J*."""
    hit = np.flatnonzero(np.asarray(costs, dtype=float) <= (1.0 + tolerance) * optimum)
    return int(hit[0]) if hit.size else None


def rollouts_at(update: int | None, n_rollouts: int) -> int | None:
    """Rollouts executed until the cost after ``update`` updates is known: u·K + 1 (None stays None)."""
    return None if update is None else int(update) * int(n_rollouts) + 1


def rollouts_axis(n_costs: int, n_rollouts: int) -> np.ndarray:
    """:func:`rollouts_at` of u = 0 … n_costs − 1: the x axis of a cost curve counted in rollouts."""
    return np.arange(n_costs, dtype=np.int64) * int(n_rollouts) + 1


def reference(costs, optimum: float | None, *, measured_on_robot: bool = False) -> tuple[float | None, str | None]:
    """The cost "within 1 %" is measured against, and its name: (J*, "J*") where ``optimum`` is known
    (and not 0) and the costs are the model's, else (min c_u, "best recorded"): a robot's measured
    costs are measured against their own best, since J* is the model's optimum, which a measured
    movement need not reach.  (None, None) for an empty curve.  The one rule of the result files,
    the launcher's summary and the analysis."""
    if optimum and not measured_on_robot:
        return float(optimum), REFERENCE_OPTIMUM
    c = np.asarray(costs, dtype=float)
    return (float(c.min()), REFERENCE_BEST) if c.size else (None, None)


def sent(costs, not_sent=()) -> tuple[np.ndarray, np.ndarray]:
    """(c_u of the updates u not in ``not_sent``, those u): on a robot, the updates whose noiseless
    rollout was never executed (beyond the joint limits: its cost is a planned one plus a penalty, not
    a measurement) are left out of convergence, so that one such update is neither the initial cost
    nor a step of the curve."""
    c = np.asarray(costs, dtype=float)
    keep = np.ones(c.size, dtype=bool)
    gone = [int(u) for u in not_sent if 0 <= int(u) < c.size]
    keep[gone] = False
    return c[keep], np.flatnonzero(keep)


def sent_convergence(costs, not_sent=(), optimum: float | None = None, *, measured_on_robot: bool = False) -> dict:
    """The convergence of the sent updates (:func:`sent`), in updates of the whole curve: converged_at,
    decrease_95_at, settled_1pct_at, within_5pct_at, within_1pct_at, reference (its name) and
    reference_cost.  With nothing left out: :func:`convergence`, :func:`first_within` and
    :func:`reference` of ``costs`` themselves."""
    c, updates = sent(costs, not_sent)

    def back(i: int | None) -> int | None:
        return None if i is None else int(updates[i])

    if c.size == 0:
        conv, ref, name = Convergence(None, None, None), None, None
    else:
        conv = convergence(c)
        ref, name = reference(c, optimum, measured_on_robot=measured_on_robot)
    return {
        "converged_at": back(conv.update),
        "decrease_95_at": back(conv.decrease_95),
        "settled_1pct_at": back(conv.settled_1pct),
        "within_5pct_at": None if ref is None else back(first_within(c, ref, 0.05)),
        "within_1pct_at": None if ref is None else back(first_within(c, ref, 0.01)),
        "reference": name,
        "reference_cost": ref,
    }
