"""Convergence of a cost curve c_0 … c_U (c_u: the noiseless cost after u updates).

The paper: "either a 95 % or greater decrease from the initial value, or a less than 1 %
difference between consecutive iterations".  Read literally, the second criterion fires at the
first flat step even before learning has started; here it is the first update from which every
later consecutive change stays below 1 % (a curve that settles).  The convergence update is the
earlier of the two.  ``within`` gives the first update within a factor of the optimum J*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Convergence", "convergence", "first_within"]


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
