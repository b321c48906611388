"""What a robot did, from its JointState samples, on the task's N step times (pure numpy).

Notation as the transformation system: the movement starts at t = 0 (the trajectory's header.stamp
on the robot's clock) and is costed at t_i = (i + 1)·T/N, i = 0 … N−1, with Δt = T/N.

Resampling.  The samples (stamps s_m, positions q_m, velocities q̇_m) are put on the grid
t_0' = 0, t_1 … t_N, t_N + Δt:

* a sample within 1 µs of a grid time is taken as it is (a simulated arm publishes on the grid);
* otherwise, between the two samples around it, the position is the cubic Hermite interpolant of
  (q, q̇) at both ends (exact for cubics: O(h⁴) for a smooth motion sampled every h), and the
  velocity the linear interpolant of q̇ (O(h²)).  A robot that publishes no velocities gets
  q̇_m from central differences of its positions first (one-sided at the ends), then the same;
* accelerations are central differences of the resampled velocities,
  q̈(t_i) = (q̇(t_{i+1}) − q̇(t_{i−1})) / 2Δt, which is why the grid reaches from the start to one
  step past the end: the cost's q̈ at t_N is the mean acceleration over [t_N − Δt, t_N + Δt]
  (error O(Δt²·q⁽⁴⁾) where the motion is smooth).

The samples must cover [0, T + Δt]; :func:`measured_rollout` raises MeasurementError otherwise.

The settle phase (a discrete task on a robot, docs/explanation/measured_costs.md): the samples after T
until the settled state (at rest, or at T + settle_time), resampled the same way on t_N + k·Δt
(:func:`measured_settle`, :class:`Settle`); :func:`settled_cost` costs a measured movement with it (the
terminal terms at the settled state, the motion after T), :func:`executed_with_settle` is what
executed_trajectories records and :func:`settled_report` the task's figures of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .cost_terms import sum_of_squares
from .transformation_system import Rollouts

__all__ = [
    "MeasurementError",
    "JointSelection",
    "measured_rollout",
    "EXACT_NS",
    "Settle",
    "measured_settle",
    "settled_rollouts",
    "settled_cost",
    "step_sum",
    "executed_with_settle",
    "settled_report",
]

EXACT_NS = 1000  # a sample this close (ns) to a grid time is taken as it is


class MeasurementError(ValueError):
    """Samples that do not cover the movement (a movement cut short) or do not name the joints."""


class JointSelection:
    """The task's joints picked out of JointState messages, whatever their order and extra joints."""

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self._cache: dict[tuple[str, ...], np.ndarray] = {}

    def columns(self, names: Sequence[str]) -> np.ndarray:
        names = tuple(names)
        cols = self._cache.get(names)
        if cols is None:
            index = {n: i for i, n in enumerate(names)}
            missing = [n for n in self.joint_names if n not in index]
            if missing:
                raise MeasurementError(f"joint_states names {list(names)} lack the task's joint(s) {missing}")
            cols = self._cache[names] = np.array([index[n] for n in self.joint_names])
        return cols


def _velocities_from_positions(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)


def measured_rollout(
    stamps_ns: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None, start_ns: int, times: np.ndarray
) -> Rollouts:
    """One measured rollout (arrays (1, N, J)) from samples (M,) / (M, J) starting at ``start_ns``.

    times: the task's (t_1 … t_N), equally spaced by Δt = t_1.  See the module docstring."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    q = np.asarray(positions, dtype=float)
    if len(stamps) < 2 or np.any(np.diff(stamps) <= 0):
        raise MeasurementError("joint_states samples must be at least two, with increasing stamps")
    times = np.asarray(times, dtype=float)
    dt = float(times[0])
    grid_ns = start_ns + np.rint(np.concatenate([[0.0], times, [times[-1] + dt]]) * 1e9).astype(np.int64)
    if stamps[0] > grid_ns[0] + EXACT_NS or stamps[-1] < grid_ns[-1] - EXACT_NS:
        raise MeasurementError(
            f"joint_states cover {(stamps[0] - start_ns) / 1e9:.4f} s to "
            f"{(stamps[-1] - start_ns) / 1e9:.4f} s of a movement that needs 0 to "
            f"{(grid_ns[-1] - start_ns) / 1e9:.4f} s"
        )
    qg, vg = _resample(stamps, q, velocities, start_ns, grid_ns)
    acc = (vg[2:] - vg[:-2]) / (2 * dt)
    return Rollouts(qg[None, 1:-1].copy(), vg[None, 1:-1].copy(), acc[None])


def _sample_velocities(stamps: np.ndarray, start_ns: int, q: np.ndarray, velocities) -> np.ndarray:
    rel = (stamps - start_ns) / 1e9
    if velocities is None or np.size(velocities) == 0:
        return _velocities_from_positions(rel, q)
    return np.asarray(velocities, dtype=float)


def _resample(stamps: np.ndarray, q: np.ndarray, velocities, start_ns: int, grid_ns: np.ndarray):
    """(q, q̇) on the grid stamps ``grid_ns`` (G,), which the samples cover: see the module docstring."""
    rel = (stamps - start_ns) / 1e9  # seconds since the start, small numbers
    v = _sample_velocities(stamps, start_ns, q, velocities)
    g = (grid_ns - start_ns) / 1e9
    j = np.clip(np.searchsorted(stamps, grid_ns, side="right") - 1, 0, len(stamps) - 2)
    h = (rel[j + 1] - rel[j])[:, None]
    u = ((g - rel[j])[:, None]) / h
    q0, q1, v0, v1 = q[j], q[j + 1], v[j], v[j + 1]
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    qg = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    vg = (1 - u) * v0 + u * v1
    # exact hits: the sample itself, no arithmetic
    m = np.searchsorted(stamps, grid_ns)
    near = np.stack([np.clip(m - 1, 0, len(stamps) - 1), np.clip(m, 0, len(stamps) - 1)])
    gap = np.abs(stamps[near] - grid_ns)
    best = near[np.argmin(gap, axis=0), np.arange(len(grid_ns))]
    hit = gap.min(axis=0) <= EXACT_NS
    qg[hit], vg[hit] = q[best[hit]], v[best[hit]]
    return qg, vg


# -- the settle phase --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Settle:
    """The settle phase of a measured movement: from T until the arm was at rest or ``settle_time`` passed.

    ``positions``, ``velocities`` (J,): the settled state (the first joint state from T on with every
    task joint's |q̇| within the tolerance, or the first at T + settle_time); ``seconds``: its stamp − T;
    ``at_rest``: whether it was at rest; ``rollouts``: the motion after T on the steps t_N + k·Δt,
    k = 1 … M (every whole step up to the settled state; (1, M, J), None when M = 0), its accelerations
    central differences of the resampled velocities (backward at the last step)."""

    positions: np.ndarray
    velocities: np.ndarray
    seconds: float
    at_rest: bool
    rollouts: Rollouts | None = None

    @property
    def steps(self) -> int:
        return 0 if self.rollouts is None else self.rollouts.positions.shape[1]


def measured_settle(
    stamps_ns: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None,
    start_ns: int,
    times: np.ndarray,
    settled: int,
    at_rest: bool,
) -> Settle:
    """The settle phase of samples (M,) / (M, J) (the whole movement's, stamps increasing) whose sample
    ``settled`` is the settled state (stamp ≥ T); see :class:`Settle`."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    q = np.asarray(positions, dtype=float)
    times = np.asarray(times, dtype=float)
    v = _sample_velocities(stamps, start_ns, q, velocities)
    dt_ns = int(round(float(times[0]) * 1e9))
    end_ns = start_ns + int(round(float(times[-1]) * 1e9))
    seconds = (int(stamps[settled]) - end_ns) * 1e-9
    m = max(0, (int(stamps[settled]) - end_ns + EXACT_NS) // dt_ns)
    rollouts = None
    if m >= 1:
        grid_ns = end_ns + dt_ns * np.arange(m + 1, dtype=np.int64)  # T, T + Δt, …, T + M·Δt
        qg, vg = _resample(stamps, q, v, start_ns, grid_ns)
        dt = dt_ns * 1e-9
        acc = np.empty_like(vg)
        acc[1:-1] = (vg[2:] - vg[:-2]) / (2 * dt)
        acc[-1] = (vg[-1] - vg[-2]) / dt
        rollouts = Rollouts(qg[None, 1:].copy(), vg[None, 1:].copy(), acc[None, 1:].copy())
    return Settle(q[settled].copy(), v[settled].copy(), float(seconds), bool(at_rest), rollouts)


def settled_rollouts(measured: Rollouts, settle: Settle) -> Rollouts:
    """The measured rollout with its last step's positions and velocities those of the settled state
    (its acceleration the measured one at T): what a cost's terminal terms see of a measured movement."""
    q, v = measured.positions.copy(), measured.velocities.copy()
    q[:, -1], v[:, -1] = settle.positions, settle.velocities
    return Rollouts(q, v, measured.accelerations)


def settled_cost(cost, measured: Rollouts, settle: Settle | None, theta: np.ndarray, q_e: float) -> np.ndarray:
    """The (1, N) cost of a measured movement with its settle phase:

        S = cost(settled_rollouts(measured, settle), θ),   S_N += C_after

    the terminal terms at the settled state, and the motion after T, C_after, in the last step: the
    cost's own ``settle_cost(rollouts) -> (K,)`` where it has one, else 0.5·q_e·Σ_k q̈_kᵀq̈_k over the
    settle steps (the smoothness term carried on past T; no control term: θ acts up to T only).
    Without a settle phase (``settle`` None) it is ``cost(measured, θ)``; an arm at rest at T on the
    step grid gives the same bits as that."""
    if settle is None:
        return cost(measured, theta)
    out = cost(settled_rollouts(measured, settle), theta)
    if settle.rollouts is not None:
        own = getattr(cost, "settle_cost", None)
        after = (
            own(settle.rollouts)
            if own is not None
            else 0.5 * q_e * step_sum(sum_of_squares(settle.rollouts.accelerations))
        )
        out[:, -1] += after
    return out


def step_sum(per_step: np.ndarray) -> np.ndarray:
    """Σ over the steps (K, M) → (K,), in step order (batch-independent)."""
    acc = per_step[:, 0].copy()
    for k in range(1, per_step.shape[1]):
        acc = acc + per_step[:, k]
    return acc


def executed_with_settle(measured: Rollouts, settle: Settle | None, times: np.ndarray):
    """(times (N + M [+ 1],), Rollouts (1, N + M [+ 1], J)): the measured movement, its settle steps and,
    where it lies between steps, the settled state itself at T + ``settle.seconds`` (its acceleration
    0): what executed_trajectories records, so that its last point is always the settled state."""
    times = np.asarray(times, dtype=float)
    if settle is None:
        return times, measured
    parts = [(measured.positions, measured.velocities, measured.accelerations)]
    extra = [times[-1] + times[0] * np.arange(1, settle.steps + 1)]
    if settle.rollouts is not None:
        parts.append((settle.rollouts.positions, settle.rollouts.velocities, settle.rollouts.accelerations))
    dt_ns = int(round(float(times[0]) * 1e9))
    if int(round(settle.seconds * 1e9)) > settle.steps * dt_ns + EXACT_NS:  # the settled state between steps
        j = settle.positions.shape[0]
        parts.append((settle.positions.reshape(1, 1, j), settle.velocities.reshape(1, 1, j), np.zeros((1, 1, j))))
        extra.append(np.array([times[-1] + settle.seconds]))
    if len(parts) == 1:
        return times, measured
    joined = Rollouts(*(np.concatenate([p[i] for p in parts], axis=1) for i in range(3)))
    return np.concatenate([times, *extra]), joined


def settled_report(report, positions: np.ndarray, n_steps: int) -> dict[str, float]:
    """A task's ``constraint_report`` (a callable of (N, J) positions) of an executed movement (N + M, J:
    the N steps, then the settle phase, its last point the settled state, :func:`executed_with_settle`):
    of the N steps with the last one the settled state (the hand's goal distance where the arm came to
    rest), the clearances (``*_clearance``) the least and ``limit_violation`` the largest over the settle
    phase too (its points in blocks of N, the last block filled up with the settled state)."""
    q = np.asarray(positions, dtype=float)
    if len(q) < n_steps:
        raise ValueError(f"an executed movement of {len(q)} steps, the task has {n_steps}")
    head = q[:n_steps].copy()
    head[-1] = q[-1]
    out = dict(report(head))
    rest = q[n_steps:]
    for b in range(0, len(rest), n_steps):
        block = rest[b : b + n_steps]
        block = np.concatenate([block, np.repeat(q[-1:], n_steps - len(block), axis=0)])
        more = report(block)
        for k, v in more.items():
            if k.endswith("_clearance") and k in out:
                out[k] = min(out[k], v)
            elif k == "limit_violation" and k in out:
                out[k] = max(out[k], v)
    return out
