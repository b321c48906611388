"""What several benches share: the paper's tasks by name, each loaded once per process with its J*."""

from __future__ import annotations

import functools
from pathlib import Path

from dmp_executor.optimum import exact_optimum
from dmp_executor.paper_tasks import PAPER_TASKS
from dmp_executor.task import Task, load_task
from pi2_learner.presets import PRESETS

ROOT = Path(__file__).resolve().parent.parent
TASKS = list(PAPER_TASKS)
#: --preset robot before it took trajectory_model (PI^BB-CMA K = 20, c = 0.3, h = 30)
FORMER_PRESET = {k: v for k, v in PRESETS["robot"].items() if k != "trajectory_model"}


@functools.cache
def task_and_optimum(name: str) -> tuple[Task, float]:
    """The paper task ``name`` (config/<name>.yaml) and its exact optimum J*, cached per process."""
    task = load_task(ROOT / "config" / f"{name}.yaml")
    return task, exact_optimum(task).cost
