"""The in-process experiment: task × variant × seed × updates → the noiseless cost of every update.

The run itself (its iterations, records, result) is :class:`~pi2_learner.learning_run.LearningRun`;
this module drives it with the task's own evaluation.  ``costs[u]`` is the noiseless cost S_{0,1}
of θ_u, so ``costs`` has U + 1 entries: ``costs[0]`` the initial cost, ``costs[U]`` the final one.
The ROS pipeline drives the same object over topics and gives the same numbers.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from dmp_executor.optimum import known_optimum
from dmp_executor.task import Task

from .learning_run import LearningRun, RunResult, convergence_fields, learner_for_task

__all__ = ["RunResult", "convergence_fields", "learner_for_task", "run_experiment", "write_results"]


def run_experiment(
    task: Task,
    variant: str,
    *,
    seed: int | None = 0,
    updates: int = 1000,
    with_optimum: bool = True,
    progress: Callable[[str], None] | None = None,
    progress_every: int = 100,
    **options,
) -> RunResult:
    """Run ``updates`` updates of ``variant`` on ``task`` in this process; ``options`` are the
    learner's (``lambda_init`` required; an option the variant does not take is a ValueError)."""
    run = LearningRun(task, variant, updates=updates, options={"seed": seed, **options})
    while not run.done:
        _, costs = task.evaluate(run.next_samples())
        step = run.tell(costs)
        u = step.iteration
        if progress and not step.final and (u % progress_every == 0 or u == run.updates - 1):
            progress(f"{task.name} {variant} seed={seed} {run.progress_line()}")
    return run.result(optimum=known_optimum(task) if with_optimum else None)  # J*: the paper's costs only


def write_results(results: list[RunResult], path: str | Path, *, overwrite: bool = True) -> Path:
    """Write runs as JSON: ``{"runs": [RunResult as a dict, …]}`` (see README for the fields);
    without ``overwrite`` the file is created exclusively (FileExistsError if it exists)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w" if overwrite else "x") as f:
        f.write(json.dumps({"runs": [asdict(r) for r in results]}, indent=1))
    return path
