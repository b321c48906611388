"""Steps 2 and 4, the measured rows: every recording read, and one row per run with what the claims
and the table need (final/J*, convergence updates, rises of the cost, success against θ*'s own
constraint values).  The λ_init sweep builds the same rows from in-process results."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from dmp_executor.optimum import exact_optimum
from pi2_analysis import RecordingError, load_run, summary

from .common import size

__all__ = [
    "SUCCESS_TOL",
    "RISE",
    "CSV_COLUMNS",
    "rises",
    "rebound",
    "success",
    "optimum_constraints",
    "load_runs",
    "run_rows",
]

#: "learning successful": the learned movement's via-point distance, or its largest excursion beyond
#: the limits and its largest extremum error, at most this much more than the optimum θ*'s own
#: (task units; the movements span 0.4–1 unit): the cost's optimum itself does not meet them exactly
SUCCESS_TOL = 0.01
RISE = 0.01  # a "rise" of the noiseless cost: c_u > (1 + RISE)·c_{u−1}
#: rises are counted after this update (the first updates of every variant move fast)
RISES_FROM = 10

CSV_COLUMNS = [
    "task",
    "variant",
    "seed",
    "updates",
    "planned",
    "complete",
    "initial_cost",
    "final_cost",
    "optimum",
    "final_over_optimum",
    "converged_at",
    "decrease_95_at",
    "settled_1pct_at",
    "within_5pct_at",
    "within_1pct_at",
    "via_point_distance",
    "limit_violation",
    "extremum_error",
    "success",
    "rises",
    "rebound",
    "recording_bytes",
    "read_time",
    "run_wall_time",
    "learner_loop_time",
    "identical_to_in_process",
    "run_id",
    "file",
]


def rises(costs, start: int = RISES_FROM) -> int:
    """Updates (from ``start``) at which the noiseless cost rises by more than RISE."""
    c = np.asarray(costs, dtype=float)[start:]
    return int(np.count_nonzero(c[1:] > (1.0 + RISE) * c[:-1]))


def rebound(costs) -> float:
    """Largest c_u / min_{v ≤ u} c_v − 1: how far the curve climbs back above its best so far."""
    c = np.asarray(costs, dtype=float)
    return float(np.max(c / np.minimum.accumulate(c)) - 1.0) if c.size else math.nan


def success(row: dict[str, Any], opt: dict[str, float]) -> bool | None:
    """Via-point passed, or limits kept and extrema reached, as closely as θ* (within SUCCESS_TOL)."""
    if row.get("via_point_distance") is not None:
        return row["via_point_distance"] <= opt["via_point_distance"] + SUCCESS_TOL
    if row.get("limit_violation") is not None:
        return (
            row["limit_violation"] <= opt["limit_violation"] + SUCCESS_TOL
            and row["extremum_error"] <= opt["extremum_error"] + SUCCESS_TOL
        )
    return None


def optimum_constraints(task) -> dict[str, float]:
    """The constraint values (via-point distance, or limit violation and extremum error) of θ*."""
    opt = exact_optimum(task)
    r, _ = task.evaluate(opt.theta[None])
    return task.constraint_report(r.positions[0])


def load_runs(jobs, problems: list[str]) -> tuple[dict, dict]:
    """Every job's recording read: ({key: RecordedRun}, {key: read time in s})."""
    runs, read_time = {}, {}
    for j in jobs:
        if not j.mcap.exists():
            problems.append(f"{j.key[0]} {j.variant}: no recording")
            continue
        t1 = time.perf_counter()
        try:
            r = load_run(j.mcap)
        except RecordingError as exc:
            problems.append(f"{j.key[0]} {j.variant}: {exc}")
            continue
        read_time[j.key] = time.perf_counter() - t1
        runs[j.key] = r
        for n in r.notes:
            problems.append(f"{j.mcap.name}: {n}")
        print(f"read {j.mcap.name}: {size(j.mcap.stat().st_size)} in {read_time[j.key]:.1f} s", flush=True)
    return runs, read_time


def run_rows(
    jobs, runs: dict, read_time: dict, verify: dict, opt_cons: dict[str, dict], problems: list[str]
) -> dict[tuple[str, str], dict]:
    """One row per read recording, in the jobs' order: ``pi2_analysis.summary`` and the rest."""
    keys = [j.key for j in jobs if j.key in runs]
    job_of = {j.key: j for j in jobs}
    rows: dict[tuple[str, str], dict] = {}
    for k, s in zip(keys, summary([runs[k] for k in keys])):
        j, r = job_of[k], runs[k]
        row = dict(s)
        row.update(
            recording_bytes=j.mcap.stat().st_size,
            read_time=read_time[k],
            run_wall_time=j.info.get("wall_time"),
            learner_loop_time=j.info.get("learner_loop_time"),
            run_started_at=j.info.get("started_at"),
            domain_id=j.info.get("domain_id"),
            reused=j.status == "reused",
            rises=rises(r.costs),
            rebound=rebound(r.costs),
            best_over_optimum=float(r.costs.min() / r.optimum),
            best_at=int(r.iterations[int(np.argmin(r.costs))]),
            final_exploration=float(r.exploration[-1]),
            eigenvalue_floor=r.config.get("eigenvalue_floor"),
            identical_to_in_process=verify[k]["identical"] if k in verify else None,
        )
        row["success"] = success(row, opt_cons[k[0]])
        row["optimum_constraints"] = opt_cons[k[0]]
        rows[k] = row
        if row["final_over_optimum"] is None:
            problems.append(f"{k[0]} {k[1]}: no cost recorded")
    return rows
