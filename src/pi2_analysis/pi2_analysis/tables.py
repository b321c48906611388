"""The tables of an analysis: one row per update of a run, one row per run; Markdown and CSV."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dmp_executor.measured_motion import settled_report
from pi2_learner.convergence import rollouts_at, sent_convergence

from .recordings import RecordedRun, _as_run

UPDATE_COLUMNS = ("update", "rollouts", "robot_time", "cost", "exploration", "best_rollout_cost", "cost_over_optimum")
SUMMARY_COLUMNS = (
    "file",
    "run_id",
    "task",
    "variant",
    "seed",
    "updates",
    "planned",
    "complete",
    "end",
    "initial_cost",
    "final_cost",
    "optimum",
    "final_over_optimum",
    "converged_at",
    "decrease_95_at",
    "settled_1pct_at",
    "reference",
    "within_5pct_at",
    "within_1pct_at",
    "rollouts_to_1pct",
    "robot_time_to_1pct",
    "rollouts_executed",
    "robot_time",
    "via_point_distance",
    "limit_violation",
    "extremum_error",
    "costs_from",
)
_LABELS = {
    "run_id": "run",
    "planned": "of",
    "initial_cost": "initial",
    "final_cost": "final",
    "optimum": "J*",
    "final_over_optimum": "final/J*",
    "converged_at": "conv",
    "decrease_95_at": "−95%",
    "settled_1pct_at": "<1% Δ",
    "reference": "ref",
    "within_5pct_at": "≤5% ref",
    "within_1pct_at": "≤1% ref",
    "rollouts_to_1pct": "rollouts ≤1% ref",
    "robot_time_to_1pct": "robot s ≤1% ref",
    "rollouts_executed": "rollouts",
    "robot_time": "robot s",
    "via_point_distance": "via dist",
    "limit_violation": "limit viol",
    "extremum_error": "extremum err",
    "best_rollout_cost": "best rollout",
    "cost_over_optimum": "cost/J*",
    "costs_from": "costs",
}


def per_update_table(run: RecordedRun | str | os.PathLike[str]) -> list[dict[str, Any]]:
    """One row per recorded iteration: update, rollouts (executed until its cost is known, u·K + 1),
    robot_time (the seconds of robot time those rollouts took, on a robot; else None), cost,
    exploration, best_rollout_cost, cost_over_optimum."""
    r = _as_run(run)
    opt = r.optimum
    k = r.n_rollouts
    ledger = r.robot_time
    curve = ledger.curve(int(r.iterations[-1]) + 1) if ledger is not None and r.iterations.size else None
    return [
        {
            "update": int(u),
            "rollouts": rollouts_at(int(u), k) if k else None,
            "robot_time": curve[int(u)] if curve is not None else None,
            "cost": float(cst),
            "exploration": float(e),
            "best_rollout_cost": float(b),
            "cost_over_optimum": float(cst / opt) if opt else None,
        }
        for u, cst, e, b in zip(r.iterations, r.costs, r.exploration, r.best_rollout_cost)
    ]


def summary(runs: Iterable[RecordedRun | str | os.PathLike[str]]) -> list[dict[str, Any]]:
    """One row (dict, keys :data:`SUMMARY_COLUMNS`) per run.  Convergence and the constraint are
    computed on what was recorded: for an incomplete run, on the curve so far and its last
    learned trajectory (``complete``/``end`` say so).  "Within 1 %" is of J* where the task has
    one, else of the best noiseless cost recorded in the run (``reference``: ``J*`` or
    ``best recorded``).  ``rollouts_executed``: K per update recorded, + 1 for the final evaluation;
    ``robot_time``, ``robot_time_to_1pct``: seconds on the robots' clocks (None: not run on a robot)."""
    rows = []
    for run in runs:
        r = _as_run(run)
        cst = r.costs
        opt = r.optimum
        row: dict[str, Any] = {k: None for k in SUMMARY_COLUMNS}
        row.update(
            file=r.file,
            run_id=r.run_id,
            task=r.task.name,
            variant=r.variant,
            seed=r.seed,
            updates=r.updates_done,
            planned=r.updates_planned,
            complete=r.complete,
            end=r.end,
            optimum=opt,
            costs_from="robot (measured)" if r.measured_on_robot else "model",
        )
        ledger = r.robot_time
        if r.n_rollouts:
            row["rollouts_executed"] = r.updates_done * r.n_rollouts + int(r.has_final)
        if ledger is not None:
            row["robot_time"] = ledger.total
        if cst.size:
            # on a robot, updates whose noiseless rollout took no robot time were never sent: left out
            unsent = set(ledger.not_sent(int(r.iterations[-1]) + 1)) if ledger is not None else set()
            sc = sent_convergence(
                cst,
                [i for i, u in enumerate(r.iterations) if int(u) in unsent],
                opt,
                measured_on_robot=r.measured_on_robot,
            )
            # positions in the arrays are iterations when nothing is missing (the usual case)
            at = lambda i, r=r: None if i is None else int(r.iterations[i])
            row.update(
                initial_cost=float(cst[0]),
                final_cost=float(cst[-1]),
                final_over_optimum=float(cst[-1] / opt) if opt else None,
                converged_at=at(sc["converged_at"]),
                decrease_95_at=at(sc["decrease_95_at"]),
                settled_1pct_at=at(sc["settled_1pct_at"]),
                reference=sc["reference"],
                within_5pct_at=at(sc["within_5pct_at"]),
                within_1pct_at=at(sc["within_1pct_at"]),
            )
            if r.n_rollouts and row["within_1pct_at"] is not None:
                row["rollouts_to_1pct"] = rollouts_at(row["within_1pct_at"], r.n_rollouts)
            if ledger is not None and row["within_1pct_at"] is not None:
                row["robot_time_to_1pct"] = ledger.at(row["within_1pct_at"])
        try:
            learned = r.learned_trajectory()
            row.update(r.task.constraint_report(learned.positions))
        except LookupError:
            learned = None
        executed = r.executed_trajectory(learned.iteration) if learned is not None and r.measured_on_robot else None
        if executed is not None:  # what the robot did with it, settled: labelled measured
            report = settled_report(r.task.constraint_report, executed.positions, r.task.n_steps)
            row.update({f"measured_{k}": v for k, v in report.items()})
        rows.append(row)
    return rows


def run_notes(runs: Iterable[RecordedRun]) -> list[str]:
    """``"<file>: <note>"`` for every note of every run (incomplete, crashed, skipped messages)."""
    return [f"{r.file}: {n}" for r in runs for n in r.notes]


def _columns(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None) -> list[str]:
    if columns is not None:
        return list(columns)
    out: list[str] = []
    for row in rows:
        out.extend(k for k in row if k not in out)
    return out


def _md_cell(key: str, v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if key.endswith("over_optimum"):
            return f"{v:.6f}"
        if key in ("via_point_distance", "limit_violation", "extremum_error"):
            return f"{v:.3g}"
        return f"{v:.6g}"
    return str(v).replace("|", "\\|").replace("\n", " ")


def to_markdown(rows: Sequence[Mapping[str, Any]], *, columns: Sequence[str] | None = None, labels: bool = True) -> str:
    """A GitHub markdown table (floats to 6 significant digits, ratios to 6 decimals, None '-').
    ``labels``: short headers (final/J*, conv, ...) instead of the keys."""
    cols = _columns(rows, columns)
    head = [(_LABELS.get(k, k) if labels else k).replace("|", "\\|") for k in cols]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" if k in ("file", "run_id", "task", "variant", "end") else "---:" for k in cols) + "|",
    ]
    for row in rows:
        lines.append("| " + " | ".join(_md_cell(k, row.get(k)) for k in cols) + " |")
    return "\n".join(lines) + "\n"


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest round-trip form
    if isinstance(v, np.integer):
        return str(int(v))
    return str(v)


def to_csv(
    rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], *, columns: Sequence[str] | None = None
) -> Path:
    """Write ``rows`` as CSV (keys as header, floats exact, None empty, booleans true/false)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = _columns(rows, columns)
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for row in rows:
            w.writerow([_csv_cell(row.get(k)) for k in cols])
    return p
