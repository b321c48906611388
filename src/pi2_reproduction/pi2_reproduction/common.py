"""What every step of the reproduction shares: the paper's tasks and variants, the repository's
paths, the machine and code a run used, and the report's number formats."""

from __future__ import annotations

import datetime as dt
import math
import os
import subprocess
from pathlib import Path
from typing import Any

from pi2_learner.machine import cpu_model  # noqa: F401  (re-exported for the steps)
from pi2_learner.variants import VARIANTS, takers_of


def _repository_root() -> Path:
    """The checkout this file lies in (an editable install); else $PI2_ROOT (scripts/env.sh sets it)."""
    here = Path(__file__).resolve().parents[3]  # src/pi2_reproduction/pi2_reproduction/common.py
    if (here / "config").is_dir() and (here / "scripts").is_dir():
        return here
    env = os.environ.get("PI2_ROOT")
    return Path(env).resolve() if env and (Path(env) / "config").is_dir() else Path.cwd().resolve()


ROOT = _repository_root()
PAPER_TASKS = ("discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d")
ALL_VARIANTS = tuple(VARIANTS)
PI2_FAMILY = tuple(n for n, v in VARIANTS.items() if v.in_paper)  # the paper's four; cma-es is our baseline
#: the variants of the paper's experiment as reproduced by default: the paper's four and the CMA-ES baseline
REPORT_VARIANTS = (*PI2_FAMILY, "cma-es")
CMA_VARIANTS = takers_of("eigenvalue_floor")  # the variants with an eigenvalue floor
NAMES = {n: v.label for n, v in VARIANTS.items()}


def now() -> str:
    return dt.datetime.now().astimezone().isoformat(timespec="seconds")


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def git_state() -> dict[str, Any]:
    """The code the runs used: HEAD and the modified files under src/, config/ (read-only git calls)."""

    def git(*a: str) -> str:
        try:
            return subprocess.run(
                ["git", "--no-optional-locks", *a], cwd=ROOT, capture_output=True, text=True, timeout=20
            ).stdout.rstrip("\n")
        except (OSError, subprocess.SubprocessError):
            return ""

    return {
        "head": git("rev-parse", "--short=10", "HEAD").strip() or "?",
        "modified": [
            ln[3:]
            for ln in git("status", "--porcelain", "--", "src", "config", "scripts/run_pipeline.py").splitlines()
            if ln.strip()
        ],
    }


def code(g: dict[str, Any] | None) -> str:
    """A git_state() in words."""
    if not g:
        return "?"
    return f"commit `{g['head']}`" + (
        f" with local changes to {', '.join(g['modified'])}"
        if g["modified"]
        else " (src/, config/ and scripts/run_pipeline.py unmodified)"
    )


def size(n: int | None) -> str:
    if n is None:
        return "-"
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n} B"


def rel(p: Path) -> str:
    """``p`` relative to the repository when it lies inside it."""
    try:
        return str(Path(p).resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def task_file(task: str) -> Path:
    """A paper task's file under config/, or ``task`` itself (a task file)."""
    return ROOT / "config" / f"{task}.yaml" if task in PAPER_TASKS else Path(task)


def task_name(task: str) -> str:
    return task if task in PAPER_TASKS else Path(task).stem


def fmt(v: Any, spec: str = ".6g") -> str:
    """A number for the report; '-' for a missing one."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(v, spec)


def upd(v: Any) -> str:
    """An update index for the report; 'never' for a missing one."""
    return "never" if v is None else str(v)


def order_key(v: Any) -> float:
    """An update index to compare ('never' is after every update)."""
    return math.inf if v is None else float(v)


def ordered_tasks(names) -> list[str]:
    """The paper's tasks in the paper's order, then any others sorted."""
    names = set(names)
    return [t for t in PAPER_TASKS if t in names] + sorted(names - set(PAPER_TASKS))
