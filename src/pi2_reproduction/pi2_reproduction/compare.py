"""Step 3, pipeline = in-process runner: the runs of --verify again with
``pi2_learner.experiment.run_experiment`` (same task file, same learner parameters, same seed), their
noiseless costs, exploration and best-rollout costs compared bit for bit with the recording's."""

from __future__ import annotations

from typing import Any

import numpy as np

from dmp_executor.task import load_task
from pi2_learner.experiment import run_experiment
from pi2_learner.variants import task_file_options

from .common import task_file

__all__ = ["in_process", "compare", "verify_keys", "verify"]


def in_process(task: str, variant: str, updates: int, seed: int):
    """The in-process run with the task file's learner parameters (as the learner node reads them)."""

    path = task_file(task)
    params = task_file_options(path, variant)
    k = params.pop("n_rollouts", 100)
    return run_experiment(
        load_task(path), variant, seed=seed, updates=updates, n_rollouts=k, with_optimum=False, **params
    )


def compare(run, res) -> dict[str, Any]:
    """A recording (``RecordedRun``) against an in-process ``RunResult``: identical, and by how much not."""
    out: dict[str, Any] = {}
    for name, rec, mine in (
        ("costs", run.costs, res.costs),
        ("exploration", run.exploration, res.exploration),
        ("best_rollout_cost", run.best_rollout_cost[:-1], res.best_rollout_cost),
    ):
        a, b = np.asarray(rec, dtype=float), np.asarray(mine, dtype=float)
        same_shape = a.shape == b.shape
        out[name] = {
            "identical": bool(same_shape and np.array_equal(a, b)),
            "max_abs_diff": float(np.max(np.abs(a - b))) if same_shape and a.size else None,
            "n": int(a.size),
            "n_in_process": int(b.size),
        }
    out["identical"] = all(v["identical"] for v in out.values() if isinstance(v, dict))
    out["in_process_time"] = res.wall_time
    return out


def verify_keys(spec: str, keys: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """--verify all | none | fast (all but pi2) | TASK:VARIANT,... → the (task, variant) keys to check."""
    if spec == "none":
        return []
    if spec == "all":
        return list(keys)
    if spec == "fast":
        return [k for k in keys if k[1] != "pi2"]
    wanted = [tuple(x.split(":", 1)) for x in spec.split(",")]
    return [k for k in wanted if k in keys]


def verify(
    runs: dict, task_of: dict, spec: str, updates: int, seed: int, problems: list[str]
) -> dict[tuple[str, str], dict]:
    """Compare the complete recordings of ``spec`` with in-process runs; a difference is a problem."""
    out: dict[tuple[str, str], dict] = {}
    for k in verify_keys(spec, list(runs)):
        r = runs[k]
        if not r.complete:
            continue
        res = in_process(task_of[k], k[1], updates, seed)
        out[k] = compare(r, res)
        print(
            f"in-process {k[0]} {k[1]} ({res.wall_time:.1f} s): "
            f"{'bit-identical' if out[k]['identical'] else 'DIFFERENT'}",
            flush=True,
        )
        if not out[k]["identical"]:
            problems.append(f"{k[0]} {k[1]}: the pipeline's recording differs from the in-process run")
    return out
