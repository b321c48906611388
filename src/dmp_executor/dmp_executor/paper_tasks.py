"""The paper's four tasks by name, and the task file a name or path stands for."""

from __future__ import annotations

from pathlib import Path

from .task import TaskError

__all__ = ["PAPER_TASKS", "task_file"]

PAPER_TASKS = ("discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d")  # config/<name>.yaml


def task_file(name: str | Path, config_dir: str | Path) -> Path:
    """``config_dir/<name>.yaml`` for a paper task, else ``name`` as a path to an existing file;
    TaskError listing the task names otherwise."""
    if str(name) in PAPER_TASKS:
        return Path(config_dir) / f"{name}.yaml"
    path = Path(name)
    if not path.is_file():
        raise TaskError(f"task {str(name)!r} is neither one of {', '.join(PAPER_TASKS)} nor a task file (no such file)")
    return path
